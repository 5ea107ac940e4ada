#!/usr/bin/env python
"""Rewrite the paper's raw LaTeX labels into printed citations, or list the ones left.

    python tools/rename_labels.py --rewrite [PATHS ...]   # rewrite in place (idempotent)
    python tools/rename_labels.py --check [PATHS ...]     # exit 1 listing every raw label left

PATHS default to the repository's sources (dpdesign, tests, tools, notebooks, docs,
benchmarks, README.md).  What is rewritten, and only in prose (Markdown and reST files,
notebook Markdown cells, and the strings and comments of Python code, found with
:mod:`tokenize` so code itself is never touched):

* a kind word followed by labels: ``Theorem mscr1``, ``Theorem ``mscr1````,
  ``Corollary `CDPP```, ``Theorems ``CDP1``, ``CDP2````, ``eq. ``obser2````,
  ``eqs. (``lap``), (``u2``)`` -> ``Theorem 2 (mean-square rate, full order)``, ``eq. (24)``, ...;
  a label of another kind than the word gets its own kind (the paper's "Corollary CDP1" is
  Theorem 5);
* a label in backticks that cannot be anything else (``mscr1``, ``CDPPP``, ``obser2``);
* a bare distinctive label (``CDPPP claims 5.0``);
* "the remark after Theorem mscr1" -> "Remark 10 (the Riccati consensus gain)";
* references to the team's design notes (its internal design page, "section 5") -> the docs' theory page,
  and a tracker reference to the benchmark's recipe -> "the benchmark recipe".

Labels that are ordinary words (``observer``, ``control``, ``adjacent``, ...) are only
rewritten after a kind word.  A file that contains the line ``rename-labels: skip`` is left
alone (the label table and the tests of this tool).  ``--check`` also reads the committed
outputs of notebooks (text a user sees), and flags any reference to the team's internal design page, ``shared/``
or a numbered issue of the tracker.
"""

from __future__ import annotations

import argparse
import importlib.util
import io
import json
import re
import sys
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _load_table():
    """dpdesign/core/citations.py on its own: the table needs nothing of the package (and the package is slow to import)."""
    spec = importlib.util.spec_from_file_location("_dpdesign_paper_table", ROOT / "dpdesign" / "core" / "citations.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look the module up while the class is built
    spec.loader.exec_module(module)
    return module.LABELS, module.PaperResult


LABELS, PaperResult = _load_table()

SKIP_MARK = "rename-labels: skip"
DEFAULT_PATHS = ("dpdesign", "tests", "tools", "notebooks", "docs", "benchmarks", "README.md")
SUFFIXES = {".py", ".md", ".rst", ".txt", ".ipynb"}
SKIP_DIRS = {"_build", ".ipynb_checkpoints", "__pycache__", ".git", "generated", ".ci-venv"}
BUILD_COPIES = (ROOT / "docs" / "notebooks",)  # the docs build copies the notebooks here (ignored by git)

# How freely a label may be matched: bare in prose, in backticks, or only after a kind word.
_COMMON_WORDS = {"observer", "control", "lap", "adjacent", "adj", "pp", "ca", "hp", "epi", "singles", "feedbacks",
                 "semi", "app", "17", "rmk:design_freedom"}
_BACKTICK_ONLY = {"u2", "adj2", "ca2", "hbb", "hbb2", "coro6"}
BARE = sorted((lab for lab in LABELS if lab not in _COMMON_WORDS | _BACKTICK_ONLY), key=len, reverse=True)
BACKTICKED = sorted((lab for lab in LABELS if lab not in _COMMON_WORDS), key=len, reverse=True)
ANY = sorted((lab for lab in LABELS if not lab.isdigit()), key=len, reverse=True)

_alt = lambda labels: "|".join(re.escape(x) for x in labels)  # noqa: E731
_KIND_WORDS = {"Theorem": "Theorem", "Theorems": "Theorem", "Corollary": "Corollary", "Corollaries": "Corollary",
               "Definition": "Definition", "Definitions": "Definition", "Lemma": "Lemma", "Remark": "Remark",
               "eq.": "eq.", "eqs.": "eq.", "Eq.": "eq.", "Eqs.": "eq.", "eq": "eq.", "equation": "eq.", "Equation": "eq."}
_PLURAL = {"Theorem": "Theorems", "Corollary": "Corollaries", "Definition": "Definitions", "Lemma": "Lemmas",
           "Remark": "Remarks", "eq.": "eqs."}
_NAME = rf"(?:{_alt(ANY)})(?!\w)"
_TOKEN = rf"(?:\(`{{0,2}}{_NAME}`{{0,2}}\)|`{{0,2}}{_NAME}`{{0,2}})"
_SEP = r"(?:,\s+and\s+|,\s*|\s+and\s+|\s+or\s+|\s*/\s*)"
_RUN = re.compile(rf"(?<![\w.])(?P<kind>Theorems?|Corollary|Corollaries|Definitions?|Lemma|Remark|[Ee]qs?\.|[Ee]quation)\s+"
                  rf"(?P<items>{_TOKEN}(?:{_SEP}{_TOKEN})*)")
_ITEM = re.compile(rf"\(`{{0,2}}(?P<plabel>{_alt(ANY)})`{{0,2}}\)|`{{0,2}}(?P<label>{_alt(ANY)})`{{0,2}}")
_RANGE = re.compile(r"``con(\d)``-``con(\d)``")
_BACKTICK = re.compile(rf"`{{1,2}}(?P<label>{_alt(BACKTICKED)})`{{1,2}}")
_BARE = re.compile(rf"(?<![\w`./-])(?P<label>{_alt(BARE)})(?![\w`-])")
_REMARK = re.compile(r"(?P<the>[Tt]he )?[Rr]emark after Theorem\s+`{0,2}mscr1`{0,2}")
_NOTES = [
    (re.compile(r"DESIGN\.md,?\s+(?:s\.|section|sec\.|§)\s*7"), "docs/theory.rst (numerical notes)"),
    (re.compile(r"DESIGN\.md,?\s+(?:s\.|section|sec\.|§)\s*\d"), "docs/theory.rst"),
    (re.compile(r"issue [0-9]'s recipe"), "the benchmark recipe"),
    (re.compile(r" \(issue \d+\)"), ""),
]
# What --check reports beyond raw labels: references to things outside the repository.
_OUTSIDE = re.compile(r"DESIGN\.md|\.\./shared|shared/paper|\bissue \d+\b")


def _label(m: re.Match) -> str:
    return m.group("plabel") or m.group("label")


def _render(kind_word: str, items: str) -> str:
    """Replace every label token of a run; keep the separators."""
    results = [LABELS[_label(m)] for m in _ITEM.finditer(items)]
    if len(results) == 1:
        return results[0].cite()
    if len({r.kind for r in results}) == 1:
        return f"{_PLURAL[results[0].kind]} " + _ITEM.sub(lambda m: _short(LABELS[_label(m)]), items)
    return _ITEM.sub(lambda m: LABELS[_label(m)].cite(), items)


def _short(item: PaperResult) -> str:
    return f"({item.number})" if item.kind == "eq." else f"{item.number} ({item.name})"


def _expand_range(m: re.Match) -> str:
    """``con2``-``con5`` names four corollaries whose printed numbers are not a range (3, 4, 8, 9)."""
    return ", ".join(f"``con{k}``" for k in range(int(m.group(1)), int(m.group(2)) + 1))


def rewrite_prose(text: str) -> str:
    """Rewrite every raw label and outside reference in a piece of prose (idempotent)."""
    text = _RANGE.sub(_expand_range, text)
    text = _REMARK.sub(lambda m: "Remark 10 (the Riccati consensus gain)", text)
    text = _RUN.sub(lambda m: _render(m.group("kind"), m.group("items")), text)
    text = _BACKTICK.sub(lambda m: LABELS[m.group("label")].cite(), text)
    text = _BARE.sub(lambda m: LABELS[m.group("label")].cite(), text)
    for pattern, repl in _NOTES:
        text = pattern.sub(repl, text)
    return text


def _python_spans(source: str) -> list[tuple[int, int]] | None:
    """Character spans of string and comment tokens, or None if the code does not tokenize."""
    starts = [0]
    for line in source.splitlines(keepends=True):
        starts.append(starts[-1] + len(line))
    spans = []
    try:
        for tok in tokenize.generate_tokens(io.StringIO(source).readline):
            if tok.type in (tokenize.STRING, tokenize.COMMENT) or tok.type == getattr(tokenize, "FSTRING_MIDDLE", -1):
                (r0, c0), (r1, c1) = tok.start, tok.end
                spans.append((starts[r0 - 1] + c0, starts[r1 - 1] + c1))
    except (tokenize.TokenError, IndentationError, SyntaxError):
        return None
    return spans


_FSTRING_PREFIX = re.compile(r"^[rRbBuU]*[fF][rRbBuU]*['\"]")


_BARE_STRING = re.compile(r"[rRbBuU]*(['\"])([A-Za-z0-9_:]+)\1")


def _rewrite_string_token(text: str) -> str:
    """Rewrite a string or comment token; in an f-string, only outside its ``{...}`` fields.

    A string that is nothing but a label (``cite("mscr1")``) is data, not prose: it stays.
    """
    bare = _BARE_STRING.fullmatch(text)
    if bare and bare.group(2) in LABELS:
        return text
    if not _FSTRING_PREFIX.match(text):
        return rewrite_prose(text)
    out, literal, depth, i = [], [], 0, 0
    while i < len(text):
        ch = text[i]
        if depth == 0 and text.startswith("{{", i):
            literal.append("{{")
            i += 2
            continue
        if ch == "{":
            if depth == 0:
                out.append(rewrite_prose("".join(literal)))
                literal = []
            depth += 1
            out.append(ch)
        elif ch == "}" and depth > 0:
            depth -= 1
            out.append(ch)
        elif depth > 0:
            out.append(ch)
        else:
            literal.append(ch)
        i += 1
    out.append(rewrite_prose("".join(literal)))
    return "".join(out)


def rewrite_python(source: str) -> str:
    """Rewrite labels inside the strings and comments of Python source only."""
    spans = _python_spans(source)
    if spans is None:  # magics or broken code: leave it to --check
        return source
    out, last = [], 0
    for a, b in spans:
        out.append(source[last:a])
        out.append(_rewrite_string_token(source[a:b]))
        last = b
    out.append(source[last:])
    return "".join(out)


def rewrite_notebook(text: str) -> str:
    """Rewrite Markdown cells and the strings/comments of code cells; outputs stay as they are."""
    nb = json.loads(text)
    for cell in nb.get("cells", []):
        src = "".join(cell.get("source", []))
        new = rewrite_prose(src) if cell.get("cell_type") == "markdown" else rewrite_python(src)
        if new != src:
            cell["source"] = new.splitlines(keepends=True)
    return json.dumps(nb, indent=1, ensure_ascii=False) + "\n"


def rewrite_file(path: Path) -> bool:
    """Rewrite one file in place; True when it changed."""
    text = path.read_text(encoding="utf-8")
    if SKIP_MARK in text:
        return False
    if path.suffix == ".py":
        new = rewrite_python(text)
    elif path.suffix == ".ipynb":
        new = rewrite_notebook(text)
        if json.loads(new) == json.loads(text):
            return False
    else:
        new = rewrite_prose(text)
    if new != text:
        path.write_text(new, encoding="utf-8")
        return True
    return False


_CITE_CALL = re.compile(r"""cite\(\s*(['"])[A-Za-z0-9_:]+\1""")


def _findings(text: str, where: str) -> list[str]:
    """Raw labels and outside references left in a piece of text (one entry per place)."""
    found = []
    for lineno, line in enumerate(text.splitlines(), 1):
        line = _CITE_CALL.sub("cite(", line)  # a label passed to cite() is data, not a raw citation
        spans = sorted(((m.start(), m.end(), m.group(0)) for pat in (_REMARK, _RUN, _BACKTICK, _BARE, _OUTSIDE)
                        for m in pat.finditer(line)), key=lambda s: (s[0], -s[1]))
        end = -1
        for a, b, hit in spans:
            if a >= end:
                found.append(f"{where}:{lineno}: {hit.strip()}")
            end = max(end, b)
    return found


def check_file(path: Path) -> list[str]:
    """Every raw label or outside reference left in one file (notebook outputs included)."""
    text = path.read_text(encoding="utf-8")
    if SKIP_MARK in text:
        return []
    if path.suffix != ".ipynb":
        return _findings(text, str(path))
    found = []
    for k, cell in enumerate(json.loads(text).get("cells", [])):
        found += _findings("".join(cell.get("source", [])), f"{path}[cell {k}]")
        for out in cell.get("outputs", []):
            shown = out.get("text") or out.get("data", {}).get("text/plain") or ""
            found += _findings("".join(shown), f"{path}[cell {k} output]")
    return found


def iter_files(paths) -> list[Path]:
    """The files under ``paths`` that may carry labels."""
    files = []
    for p in map(Path, paths):
        if p.is_file():
            files.append(p)
        elif p.is_dir():
            files += [f for f in sorted(p.rglob("*")) if f.is_file() and f.suffix in SUFFIXES
                      and not SKIP_DIRS.intersection(f.parts)
                      and not any(f.resolve().is_relative_to(c) for c in BUILD_COPIES)]
    return files


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--rewrite", action="store_true", help="rewrite raw labels in place")
    mode.add_argument("--check", action="store_true", help="list every raw label left; exit 1 if any")
    parser.add_argument("paths", nargs="*", help=f"files or folders (default: {' '.join(DEFAULT_PATHS)})")
    args = parser.parse_args(argv)
    paths = args.paths or [str(ROOT / p) for p in DEFAULT_PATHS]
    files = iter_files(paths)
    if args.rewrite:
        changed = [f for f in files if rewrite_file(f)]
        for f in changed:
            print(f"rewrote {f}")
        print(f"{len(changed)} of {len(files)} files changed")
        return 0
    found = [hit for f in files for hit in check_file(f)]
    for hit in found:
        print(hit)
    print(f"{len(found)} raw labels or outside references in {len(files)} files")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
