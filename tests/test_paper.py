"""The paper's numbering (dpdesign.core.citations) and the label rewriter (tools/rename_labels.py).

rename-labels: skip (this file spells raw labels on purpose)
"""

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from dpdesign import DpdesignInputError
from dpdesign.core.citations import LABELS, RESULTS, cite, result

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("rename_labels", ROOT / "tools" / "rename_labels.py")
rl = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rl)

CITED = re.compile(r"(?:Theorems?|Corollary|Corollaries|Definition|Lemma|eqs?\.)\s+\(?`{0,2}([A-Za-z][A-Za-z0-9]*)")


def test_numbers_are_consecutive_per_kind():
    for kind in ("Theorem", "Corollary", "Definition", "eq."):
        numbers = [r.number for r in RESULTS if r.kind == kind]
        assert numbers == list(range(1, len(numbers) + 1)), kind
    assert len({r.label for r in RESULTS if r.label}) == len([r for r in RESULTS if r.label])


def _numbering_table() -> dict[str, str]:
    """label -> citation, from the table of docs/paper_numbering.rst (verified by hand against the LaTeX source)."""
    page = (ROOT / "docs" / "paper_numbering.rst").read_text(encoding="utf-8")
    rows = re.findall(r"^   \* - (.+)\n     - .*\n     - ``([^`]+)``", page, flags=re.M)
    return {label: citation.strip() for citation, label in rows}


def test_every_label_cites_what_the_documented_table_prints():
    """cite() against the independent table of the docs, and the paper's own cross-references:
    its closed forms are "Corollary 5 and Corollary 10" and its first equation "the system (1)"."""
    table = _numbering_table()
    assert len(table) >= 20 and set(table) == {label for label in LABELS}, set(table) ^ set(LABELS)
    for label, citation in table.items():
        assert cite(label) == citation, label
    closed = [r for r in RESULTS if r.kind == "Corollary" and "closed-form epsilon" in r.cite()]
    assert [r.number for r in closed] == [5, 10]
    assert result("eq.", 1).cite(name=False) == "eq. (1)"


def test_cite_rejects_unknown_labels():
    with pytest.raises(DpdesignInputError, match="label"):
        cite("nosuchlabel")
    with pytest.raises(DpdesignInputError):
        result("Theorem", 99)


def test_cite_covers_every_label_the_repository_cites():
    """Every label written after a kind word anywhere in the sources is in the table."""
    unknown = set()
    for path in rl.iter_files([ROOT / p for p in rl.DEFAULT_PATHS]):
        text = path.read_text(encoding="utf-8")
        if rl.SKIP_MARK in text:
            continue
        for label in CITED.findall(text):
            if not label[0].isdigit() and label not in LABELS and label not in {"after", "of", "by", "in"}:
                unknown.add((path.name, label))
    assert not unknown, f"labels cited but not in dpdesign.core.citations: {sorted(unknown)}"


@pytest.mark.parametrize("raw, printed", [
    ("Theorem mscr1", "Theorem 2 (mean-square rate, full order)"),
    ("Theorem ``mscr1``.", "Theorem 2 (mean-square rate, full order)."),
    ("Corollary `CDPP`:", "Corollary 5 (closed-form epsilon, full order):"),
    ("Corollary CDP1", "Theorem 5 (design for a privacy budget, full order)"),
    ("Theorems ``CDP1``, ``CDP2``", "Theorems 5 (design for a privacy budget, full order), 10 (design for a privacy budget, reduced order)"),
    ("(eq. ``addlap2``)", "(eq. (25))"),
    ("eqs. (``lap``), (``u2``)", "eqs. (3), (26)"),
    ("Definition ``adjacent``", "Definition 3 (adjacent outputs)"),
    ("the remark after Theorem ``mscr1``", "Remark 10 (the Riccati consensus gain)"),
    ("CDPPP claims 5.0", "Corollary 10 (closed-form epsilon, reduced order) claims 5.0"),
    ("Corollaries ``con2``-``con5``", "Corollaries 3 (privacy under polynomially decaying noise, full order), "
     "4 (privacy under exponentially decaying noise, full order), 8 (privacy under polynomially decaying noise, reduced order), "
     "9 (privacy under exponentially decaying noise, reduced order)"),
    ("see " + "DESIGN" + ".md s.5", "see docs/theory.rst"),  # spelled apart: the repository cites no outside file
    ("on issue" " 4's recipe", "on the benchmark recipe"),  # spelled apart, like the reference above
])
def test_rewrite_prose(raw, printed):
    assert rl.rewrite_prose(raw) == printed
    assert rl.rewrite_prose(printed) == printed, "not idempotent"
    assert rl._findings(printed, "x") == []


@pytest.mark.parametrize("text", [
    "the observer argument", "``observer``", "adjacent outputs", "Sinopoli et al., Theorem 5",
    "epsilon_cdpp(l, g)", "u2 = 3", "control.StateSpace", "Theorem 2 (mean-square rate, full order)",
])
def test_rewrite_leaves_ordinary_words_alone(text):
    assert rl.rewrite_prose(text) == text


def test_rewrite_python_touches_strings_and_comments_only():
    source = 'mscr1 = 1  # Theorem mscr1\nprint(f"vs Theorem mscr1 {mscr1:.4f}")\n'
    out = rl.rewrite_python(source)
    assert out.startswith("mscr1 = 1  # Theorem 2 (mean-square rate, full order)\n")
    assert 'f"vs Theorem 2 (mean-square rate, full order) {mscr1:.4f}"' in out
    compile(out, "x", "exec")


def test_check_and_rewrite_on_files(tmp_path):
    (tmp_path / "a.md").write_text("Theorem ``DP1`` and Corollary CDPPP.\n")
    nb = {"cells": [{"cell_type": "markdown", "metadata": {}, "source": ["eq. `obser`\n"]},
                    {"cell_type": "code", "metadata": {}, "execution_count": 1, "source": ["print(cite('CDP1'), 'by Theorem CDP1')"],
                     "outputs": [{"output_type": "stream", "name": "stdout", "text": ["Theorem mscr1\n"]}]}],
          "metadata": {}, "nbformat": 4, "nbformat_minor": 5}
    (tmp_path / "n.ipynb").write_text(json.dumps(nb))
    (tmp_path / "skip.py").write_text("# rename-labels: skip\n# Theorem mscr1\n")
    tool = [sys.executable, str(ROOT / "tools" / "rename_labels.py")]
    before = subprocess.run([*tool, "--check", str(tmp_path)], capture_output=True, text=True)
    assert before.returncode == 1 and "a.md:1" in before.stdout and "cell 1 output" in before.stdout
    subprocess.run([*tool, "--rewrite", str(tmp_path)], check=True, capture_output=True)
    assert (tmp_path / "a.md").read_text() == ("Theorem 3 (differential privacy, full order) and "
                                               "Corollary 10 (closed-form epsilon, reduced order).\n")
    cells = json.loads((tmp_path / "n.ipynb").read_text())["cells"]
    assert cells[0]["source"] == ["eq. (6)\n"]
    # a string that is only a label is data (an argument of cite) and stays; prose around a label is rewritten
    assert cells[1]["source"] == ["print(cite('CDP1'), 'by Theorem 5 (design for a privacy budget, full order)')"]
    after = subprocess.run([*tool, "--check", str(tmp_path)], capture_output=True, text=True)
    assert after.stdout.count("\n") == 2 and "cell 1 output" in after.stdout  # outputs wait for a re-run
    assert "skip.py" not in after.stdout


@pytest.mark.skipif(not os.environ.get("DPDESIGN_PAPER_TEX"), reason="set DPDESIGN_PAPER_TEX to the paper's .tex file")
def test_numbering_against_the_latex_source():
    """Count \\newtheorem environments and numbered equations in the .tex; compare with the table."""
    tex = Path(os.environ["DPDESIGN_PAPER_TEX"]).read_text(encoding="utf-8")
    counters = {"theorem": "Theorem", "corollary": "Corollary", "definition": "Definition", "lemma": "Lemma",
                "remark": "Remark", "equation": "eq."}
    count = dict.fromkeys(counters.values(), 0)
    found = {}
    for m in re.finditer(r"\\begin\{(theorem|corollary|definition|lemma|remark|equation)\}(\[[^\]]*\])?\s*(?:\\label\{([^}]*)\})?", tex):
        kind = counters[m.group(1)]
        count[kind] += 1
        if m.group(3):
            found[m.group(3)] = (kind, count[kind])
    for label, item in LABELS.items():
        assert found[label] == (item.kind, item.number), label


def test_doctests_of_the_documentation_modules():
    import doctest

    import matplotlib

    matplotlib.use("Agg")
    import dpdesign.core.citations
    import dpdesign.plots

    for module in (dpdesign.core.citations, dpdesign.plots):
        failed, tried = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
        assert tried > 0 and failed == 0, module.__name__
