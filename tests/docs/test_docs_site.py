"""The documentation site builds with ``mkdocs build --strict`` (``make docs``): every page, link and
API reference entry resolves, with nothing fetched from the network."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

API_PAGES = {                       # page -> names its reference must document
    "index": ["stridemap.errors", "StrideError", "ToeStubError"],
    "util": ["stridemap.util.validation", "stridemap.util.atomic"],
    "core": ["stridemap.core.returnmap", "ReturnMap", "Stride", "stridemap.core.model", "get_model",
             "stridemap.core.hybrid", "stridemap.core.integrator"],
    "solvers": ["stridemap.solvers.fixedpoint", "fixed_touchdown", "symmetric", "symmetric_family",
                "stridemap.solvers.stability", "analyse"],
    "control": ["stridemap.control.linear", "lqr", "stridemap.control.protocol", "StrideMap",
                "stridemap.control.closedloop", "stridemap.control.basin", "stridemap.control.terrain"],
    "robot": ["stridemap.robot.controlled", "ControlledMap", "stridemap.robot.drive", "DriveParams"],
    "sweeps": ["stridemap.sweeps.spec", "stridemap.sweeps.engine", "run_sweep", "stridemap.sweeps.atlas"],
    "cli": ["stridemap.cli.app"],
    "derive": ["stridemap.derive.template", "Template", "SpringLeg"],
    "thesis": ["stridemap.thesis.reproduction"],
}


def test_every_module_is_in_the_api_reference():
    """Each module of the package has its ``::: stridemap.<module>`` entry on an API page (the
    ``__main__`` entry points and the generated modules aside)."""
    entries = {line[4:].strip() for page in (ROOT / "docs" / "api").glob("*.md")
               for line in page.read_text().splitlines() if line.startswith("::: ")}
    src = ROOT / "src"
    modules = set()
    for f in (src / "stridemap").rglob("*.py"):
        parts = f.relative_to(src).with_suffix("").parts
        if "_generated" in parts or parts[-1] == "__main__":
            continue
        modules.add(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    assert sorted(modules - entries) == []


@pytest.mark.slow
def test_site_builds_strict_with_the_api_reference(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings_handlers.python")
    site = tmp_path / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    mkdocs = shutil.which("mkdocs", path=str(Path(sys.executable).parent)) or "mkdocs"
    r = subprocess.run([mkdocs, "build", "--strict", "--site-dir", str(site)], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-4000:]
    assert not re.search(r"^(WARNING|ERROR)", r.stderr, re.MULTILINE), r.stderr[-4000:]

    assert (site / "index.html").exists()
    for page, names in API_PAGES.items():
        html = (site / "api" / f"{page}.html").read_text(encoding="utf-8")
        missing = [n for n in names if n not in html]
        assert missing == [], f"api/{page}.html lacks {missing}"
    core = (site / "api" / "core.html").read_text(encoding="utf-8")
    assert 'id="stridemap.core.returnmap.ReturnMap"' in core
    assert 'id="stridemap.core.returnmap.ReturnMap.evaluate"' in core
    assert "<autoref" not in core                     # every cross-reference resolved or made plain
    assert 'class="language-pycon' in core or "highlight" in core   # doctests render as code

    for page in ("cli", "conventions", "architecture", "sweeps", "errata", "changelog", "reproduction"):
        assert (site / f"{page}.html").exists(), page
    errata = (site / "errata.html").read_text(encoding="utf-8")
    assert "Errata in the thesis equations" in errata          # derive/THESIS_ERRATA.md, included
    assert "--8&lt;--" not in errata and "--8<--" not in errata
    assert (site / "repo" / "figures" / "fig3_10_states.png").exists()   # a report's link outside docs/

    # nothing in the site loads from the network (links to other sites are fine)
    for f in [*site.glob("*.html"), *site.glob("api/*.html")]:
        text = f.read_text(encoding="utf-8")
        loads = re.findall(r"""<(?:script|link|img|iframe)[^>]+(?:src|href)=["'](?:https?:)?//[^"']+""", text)
        assert loads == [], (f.name, loads[:3])
