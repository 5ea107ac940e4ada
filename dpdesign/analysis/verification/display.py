"""How a :class:`~dpdesign.analysis.verification.VerificationReport` shows itself: a short ``repr``, a
``summary()`` of a few lines, and a notebook table (``_repr_html_``) of the checks and their verdicts.

Each check compares a measurement with a claim: the fitted consensus rate with the certified one, the
largest privacy loss of an adjacent pair found with the claimed epsilon, the audit's lower bound with
that claim, the simulated deviation of the agreement with its exact value.  The table puts each
claim beside its evidence; ``report()`` keeps the whole text.
"""

from __future__ import annotations

from typing import Any

from dpdesign.privacy.mechanism import Gaussian
from dpdesign.core.display import html_display, html_table, number, short_repr, wrap_report

__all__ = ["report_repr", "report_summary", "report_html", "check_rows"]


def _word(holds: bool) -> str:
    return "holds" if holds else "FAILS"


def report_repr(report: Any) -> str:
    """One line under 400 characters: the verdict of each check and the Monte Carlo size."""
    c, p = report.consensus, report.privacy
    fields = [("holds", str(report.holds)), ("trials", str(report.trials)), ("steps", str(report.steps)),
              ("consensus", str(c.holds)), ("rate", f"{number(c.empirical_rate, 5)} vs claimed {number(c.theoretical_rate, 5)}"),
              ("privacy", str(p.holds)), ("worst_loss", number(p.worst_loss, 5)), ("claimed_epsilon", number(p.claimed_epsilon, 5)),
              ("audit_lower", number(p.audit_lower, 4))]
    if report.accuracy is not None:
        fields.append(("accuracy", str(report.accuracy.holds)))
    return short_repr("VerificationReport", [(k, v if k != "rate" else repr(v)) for k, v in fields])


def check_rows(report: Any) -> list[tuple[str, str, str, str]]:
    """One row per check: (check, verdict, claim, evidence)."""
    c, p = report.consensus, report.privacy
    lo, hi = c.rate_interval
    gaussian = isinstance(p.mechanism, Gaussian)
    at = f" at delta = {p.delta:g}" if gaussian else ""
    rows = [("consensus", _word(c.holds), f"every run agrees (tolerance {c.tolerance:.3g})",
             f"{100 * c.as_share:.1f}% of runs below it at the end"),
            ("rate", _word(c.rate_holds), f"at most {number(c.theoretical_rate, 5)}",
             f"fit {number(c.empirical_rate, 5)} (95% CI {number(lo)}..{number(hi)}) on k = {c.fit_steps[0]}..{c.fit_steps[1]}"),
            ("privacy", "holds" if p.holds else "VIOLATED", f"epsilon {number(p.claimed_epsilon, 5)}{at}",
             f"largest loss of a pair found {number(p.worst_loss, 5)} (agent {p.worst_agent})")]
    if p.audit is not None:
        rows.append(("audit", "below the claim" if p.audit.lower <= p.claimed_epsilon * (1 + 1e-9) else "ABOVE the claim",
                     f"epsilon {number(p.claimed_epsilon, 5)}{at}",
                     f"lower bound {number(p.audit.lower)} ({100 * p.audit.confidence:.0f}% confidence, power {p.audit.power:.2f})"))
    if report.accuracy is not None:
        a = report.accuracy
        evidence = (f"noise-only run of {a.trials} trials at k = {', '.join(str(k) for k in a.steps)}" if a.trials else a.note)
        rows.append(("accuracy", _word(a.holds) if a.trials else "not checked", "exact E||xbar - xbar_0||^2", evidence))
    return rows


def report_summary(report: Any) -> str:
    """A few lines: the overall verdict, then one line per check (claim against evidence)."""
    lines = [f"verification over {report.trials} runs x {report.steps} steps: {'HOLDS' if report.holds else 'FAILS'}"]
    lines += [f"  {name + ':':9s} {verdict}; claim {claim}; {evidence}" for name, verdict, claim, evidence in check_rows(report)]
    return wrap_report("\n".join(lines))


def report_html(report: Any) -> str:
    """The notebook display: the verdict, the checks with claim and evidence, the tightness classes, the report folded."""
    p = report.privacy
    checks = html_table(("check", "verdict", "claim", "evidence"), check_rows(report), caption="checks")
    tight = html_table(("agents", "degree", "g_i", "c_i", "found", "sound", "claimed", "gap"),
                       [(",".join(str(i) for i in t.agents[:6]) + ("..." if len(t.agents) > 6 else ""), number(t.degree),
                         f"{t.g:.6f}", number(t.c), number(t.worst_found, 5), number(t.sound_epsilon, 5),
                         number(t.claimed_epsilon, 5), f"{100 * t.gap:.2f}%") for t in p.tightness],
                       caption="tightness: the exact worst pair lies in [found, sound] per agent class")
    verdict = (f"{'HOLDS' if report.holds else 'FAILS'}: " + "; ".join(f"{name} {v}" for name, v, _, _ in check_rows(report)))
    title = f"dpdesign verification ({report.trials} runs x {report.steps} steps)"
    return html_display(title, verdict, bool(report.holds), [checks, tight], report.report())
