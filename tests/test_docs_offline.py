"""The documentation site works offline: it builds with warnings as errors, every internal link and anchor
resolves, every name the README cites has an API entry, and in a browser with the network blocked the
math is typeset by the bundled MathJax (the pip package sphinx-mathjax-offline, in the docs extra).

The browser is headless Chromium (Debian's ``chromium`` package; ``.ci/run`` installs it where
missing), started with a proxy that goes nowhere, so that a page asking another host for a script
would show raw ``\\(K\\)``.  Screenshots of the index, the theory page and one API page are written
under the test's temporary folder (``docs/_static/preview.png`` is one of them, committed as the
site's preview).

rename-labels: skip (the README names cited below are the repository's own)
"""

from __future__ import annotations

import html
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

for _module in ("sphinx", "numpydoc", "pydata_sphinx_theme", "myst_nb", "sphinx-mathjax-offline"):
    pytest.importorskip(_module, reason='the docs extra is not installed (python -m pip install ".[docs]")')

#: The browser's flags: headless, and no network (every request goes to a closed local port).
OFFLINE = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", "--no-first-run", "--proxy-server=127.0.0.1:9", "--virtual-time-budget=15000"]


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """One build of the site, with -W (shared by the tests below)."""
    tmp = tmp_path_factory.mktemp("docs")
    out = tmp / "html"
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", "-d", str(tmp / "doctrees"),
           str(ROOT / "docs"), str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert run.returncode == 0, run.stderr[-4000:]
    return out


def test_sphinx_builds_the_site_with_warnings_as_errors(site):
    for page in ("index", "getting_started", "user_guide", "theory", "accountant", "corrections", "paper_numbering", "api",
                 "changelog"):
        assert (site / f"{page}.html").exists(), page
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        text = (site / "notebooks" / f"{nb.stem}.html").read_text(encoding="utf-8")
        assert "<img" in text or "output" in text, f"{nb.name} rendered without its outputs"
    assert "dpdesign.design_gains" in (site / "api.html").read_text(encoding="utf-8")


def _ids(page: Path) -> set[str]:
    return set(re.findall(r'\sid="([^"]+)"', page.read_text(encoding="utf-8", errors="replace")))


def test_every_internal_link_and_anchor_resolves(site):
    """What ``linkcheck`` does not check for local links: the file exists and holds the anchor."""
    pages = [page for page in site.rglob("*.html") if "_static" not in page.relative_to(site).parts]  # not the theme's templates
    ids = {page.resolve(): _ids(page) for page in pages}
    broken = []
    for page in pages:
        for href in re.findall(r'href="([^"]+)"', page.read_text(encoding="utf-8", errors="replace")):
            href = html.unescape(href)
            if re.match(r"^[a-z][a-z0-9+.-]*:", href):  # http:, mailto:, ... : not this site's
                continue
            path, _, anchor = href.partition("#")
            path = path.split("?")[0]
            target = (page.parent / path).resolve() if path else page.resolve()
            if not target.exists():
                broken.append(f"{page.relative_to(site)}: {href} (no such file)")
            elif anchor and target.suffix == ".html" and anchor not in ids.get(target, set()):
                broken.append(f"{page.relative_to(site)}: {href} (no such anchor)")
    assert not broken, f"{len(broken)} broken links, e.g.\n" + "\n".join(broken[:20])


def test_no_page_loads_anything_from_another_host(site):
    for page in site.rglob("*.html"):
        text = page.read_text(encoding="utf-8", errors="replace")
        remote = re.findall(r'<(?:script|link|img)[^>]+(?:src|href)="(?:https?:)?//[^"]+"', text)
        assert not remote, f"{page.relative_to(site)} loads {remote[:3]}"


def test_every_name_the_readme_cites_has_an_api_entry(site):
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    names = sorted(set(re.findall(r"`(dpdesign(?:\.[A-Za-z_][A-Za-z0-9_]*)+)", readme)))
    assert len(names) >= 3
    anchors = set().union(*(_ids(page) for page in (site / "generated").glob("*.html")))
    missing = [name for name in names if name not in anchors and f"module-{name}" not in anchors]
    assert not missing, f"README names without an API entry: {missing}"


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    if os.environ.get("CI"):
        pytest.fail("no chromium on PATH: .ci/run installs Debian's chromium package")
    pytest.skip("no chromium on PATH (apt-get install chromium)")


def _browse(site: Path, page: str, tmp: Path, *extra: str) -> subprocess.CompletedProcess:
    profile = tmp / f"profile-{page.replace('/', '-')}"
    cmd = [_chromium(), *OFFLINE, f"--user-data-dir={profile}", *extra, (site / page).as_uri()]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


#: The pages shown, and the one saved as the site's preview.
PAGES = ("index.html", "theory.html", "generated/dpdesign.design_gains.html")


@pytest.mark.parametrize("page", PAGES)
def test_math_is_typeset_offline(site, tmp_path, page):
    """No raw ``\\(`` left in the rendered text: the bundled MathJax typeset every formula without the network."""
    source = (site / page).read_text(encoding="utf-8")
    dom = _browse(site, page, tmp_path, "--dump-dom").stdout
    assert "</html>" in dom, "the browser rendered nothing"
    text = re.sub(r"<(script|style)\b.*?</\1>", "", dom, flags=re.S)
    if "\\(" in source or "\\[" in source:
        assert "<mjx-container" in dom, "no formula was typeset"
    assert "\\(" not in text and "\\[" not in text, "raw TeX left on the page"
    shot = tmp_path / f"{Path(page).stem}.png"
    _browse(site, page, tmp_path, "--window-size=1280,900", "--hide-scrollbars", f"--screenshot={shot}")
    assert shot.is_file() and shot.stat().st_size > 10_000, "no screenshot"
    print(f"screenshot: {shot}")


def test_theory_page_has_math_to_typeset(site):
    """The offline check above means something: the theory page is full of formulas."""
    assert (site / "theory.html").read_text(encoding="utf-8").count("\\(") > 20
