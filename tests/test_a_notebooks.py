from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NB_DIR = Path(__file__).resolve().parents[1] / "notebooks"
# what each notebook must print (a cell reporting its result), by file name prefix
MARKERS = {"01": "Poisson mean number of asperities", "02": "normalised deposition rate at",
           "03": "profile 2-sigma range of R_asp",
           "04": "coordination histogram (0..6):", "05": "fraction remaining at u* =",
           "06": "predicted RP at 1.1 um", "07": "V+ at tau+ ="}


# every notebook is a slow check (0.5-3 min each, most of it compilation): the parts of the
# first (DLVO and roughness) are tested in tests/test_dlvo.py and test_roughness.py, the
# calibration notebook's fit is the one tests/test_calibrate.py and the fit-CLI tests
# exercise, and the parts of the others are tested in tests/test_deposition_scene.py,
# test_pore_clogging.py, test_resuspension.py, test_curve_fit_cli.py,
# test_wall_turbulence.py and test_turbulent_scene.py
@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(p.name for p in NB_DIR.glob("*.ipynb")))
def test_notebook_executes(name, monkeypatch):
    monkeypatch.setenv("FOULINGJAX_NB_REALIZATIONS", "300")
    monkeypatch.setenv("FOULINGJAX_NB_SMALL", "1")
    nb = nbformat.read(NB_DIR / name, as_version=4)
    client = NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(NB_DIR)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert MARKERS[name[:2]] in text
