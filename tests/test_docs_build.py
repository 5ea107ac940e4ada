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


def _commands(text: str, start: str) -> set[str]:
    """The shell commands in ``text`` that begin with ``start`` (after an optional ``#`` comment line)."""
    return {line.strip() for line in text.splitlines() if line.strip().startswith(start)}


def test_readme_and_getting_started_give_the_same_docs_and_test_commands():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    started = (ROOT / "docs" / "getting_started.rst").read_text(encoding="utf-8")
    for start in ('python -m pip install ".[docs]"', 'python -m pip install ".[test]"'):
        ours, theirs = _commands(readme, start), _commands(started, start)
        assert len(ours) == 1 and ours == theirs, (start, ours, theirs)


def test_the_docs_need_nothing_but_pip():
    """MathJax comes from the docs extra (sphinx-mathjax-offline): no npm step, no hand-installed folder."""
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert '"sphinx-mathjax-offline' in pyproject.split("docs = [", 1)[1].split("]", 1)[0]
    conf = (ROOT / "docs" / "conf.py").read_text(encoding="utf-8")
    assert '"sphinx-mathjax-offline"' in conf
    for path in [ROOT / ".ci" / "run", ROOT / "docs" / "conf.py", ROOT / "README.md", ROOT / "tests" / "test_docs_offline.py",
                 *sorted((ROOT / "docs").glob("*.rst"))]:
        text = path.read_text(encoding="utf-8")
        assert "npm " not in text and "_mathjax" not in text, path.name
