"""Results are written atomically: a process killed (SIGKILL) while it writes leaves the
previous file or none, never a truncated one; an interrupted fit resumed with
``--resume`` reaches the uninterrupted result."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

WRITER = r"""
import sys, numpy as np
from foulingjax.io import write_h5, write_json
out = sys.argv[1]
for i in range(1, 100000):
    # ~16 MB per HDF5 file and ~6 MB of JSON: each write takes tens of milliseconds
    write_h5(out + "/r.h5", {"i": i, "data": np.full(2_000_000, float(i))})
    write_json(out + "/r.json", {"i": i, "data": [i] * 1_000_000})
    print(i, flush=True)
"""


def _check_h5(path):
    with h5py.File(path, "r") as f:
        i = int(f["i"][()])
        d = f["data"][()]
    assert d.shape == (2_000_000,) and np.all(d == i)
    return i


def _check_json(path):
    d = json.loads(Path(path).read_text())
    assert len(d["data"]) == 1_000_000 and set(d["data"]) == {d["i"]}
    return d["i"]


@pytest.mark.parametrize("delay", [0.05, 0.31, 0.9])
def test_a_killed_writer_leaves_the_previous_file_or_a_complete_one(tmp_path, delay):
    # a previous result that must survive
    from foulingjax.io import write_h5, write_json
    write_h5(tmp_path / "r.h5", {"i": 0, "data": np.zeros(2_000_000)})
    write_json(tmp_path / "r.json", {"i": 0, "data": [0] * 1_000_000})
    p = subprocess.Popen([sys.executable, "-c", WRITER, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "1"  # one full round written: the loop is under way
        time.sleep(delay)
    finally:
        os.kill(p.pid, signal.SIGKILL)
        p.wait()
        p.stdout.close()
    i_h5, i_js = _check_h5(tmp_path / "r.h5"), _check_json(tmp_path / "r.json")
    assert i_h5 >= 1 and i_js >= 1
    # a killed write leaves at most its temporary file, which never shadows the result
    assert all(f.name.endswith(".tmp") for f in tmp_path.iterdir() if f.name not in ("r.h5", "r.json"))


def _kill_when_writing(p, folder, timeout=900, after=None):
    """SIGKILL the process ``p`` the moment a temporary output file (``*.tmp``) appears in
    ``folder`` (after the file ``after`` exists, if given), i.e. in the middle of a write.
    Returns whether a write was caught (False: the process ended or the time ran out)."""
    t0 = time.time()
    caught = False
    while p.poll() is None and time.time() - t0 < timeout:
        if (after is None or Path(after).exists()) and any(n.endswith(".tmp") for n in os.listdir(folder)):
            caught = True
            break
        time.sleep(0.0005)
    os.kill(p.pid, signal.SIGKILL)
    p.communicate()
    return caught


@pytest.mark.slow
def test_a_pore_run_killed_while_writing_keeps_the_previous_results(tmp_path):
    from foulingjax.io import write_h5
    write_h5(tmp_path / "pore.h5", {"previous": 1})
    (tmp_path / "pore.png").write_bytes(b"previous png")
    before = {n: (tmp_path / n).read_bytes() for n in ("pore.h5", "pore.png")}
    p = subprocess.Popen([sys.executable, "-m", "foulingjax.cli", "run", "pore-clogging", "--out", "pore.h5",
                          "--plot", "pore.png"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert _kill_when_writing(p, tmp_path), "the run ended before a write was caught"
    for n, old in before.items():
        new = (tmp_path / n).read_bytes()
        if new != old:  # replaced whole: a complete file of the run
            if n.endswith(".h5"):
                with h5py.File(tmp_path / n, "r") as f:
                    assert "previous" not in f.attrs and len(f.keys()) > 0
            else:
                assert new.startswith(b"\x89PNG") and new.rstrip(b"\x00").endswith(b"IEND\xaeB`\x82")


# the column-plateau fit (a checkpointed fit of about a minute): the Li glass-bead config
_PLATEAU = str(Path(__file__).resolve().parents[1] / "calibration" / "li_glass.toml")


def _fit(args, cwd, timeout=900):
    return subprocess.run([sys.executable, "-m", "foulingjax.cli", "fit", _PLATEAU, *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow
def test_a_killed_fit_keeps_the_previous_result_and_resumes_to_the_uninterrupted_one(tmp_path):
    ref = _fit(["--out", "ref.h5", "--json"], tmp_path)
    assert ref.returncode == 0, ref.stderr
    ref_values = {k: v["value"] for k, v in json.loads(ref.stdout)["parameters"].items()}
    previous = (tmp_path / "ref.h5").read_bytes()
    (tmp_path / "R.h5").write_bytes(previous)
    # kill the fit once its checkpoint exists (mid-fit, between or during writes)
    p = subprocess.Popen([sys.executable, "-m", "foulingjax.cli", "fit", _PLATEAU, "--out", "R.h5", "--json"],
                         cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    ck = tmp_path / "R.h5.checkpoint.h5"
    # killed in the middle of a checkpoint write, once a first checkpoint exists
    assert _kill_when_writing(p, tmp_path, after=ck), "the fit ended before a write was caught"
    assert (tmp_path / "R.h5").read_bytes() == previous  # the previous result, untouched
    with h5py.File(ck, "r"):
        pass  # the checkpoint is a complete HDF5 file
    res = _fit(["--out", "R.h5", "--resume", "--json"], tmp_path)
    assert res.returncode == 0, res.stderr
    values = {k: v["value"] for k, v in json.loads(res.stdout)["parameters"].items()}
    for k, v in ref_values.items():
        assert values[k] == pytest.approx(v, rel=1e-6), k


def test_none_and_the_string_none_come_back_as_written(tmp_path):
    from foulingjax.io import read_h5, write_h5

    write_h5(tmp_path / "r.h5", {"a": None, "b": "None", "g": {"c": None, "d": 1.5}})
    r = read_h5(tmp_path / "r.h5")
    assert r["a"] is None and r["b"] == "None"
    assert r["g"]["c"] is None and float(r["g"]["d"]) == 1.5
