"""The paper's results by their printed numbers and plain names.

dpdesign implements Zong, Wang, Wang and Zhang, "Observer-based Differentially Private
Consensus for Linear Multi-agent Systems".  The paper numbers theorems, corollaries,
definitions, lemmas and remarks with separate counters (one ``\\newtheorem`` each) and
equations consecutively; this module holds that numbering so that every message, docstring
and figure cites a result the way a reader finds it in the paper, e.g.
``cite("mscr1") == "Theorem 2 (mean-square rate, full order)"``.

rename-labels: skip (this file is the label table itself)

Examples
--------
>>> from dpdesign.core.citations import cite
>>> cite("CDPP")
'Corollary 5 (closed-form epsilon, full order)'
>>> cite("obser2")
'eq. (24)'
>>> cite("CDP1", name=False)
'Theorem 5'
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

__all__ = ["PaperResult", "RESULTS", "LABELS", "cite", "result", "for_observer"]

KINDS = ("Theorem", "Corollary", "Definition", "Lemma", "Remark", "eq.")


@dataclass(frozen=True)
class PaperResult:
    """One numbered item of the paper.

    Attributes
    ----------
    kind : str
        ``"Theorem"``, ``"Corollary"``, ``"Definition"``, ``"Lemma"``, ``"Remark"`` or ``"eq."``.
    number : int
        The number the paper prints.
    name : str
        A plain name (what the result is about).
    label : str or None
        The paper's LaTeX ``\\label`` (None for the unlabelled ones).
    """

    kind: str
    number: int
    name: str
    label: str | None = None

    def cite(self, *, name: bool = True) -> str:
        """``"Theorem 2 (mean-square rate, full order)"``; equations as ``"eq. (24)"``."""
        if self.kind == "eq.":
            return f"eq. ({self.number})"
        return f"{self.kind} {self.number} ({self.name})" if name else f"{self.kind} {self.number}"


def _items() -> tuple[PaperResult, ...]:
    T, C, D, E = "Theorem", "Corollary", "Definition", "eq."
    full, red = "full order", "reduced order"
    return (
        # Theorems, in the paper's order (one counter).
        PaperResult(T, 1, f"consensus, {full}", "consen1"),
        PaperResult(T, 2, f"mean-square rate, {full}", "mscr1"),
        PaperResult(T, 3, f"differential privacy, {full}", "DP1"),
        PaperResult(T, 4, f"private consensus, {full}", "DPC"),
        PaperResult(T, 5, f"design for a privacy budget, {full}", "CDP1"),
        PaperResult(T, 6, f"consensus, {red}", "consen2"),
        PaperResult(T, 7, f"mean-square rate, {red}"),
        PaperResult(T, 8, f"differential privacy, {red}", "DP2"),
        PaperResult(T, 9, f"private consensus, {red}"),
        PaperResult(T, 10, f"design for a privacy budget, {red}", "CDP2"),
        # Corollaries (their own counter).
        PaperResult(C, 1, f"consensus under exponentially decaying noise, {full}", "con1"),
        PaperResult(C, 2, f"noisy observer-based stabilisation, {full}", "corostab"),
        PaperResult(C, 3, f"privacy under polynomially decaying noise, {full}", "con2"),
        PaperResult(C, 4, f"privacy under exponentially decaying noise, {full}", "con3"),
        PaperResult(C, 5, f"closed-form epsilon, {full}", "CDPP"),
        PaperResult(C, 6, f"consensus under exponentially decaying noise, {red}", "coro6"),
        PaperResult(C, 7, f"noisy observer-based stabilisation, {red}"),
        PaperResult(C, 8, f"privacy under polynomially decaying noise, {red}", "con4"),
        PaperResult(C, 9, f"privacy under exponentially decaying noise, {red}", "con5"),
        PaperResult(C, 10, f"closed-form epsilon, {red}", "CDPPP"),
        # Definitions, the lemma, the remarks the code refers to.
        PaperResult(D, 1, "mean-square consensus"),
        PaperResult(D, 2, "almost-sure consensus"),
        PaperResult(D, 3, "adjacent outputs", "adjacent"),
        PaperResult(D, 4, "epsilon-differential privacy"),
        PaperResult(D, 5, "mean-square convergence rate"),
        PaperResult("Lemma", 1, "almost-supermartingale convergence", "semi"),
        PaperResult("Remark", 10, "the Riccati consensus gain"),
        PaperResult("Remark", 14, "the approximate bound", "app"),
        PaperResult("Remark", 16, "design freedom in m and c_i", "rmk:design_freedom"),
        # Equations, numbered consecutively through the paper.
        PaperResult(E, 1, "agent dynamics", "mainagent"),
        PaperResult(E, 2, "general observer", "observer"),
        PaperResult(E, 3, "noisy broadcast", "lap"),
        PaperResult(E, 4, "consensus protocol", "control"),
        PaperResult(E, 5, "adjacency envelope", "adj"),
        PaperResult(E, 6, "full-order observer", "obser"),
        PaperResult(E, 7, "closed loop, full order", "comp1"),
        PaperResult(E, 8, "consensus and observer errors in modal coordinates"),
        PaperResult(E, 9, "modal decomposition in the proof of Theorem 1", "zetaq"),
        PaperResult(E, 10, "second-moment bound in the proof of Theorem 1", "sq23"),
        PaperResult(E, 11, "single system", "singles"),
        PaperResult(E, 12, "observer of a single system", "singlesobser"),
        PaperResult(E, 13, "noisy feedback of a single system", "feedbacks"),
        PaperResult(E, 14, "epsilon series, full order", "hp"),
        PaperResult(E, 15, "likelihood ratio bound", "pp"),
        PaperResult(E, 16, "summability of h, polynomial noise", "hbb"),
        PaperResult(E, 17, "exponential envelope condition", "ca"),
        PaperResult(E, 18, "epsilon series under exponential noise"),
        PaperResult(E, 19, "conditions of Theorem 4", "17"),
        PaperResult(E, 20, "closed-form epsilon_i, full order", "epi"),
        PaperResult(E, 21, "budget condition, full order", "mL1"),
        PaperResult(E, 22, "reduced-order coordinates", "resys1"),
        PaperResult(E, 23, "reduced-order coordinates, expanded", "resys2"),
        PaperResult(E, 24, "reduced-order observer", "obser2"),
        PaperResult(E, 25, "reduced-order broadcast", "addlap2"),
        PaperResult(E, 26, "reduced-order protocol", "u2"),
        PaperResult(E, 27, "closed loop, reduced order", "comp2"),
        PaperResult(E, 28, "noisy feedback of a single system, reduced order", "addlap251"),
        PaperResult(E, 29, "epsilon series, reduced order"),
        PaperResult(E, 30, "adjacency in reduced coordinates", "adj2"),
        PaperResult(E, 31, "summability of h, polynomial noise, reduced order", "hbb2"),
        PaperResult(E, 32, "exponential envelope condition, reduced order", "ca2"),
        PaperResult(E, 33, "conditions of Theorem 9"),
        PaperResult(E, 34, "budget condition, reduced order"),
    )


RESULTS: tuple[PaperResult, ...] = _items()
"""Every numbered item dpdesign refers to, in the paper's order per kind."""

LABELS: Mapping[str, PaperResult] = MappingProxyType({r.label: r for r in RESULTS if r.label is not None})
"""The paper's LaTeX label -> its :class:`PaperResult`."""


def cite(label: str, *, name: bool = True) -> str:
    """The printed citation of a paper label.

    Parameters
    ----------
    label : str
        The paper's LaTeX ``\\label``, e.g. ``"mscr1"`` or ``"obser2"``.
    name : bool, default True
        Append the plain name in parentheses (theorem-like items only).

    Returns
    -------
    str
        e.g. ``"Theorem 2 (mean-square rate, full order)"`` or ``"eq. (24)"``.

    Raises
    ------
    DpdesignInputError
        The label is not one of the paper's.

    Examples
    --------
    >>> cite("mscr1")
    'Theorem 2 (mean-square rate, full order)'
    >>> cite("adjacent", name=False)
    'Definition 3'
    """
    from dpdesign.core.errors import DpdesignInputError, explain  # here, so tools can load this table without the package

    try:
        return LABELS[label].cite(name=name)
    except (KeyError, TypeError):
        raise DpdesignInputError(explain("label", "one of the paper's labels (dpdesign.core.citations.LABELS)", repr(label),
                                         "Use e.g. 'mscr1' or 'CDPP'.")) from None


def result(kind: str, number: int) -> PaperResult:
    """The paper's item by printed kind and number, e.g. ``result("Theorem", 7)``.

    Parameters
    ----------
    kind : str
        One of ``"Theorem"``, ``"Corollary"``, ``"Definition"``, ``"Lemma"``, ``"Remark"``, ``"eq."``.
    number : int
        The printed number.

    Returns
    -------
    PaperResult

    Raises
    ------
    DpdesignInputError
        No such item in the table.

    Examples
    --------
    >>> result("Theorem", 7).cite()
    'Theorem 7 (mean-square rate, reduced order)'
    """
    from dpdesign.core.errors import DpdesignInputError, explain

    for item in RESULTS:
        if item.kind == kind and item.number == number:
            return item
    raise DpdesignInputError(explain("kind, number", f"a numbered item of the paper (kinds {', '.join(KINDS)})",
                                     f"{kind!r} {number!r}", "See dpdesign.core.citations.RESULTS for the table."))


#: The paper states each theorem and corollary twice, full order first: item ``n`` (1..5) has its
#: reduced-order twin at ``n + 5`` (Theorem 1 <-> 6, Corollary 5 <-> 10), in both counters.
_TWIN_OFFSET = 5


def for_observer(kind: str, full_number: int, observer: str, *, name: bool = True) -> str:
    """The citation of a full-order result, or of its reduced-order twin, for a design's observer.

    Parameters
    ----------
    kind : str
        ``"Theorem"`` or ``"Corollary"``.
    full_number : int
        The full-order item's printed number (1..5).
    observer : str
        ``"full"`` or ``"reduced"``: the observer of the design being reported.
    name : bool, default True
        Append the plain name in parentheses.

    Returns
    -------
    str
        e.g. ``"Theorem 7 (mean-square rate, reduced order)"``.

    Raises
    ------
    DpdesignInputError
        Not a full-order theorem or corollary, or an unknown observer.

    Examples
    --------
    >>> for_observer("Theorem", 2, "reduced")
    'Theorem 7 (mean-square rate, reduced order)'
    >>> for_observer("Corollary", 5, "full", name=False)
    'Corollary 5'
    """
    from dpdesign.core.errors import DpdesignInputError, explain

    if kind not in ("Theorem", "Corollary") or full_number not in range(1, _TWIN_OFFSET + 1):
        raise DpdesignInputError(explain("kind, full_number", "a full-order theorem or corollary (numbers 1 to 5)",
                                         f"{kind!r} {full_number!r}", "Use e.g. ('Theorem', 2) for the mean-square rate."))
    if observer not in ("full", "reduced"):
        raise DpdesignInputError(explain("observer", "'full' or 'reduced'", repr(observer), "Pass design.observer."))
    return result(kind, full_number + (_TWIN_OFFSET if observer == "reduced" else 0)).cite(name=name)
