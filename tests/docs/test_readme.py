"""The README's own-template example is a complete template file: it derives, and solves by path."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _template_block() -> str:
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    (block,) = [b for b in blocks if b.startswith("# my_slip.py")]
    return block


@pytest.mark.slow
def test_readme_template_derives_and_solves(tmp_path):
    (tmp_path / "my_slip.py").write_text(_template_block())
    cli = [sys.executable, "-m", "stridemap"]
    d = subprocess.run([*cli, "derive", "my_slip.py", "--out", "gen"], cwd=tmp_path, capture_output=True, text=True,
                       timeout=600)
    assert d.returncode == 0, d.stderr
    assert (tmp_path / "gen" / "my_slip.py").is_file()
    s = subprocess.run([*cli, "solve", "my_slip.py", "--apex-height", "1", "--speed", "5", "--neutral"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    assert s.returncode == 0, s.stderr
    assert s.stdout.startswith("my_slip neutral fixed point: converged")


def test_readme_stays_a_front_page():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 200
