"""The documentation site builds with warnings as errors, from the repository alone.

rename-labels: skip (the test below spells the outside references it looks for)
"""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

for _module in ("sphinx", "numpydoc", "pydata_sphinx_theme", "myst_nb"):
    pytest.importorskip(_module, reason='the docs extra is not installed (python -m pip install ".[docs]")')


def test_sphinx_builds_the_site_with_warnings_as_errors(tmp_path):
    out = tmp_path / "html"
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", "-d", str(tmp_path / "doctrees"),
           str(ROOT / "docs"), str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert run.returncode == 0, run.stderr[-4000:]
    for page in ("index", "getting_started", "user_guide", "theory", "corrections", "paper_numbering", "api", "changelog"):
        assert (out / f"{page}.html").exists(), page
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        html = (out / "notebooks" / f"{nb.stem}.html").read_text(encoding="utf-8")
        assert "<img" in html or "output" in html, f"{nb.name} rendered without its outputs"
    assert "dpdesign.design_gains" in (out / "api.html").read_text(encoding="utf-8")


def test_docs_cite_nothing_outside_the_repository():
    for path in sorted((ROOT / "docs").glob("*.rst")) + [ROOT / "README.md", ROOT / "docs" / "conf.py"]:
        text = path.read_text(encoding="utf-8")
        outside = ("DESIGN" + ".md", ".." + "/shared")  # spelled apart so that this check does not cite them itself
        assert not any(ref in text for ref in outside), path.name
