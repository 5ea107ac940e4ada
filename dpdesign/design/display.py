"""How a :class:`~dpdesign.Design` and an :class:`~dpdesign.design.agreement_offset.Accuracy` show themselves:
a short ``repr``, a ``summary()`` of a few lines, and a notebook table (``_repr_html_``).

The full text stays ``report()``; these displays only choose what a reader looks at first: whether the
design is certified, the epsilon it claims against the budget, the rate, and one row per class of agents
(agents with the same degree and noise schedule have the same epsilon).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dpdesign.privacy.mechanism import Gaussian
from dpdesign.core.display import html_display, html_table, number, short_repr, wrap_report
from dpdesign.model.switching import SwitchingNetwork

__all__ = ["design_repr", "design_summary", "design_html", "agent_classes", "accuracy_repr", "accuracy_summary",
           "accuracy_html", "condition_lines", "paper_applies", "agent_name", "degree_text"]


def agent_name(label: Any) -> str:
    """An agent's name as the reports print it (at most 16 characters)."""
    text = str(label)
    return text if len(text) <= 16 else text[:15] + "~"


def degree_text(network: Any, agent: int) -> str:
    """An agent's degree as the reports print it: one number, or one per graph of a switching network."""
    if isinstance(network, SwitchingNetwork):
        return "/".join(f"{d:.3g}" for d in network.degree_table[:, agent])
    return f"{network.degrees[agent]:.4g}"


def _mechanism(design: Any) -> str:
    if isinstance(design.mechanism, Gaussian):
        return f"Gaussian noise, (epsilon, delta)-DP at delta = {design.delta:g}"
    return "Laplace noise, pure epsilon-DP"


def _topology(design: Any) -> str:
    net = design.network
    if design.switching:
        return f"{net.N} agents switching among {len(net.graphs)} graphs"
    return f"{net.N} agents on a{' directed' if net.directed else 'n undirected'} graph"


def _budget(design: Any) -> str:
    if not design.eps_star:
        return ""
    return f" (budget eps_star = {design.eps_star:g}" + (f" over {design.runs} runs" if design.runs > 1 else "") + ")"


def _verdict(design: Any) -> str:
    return "certified: every required condition holds" if design.certified else \
        "NOT certified: failing " + ", ".join(design.failing)


def design_repr(design: Any) -> str:
    """One line under 400 characters: how the design was made, its size, epsilon, rate and verdict."""
    fields = [("observer", repr(design.observer)), ("method", repr(design.method)), ("accountant", repr(design.accountant)),
              ("noise", repr(design.noise)), ("agents", str(design.network.N)), ("epsilon", number(design.epsilon, 5)),
              ("eps_star", "None" if design.eps_star is None else f"{design.eps_star:g}"), ("rate", number(design.rate, 5)),
              ("certified", str(design.certified))]
    return short_repr("Design", fields)


def agent_classes(design: Any) -> list[tuple[str, str, float, float, float]]:
    """Agents grouped by what their epsilon depends on: (agents, degree text, c_i, g_i, epsilon_i), in agent order."""
    groups: dict[tuple, list[int]] = {}
    for i in range(design.network.N):
        key = (degree_text(design.network, i), float(design.c[i]), float(design.g[i]), float(design.epsilon_i[i]))
        groups.setdefault(key, []).append(i)
    rows = []
    for (degree, c, g, eps), agents in groups.items():
        names = [agent_name(design.network.labels[i]) for i in agents]
        who = ", ".join(names[:4]) + (f", ... ({len(names)} agents)" if len(names) > 4 else "")
        rows.append((who, degree, c, g, eps))
    return rows


def design_summary(design: Any) -> str:
    """A few lines: what the design is, epsilon against the budget, the rate, the agent classes, the verdict."""
    classes = agent_classes(design)
    eps = design.epsilon_i
    lines = [f"dpdesign design: {design.observer}-order observer, method={design.method}, accountant={design.accountant}; "
             f"{_mechanism(design)}; {_topology(design)}",
             f"  epsilon = {number(design.epsilon, 5)}{_budget(design)}; "
             + (f"every agent the same ({len(classes)} class of agents)" if len(classes) == 1 else
                f"per agent {number(np.min(eps), 5)} to {number(np.max(eps), 5)} in {len(classes)} classes of agents"),
             f"  rate    = {number(design.rate, 5)} (consensus {number(design.rate_parts['consensus'])}, observer "
             f"{number(design.rate_parts['observer'])}, noise max g_i {number(design.rate_parts['noise'])}; smaller is faster)",
             f"  {_verdict(design)}; design.report() has the gains, every agent and every condition"]
    return wrap_report("\n".join(lines))


def design_html(design: Any) -> str:
    """The notebook display: the verdict, the main numbers, the agent classes, the conditions, the report folded."""
    main = html_table(("quantity", "value"), [
        ("epsilon (largest epsilon_i)", number(design.epsilon, 6) + _budget(design)),
        ("rate (smaller is faster)", number(design.rate, 6)),
        ("rate parts: consensus, observer, noise", ", ".join(number(design.rate_parts[k]) for k in ("consensus", "observer", "noise"))),
        ("noise", _mechanism(design)),
        ("graph", _topology(design)),
        ("made by", f"{design.observer}-order observer, method={design.method}, accountant={design.accountant}"),
    ])
    classes = html_table(("agents", "degree", "c_i", "g_i", "epsilon_i"),
                         [(who, deg, number(c), f"{g:.6f}", number(e, 6)) for who, deg, c, g, e in agent_classes(design)],
                         caption="agent classes (same degree and noise schedule: same epsilon)")
    conditions = html_table(("condition", "value", "bound", "holds", "theorem"),
                            [(c.name, number(c.value, 5), number(c.bound, 4),
                              ("yes" if c.holds else "NO") if c.required else ("(yes)" if c.holds else "(no)") + " not required",
                              c.theorem) for c in design.conditions],
                            caption="conditions")
    title = f"dpdesign design ({design.observer}-order observer, method={design.method}, accountant={design.accountant})"
    return html_display(title, _verdict(design), design.certified, [main, classes, conditions], design.report())


def accuracy_repr(accuracy: Any) -> str:
    """One line: the deviation the noise adds to the agreement, its kind, and the design's epsilon and rate."""
    fields = [("deviation", number(accuracy.deviation, 5)), ("deviation_kind", repr(accuracy.deviation_kind)),
              ("offset_mean_square", number(accuracy.offset.mean_square, 5)), ("kind", repr(accuracy.offset.kind)),
              ("steps", str(accuracy.steps)), ("epsilon", number(accuracy.epsilon, 5)), ("rate", number(accuracy.rate, 5))]
    return short_repr("Accuracy", fields)


def accuracy_summary(accuracy: Any) -> str:
    """A few lines: the shift of the agreement, what A does with it, the added disagreement."""
    lines = [f"dpdesign accuracy of a design with epsilon = {number(accuracy.epsilon, 5)}, rate = {number(accuracy.rate, 5)}",
             f"  the noise shifts the agreement like an initial-state shift zeta: E||zeta||^2 = "
             f"{number(accuracy.offset.mean_square)} (smaller is more accurate); modes: {accuracy.offset.kind}",
             f"  deviation ({accuracy.deviation_kind}) = {number(accuracy.deviation)}"
             + ("" if accuracy.disagreement_cost is None else
                f"; added disagreement between agents, summed over k: {number(accuracy.disagreement_cost)}")]
    return wrap_report("\n".join(lines))


def accuracy_html(accuracy: Any) -> str:
    """The notebook display of an Accuracy: its numbers as a table, the fate of the shift, the report folded."""
    rows = [("E||zeta||^2 (the agreement's shift)", number(accuracy.offset.mean_square, 5)),
            (f"deviation ({accuracy.deviation_kind}, what objective='accuracy' minimises)", number(accuracy.deviation, 5)),
            ("unstable/marginal modes of A", f"{accuracy.offset.dimension} ({accuracy.offset.kind})"),
            ("limit of E||xbar - xbar_0||^2", "none (it oscillates)" if accuracy.limit is None else
             "none (it grows without bound)" if np.isinf(accuracy.limit) else number(accuracy.limit, 5)),
            ("added disagreement, summed over k", number(accuracy.disagreement_cost, 5)),
            ("design: epsilon, rate", f"{number(accuracy.epsilon, 5)}, {number(accuracy.rate, 5)}")]
    verdict = {"stable": "the shift dies out: the agents end at the noise-free agreement",
               "marginal": "the shift stays: the agents agree on a point moved by the noise",
               "oscillating": "the shift stays bounded and oscillates",
               "unstable": "A's unstable modes amplify the shift: the agreement drifts from the noise-free one"}[accuracy.offset.kind]
    return html_display("dpdesign accuracy (where the agents agree)", verdict, None, [html_table(("quantity", "value"), rows)],
                        accuracy.report())


def condition_lines(conditions: Any, width: int = 100) -> list[str]:
    """The report's table of conditions: value, bound and verdict first, then the name and the theorem.

    Numbers lead so that the columns stay aligned whatever the names' lengths; a row longer than
    ``width`` continues under the name.
    """
    import textwrap

    lines = [f"  {'value':>11} {'bound':>9}  {'holds':5s}  condition [the result it comes from]"]
    indent = " " * 32
    for c in conditions:
        mark = ("yes" if c.holds else "NO ") if c.required else ("(yes)" if c.holds else "(no)")
        row = f"  {c.value:>11.5g} {c.bound:>9.4g}  {mark:5s}  {c.name} [{c.theorem}]"
        lines.extend(textwrap.wrap(row, width=width, subsequent_indent=indent, break_long_words=False, break_on_hyphens=False,
                                   drop_whitespace=False) if len(row) > width else [row])
    return [line.rstrip() for line in lines]


def paper_applies(design: Any) -> np.ndarray:
    """Per agent, whether the paper's closed form may be quoted for it: its value is finite and, for the full-order
    observer, ``alpha < l_i = ||A - LC - d_i BK||_1`` as Corollary 5 (closed-form epsilon, full order) assumes
    (``l_i < g_i`` and ``alpha < g_i`` are already why a value is missing)."""
    finite = np.isfinite(np.asarray(design.epsilon_i_paper, dtype=float))
    if design.observer != "full" or design.switching:
        return finite
    s = design.system
    degrees, which = np.unique(np.asarray(design.network.degrees, dtype=float), return_inverse=True)  # once per degree
    M = (s.A - design.L @ s.C)[None] - degrees[:, None, None] * (s.B @ design.K)[None]
    l = np.max(np.sum(np.abs(M), axis=1), axis=1)  # the induced 1-norm: the largest column sum
    return finite & (l[which.ravel()] > design.alpha)
