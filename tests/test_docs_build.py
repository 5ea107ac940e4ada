"""The documentation cites nothing outside the repository (the build itself, with -W, is tests/test_docs_offline.py).

rename-labels: skip (the test below spells the outside references it looks for)
"""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_docs_cite_nothing_outside_the_repository():
    for path in sorted((ROOT / "docs").glob("*.rst")) + [ROOT / "README.md", ROOT / "docs" / "conf.py"]:
        text = path.read_text(encoding="utf-8")
        outside = ("DESIGN" + ".md", ".." + "/shared")  # spelled apart so that this check does not cite them itself
        assert not any(ref in text for ref in outside), path.name
