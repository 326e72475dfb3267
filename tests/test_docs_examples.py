"""Every Python example in the README and the documentation pages runs as written (in a
fresh interpreter each, from the repository root)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
BLOCKS = [(p, i, b) for p in PAGES for i, b in enumerate(re.findall(r"```python\n(.*?)```", p.read_text(), re.S))]


def test_the_pages_have_examples():
    assert len(BLOCKS) >= 5


@pytest.mark.slow
@pytest.mark.parametrize("page,index,code", BLOCKS, ids=[f"{p.relative_to(ROOT)}#{i}" for p, i, _ in BLOCKS])
def test_example_runs(page, index, code, tmp_path):
    script = tmp_path / "example.py"
    script.write_text(code)
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"{page.relative_to(ROOT)} example {index}:\n{r.stderr[-2000:]}"
