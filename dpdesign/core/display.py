"""Text and HTML building blocks of the results' displays: reports wrapped to a width, a compact ``repr``,
and the small HTML tables a notebook shows (``_repr_html_``).

Every result of dpdesign (a design, a verification report, an accuracy, a trade-off) is shown three ways:
``repr`` (one line under :data:`REPR_LIMIT` characters, for lists and debuggers), ``summary()`` (a few
lines) and ``report()`` (everything, lines of at most :data:`REPORT_WIDTH` characters); in Jupyter,
``_repr_html_`` gives a compact table, the verdict, and the whole report folded under it.  This module
holds what those displays share, so that each result's own display module only chooses its rows.

Examples
--------
>>> print(wrap_report("  rate:      holds; " + "a fit of the decay " * 8, width=60))
  rate:      holds; a fit of the decay a fit of the decay a
             fit of the decay a fit of the decay a fit of
             the decay a fit of the decay a fit of the decay
             a fit of the decay
>>> short_repr("Design", [("epsilon", "4.33"), ("certified", "True")])
'Design(epsilon=4.33, certified=True)'
"""

from __future__ import annotations

import html
import re
import textwrap
from typing import Iterable, Sequence

__all__ = ["REPORT_WIDTH", "REPR_LIMIT", "wrap_report", "short_repr", "html_table", "html_display", "number", "cell", "curve_text",
           "curve_html"]

#: The widest line a ``report()`` prints (a terminal, a notebook cell and a text file all show it whole).
REPORT_WIDTH = 100
#: The longest ``repr`` of a result.
REPR_LIMIT = 400

# A label that starts a line ("  rate:      ", "  epsilon = ", "  note: "): its continuation lines align after it.
_LABEL = re.compile(r"^(\s*(?:[A-Za-z][\w ()'/.-]{0,24}?(?::|\s=)\s+))\S")


def _hanging_indent(line: str) -> str:
    """Where a wrapped line's continuations start.

    After the label of a line that opens an entry ("  rate:      ", at most four spaces in); under the
    text of a line that already continues one (deeper indentation); else four spaces further in.
    """
    indent = len(line) - len(line.lstrip())
    found = _LABEL.match(line)
    if indent <= 4 and found and len(found.group(1)) <= 40:
        return " " * len(found.group(1))
    return " " * (indent if indent > 4 else indent + 4)


def wrap_report(text: str, width: int = REPORT_WIDTH) -> str:
    """``text`` with every line longer than ``width`` wrapped at spaces, continuations under its label.

    Shorter lines (tables among them) are kept as they are; a single word longer than the width
    is never split.

    Parameters
    ----------
    text : str
        A report, lines separated by newlines.
    width : int
        The widest line wanted.

    Returns
    -------
    str
    """
    out: list[str] = []
    for line in text.splitlines():
        if len(line) <= width:
            out.append(line)
            continue
        indent = line[: len(line) - len(line.lstrip())]
        out.extend(textwrap.wrap(line.strip(), width=width, initial_indent=indent, subsequent_indent=_hanging_indent(line),
                                 break_long_words=False, break_on_hyphens=False) or [line])
    return "\n".join(out)


def short_repr(kind: str, fields: Iterable[tuple[str, str]], limit: int = REPR_LIMIT) -> str:
    """``kind(name=value, ...)``, cut to ``limit`` characters (an ellipsis says where).

    Parameters
    ----------
    kind : str
        The class name.
    fields : iterable of (name, value text)
        Already formatted values, most telling first.
    limit : int
        The longest result.

    Returns
    -------
    str
    """
    text = f"{kind}(" + ", ".join(f"{name}={value}" for name, value in fields) + ")"
    return text if len(text) <= limit else text[: limit - 4] + "...)"


def number(value: float | None, digits: int = 4) -> str:
    """A number as a report shows it: ``digits`` significant digits, "n/a" for None or nan, "inf" for infinity."""
    if value is None or value != value:
        return "n/a"
    return format(float(value), f".{digits}g")


def html_table(headers: Sequence[str], rows: Iterable[Sequence[object]], *, caption: str | None = None) -> str:
    """A small HTML table, every cell escaped (numbers right-aligned by the notebook's own style).

    Parameters
    ----------
    headers : sequence of str
    rows : iterable of sequences
        One sequence of cells per row, as long as ``headers``.
    caption : str, optional

    Returns
    -------
    str
    """
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(cell))}</td>" for cell in row) + "</tr>" for row in rows)
    cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
    return f'<table class="dpdesign-table">{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def html_display(title: str, verdict: str, ok: bool | None, tables: Sequence[str], report: str) -> str:
    """The notebook display of a result: its title, the verdict (green, red or plain), tables, and the full report folded.

    Parameters
    ----------
    title : str
        What the result is, e.g. "dpdesign design (full-order observer, method=auto)".
    verdict : str
        One sentence: certified or not, holds or fails, what the curve shows.
    ok : bool or None
        Colours the verdict (None: neutral).
    tables : sequence of str
        HTML from :func:`html_table`.
    report : str
        The whole ``report()`` text, shown in a ``<details>`` block.

    Returns
    -------
    str
    """
    colour = {True: "#1a7f37", False: "#cf222e", None: "inherit"}[ok]
    return ('<div class="dpdesign-display">'
            f"<p><strong>{html.escape(title)}</strong><br>"
            f'<span style="color: {colour}; font-weight: bold">{html.escape(verdict)}</span></p>'
            + "".join(tables)
            + f"<details><summary>full report</summary><pre>{html.escape(report)}</pre></details></div>")


# A column of a curve's table: its header, one value per budget (nan where nothing was designed), the number format.
_Column = tuple[str, Sequence[float], str]


def cell(value: float, fmt: str) -> str:
    """A table entry: the number in ``fmt``, or "no design" where there is none (nan)."""
    return "no design" if value != value else format(float(value), fmt)


def curve_text(title: str, eps_star: Sequence[float], columns: Sequence[_Column]) -> str:
    """A trade-off curve as text: the title, then one row per budget and one column per curve.

    Parameters
    ----------
    title : str
        What the curve is and how its budgets are priced.
    eps_star : sequence of float
        The budgets (the rows).
    columns : sequence of (header, values, format)
        One per curve; a nan value reads "no design".

    Returns
    -------
    str
        Wrapped to :data:`REPORT_WIDTH` characters (the title; a table wider than that keeps its rows whole).
    """
    widths = [max(len(head), 10) for head, _, _ in columns]
    lines = [title, f"  {'eps*':>9s} " + " ".join(f"{head:>{w}s}" for (head, _, _), w in zip(columns, widths))]
    for k, e in enumerate(eps_star):
        lines.append(f"  {e:9.4g} " + " ".join(f"{cell(vals[k], fmt):>{w}s}" for (_, vals, fmt), w in zip(columns, widths)))
    return wrap_report("\n".join(lines))


def curve_html(title: str, verdict: str, eps_star: Sequence[float], columns: Sequence[_Column], report: str) -> str:
    """The notebook display of a trade-off curve: the verdict, the table of budgets against curves, the text folded."""
    rows = [[format(float(e), ".4g"), *(cell(vals[k], fmt) for _, vals, fmt in columns)] for k, e in enumerate(eps_star)]
    return html_display(title, verdict, None, [html_table(["eps*", *(head for head, _, _ in columns)], rows)], report)
