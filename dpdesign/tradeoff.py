"""Trade-off curves for one system: epsilon* against the convergence rate, and c against epsilon*.

* :func:`rate_tradeoff` designs the system at each budget (any methods, e.g. ``"auto"``
  against ``"paper"``) and records the certified rate ``max(rho consensus, rho
  observer, max g_i)`` with its three parts; budgets a method cannot meet are kept
  as NaN with the reason.
* :func:`amplitude_tradeoff` keeps one design's gains and gives the least noise
  amplitude ``max_i c_i`` that meets each budget at several noise decays g.  Under the
  sound accountant epsilon is proportional to 1/c at fixed g, so each curve is the
  hyperbola ``c = epsilon_1(g) / epsilon*`` with ``epsilon_1`` the loss at c = 1.

Both return frozen dataclasses with ``to_dict()`` and ``plot(ax=None)``.

References
----------
Zong et al., Theorems ``mscr1`` (rate) and ``DPC``, Corollaries ``CDPP``, ``CDPPP``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .budget import gain_privacy, tight_amplitude
from .design import METHODS, Design, design_gains
from .errors import DpdesignInputError, InfeasibleDesignError, SolverFailedError, explain
from .plots import _axes
from .privacy import Adjacency
from .validation import choice

__all__ = ["RateTradeoff", "AmplitudeTradeoff", "rate_tradeoff", "amplitude_tradeoff"]


def _budgets(eps_stars: Any) -> np.ndarray:
    eps = np.atleast_1d(np.asarray(eps_stars, dtype=float))
    if eps.ndim != 1 or eps.size == 0 or not np.all(np.isfinite(eps)) or np.any(eps <= 0):
        raise DpdesignInputError(explain("eps_stars", "a non-empty 1-D sequence of positive budgets", repr(eps_stars)[:80],
                                         "Pass e.g. numpy.geomspace(0.5, 20, 12)."))
    return np.sort(eps)


@dataclass(frozen=True, eq=False)
class RateTradeoff:
    """Certified rate against the budget, per method.

    Attributes
    ----------
    eps_star : (P,) budgets, increasing.
    rate : method -> (P,) certified rate (NaN where no design).
    parts : method -> {"consensus", "observer", "noise"} -> (P,) arrays.
    reasons : method -> P strings ("" where designed).
    """

    eps_star: np.ndarray
    rate: dict[str, np.ndarray]
    parts: dict[str, dict[str, np.ndarray]]
    reasons: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"eps_star": self.eps_star.tolist(), "rate": {k: v.tolist() for k, v in self.rate.items()},
                "parts": {k: {p: a.tolist() for p, a in v.items()} for k, v in self.parts.items()},
                "reasons": {k: list(v) for k, v in self.reasons.items()}}

    def plot(self, ax=None):
        """Rate against epsilon* (log x), one line per method; the noise part dashed."""
        ax = _axes(ax)
        for method, rate in self.rate.items():
            (line,) = ax.semilogx(self.eps_star, rate, "o-", label=f"{method}: rate")
            ax.semilogx(self.eps_star, self.parts[method]["noise"], "--", color=line.get_color(), alpha=0.6,
                        label=f"{method}: max g_i")
        ax.set(xlabel="epsilon*", ylabel="convergence rate", title="Privacy budget against convergence rate")
        ax.legend()
        return ax


@dataclass(frozen=True, eq=False)
class AmplitudeTradeoff:
    """Least noise amplitude against the budget for fixed gains, one curve per decay.

    Attributes
    ----------
    eps_star : (P,) budgets.
    decay : (G,) noise decays g (common to all agents).
    amplitude : (G, P) least ``max_i c_i`` meeting each budget at each decay.
    rate : (G,) certified rate ``max(rho consensus, rho observer, g)`` of each curve.
    """

    eps_star: np.ndarray
    decay: np.ndarray
    amplitude: np.ndarray
    rate: np.ndarray

    def to_dict(self) -> dict:
        return {"eps_star": self.eps_star.tolist(), "decay": self.decay.tolist(), "amplitude": self.amplitude.tolist(),
                "rate": self.rate.tolist()}

    def plot(self, ax=None):
        """c against epsilon* on log-log axes, one line per decay."""
        ax = _axes(ax)
        for g, c, r in zip(self.decay, self.amplitude, self.rate):
            ax.loglog(self.eps_star, c, "o-", label=f"g = {g:.3f} (rate {r:.3f})")
        ax.set(xlabel="epsilon*", ylabel="least noise amplitude max_i c_i", title="Noise amplitude against privacy budget")
        ax.legend()
        return ax


def rate_tradeoff(A, B, C, graph, eps_stars, *, methods: tuple[str, ...] = ("auto",), progress: bool = False,
                  **design_options) -> RateTradeoff:
    """Design at each budget with each method and record the certified rate.

    Parameters
    ----------
    A, B, C, graph : as for :func:`dpdesign.design_gains`.
    eps_stars : budgets (sorted on output).
    methods : design methods to compare, e.g. ``("auto", "paper")``.
    progress : show a tqdm bar.
    **design_options : passed to :func:`dpdesign.design_gains` (c, m, alpha, observer, ...).

    Returns
    -------
    RateTradeoff

    References
    ----------
    Zong et al., Theorem ``mscr1`` (the rate), Theorems ``CDP1`` / ``CDP2`` (the paper's recipe).
    """
    eps = _budgets(eps_stars)
    methods = tuple(choice("methods", m, METHODS) for m in methods)
    from tqdm import tqdm

    rate, parts, reasons = {}, {}, {}
    bar = tqdm(total=eps.size * len(methods), desc="trade-off", disable=not progress)
    for method in methods:
        r = np.full(eps.size, np.nan)
        p = {key: np.full(eps.size, np.nan) for key in ("consensus", "observer", "noise")}
        why = []
        for k, e in enumerate(eps):
            try:
                d = design_gains(A, B, C, graph, float(e), method=method, **design_options)
                if d.certified:
                    r[k] = d.rate
                    for key in p:
                        p[key][k] = d.rate_parts[key]
                    why.append("")
                else:
                    why.append("not certified: " + "; ".join(c.name for c in d.conditions if c.required and not c.holds))
            except (InfeasibleDesignError, SolverFailedError) as exc:
                why.append(f"{type(exc).__name__}: {exc}")
            bar.update()
        rate[method], parts[method], reasons[method] = r, p, tuple(why)
    bar.close()
    return RateTradeoff(eps, rate, parts, reasons)


def amplitude_tradeoff(design: Design, eps_stars, *, decays: Any = None, count: int = 4) -> AmplitudeTradeoff:
    """Least ``max_i c_i`` for each budget at each noise decay, keeping the design's gains.

    Parameters
    ----------
    design : a Design (its K, L, graph, m, alpha and onset are kept; the sound accountant is used).
    eps_stars : budgets.
    decays : noise decays g in (max(rho(M_i), alpha), 1); default ``count`` values from just
        above that bound (or the gains' own rate, whichever is larger) to 0.99.

    Returns
    -------
    AmplitudeTradeoff

    References
    ----------
    Zong et al., Theorem ``DPC`` with ``b_i(k) = c_i g^k`` (Corollaries ``CDPP``, ``CDPPP``).
    """
    if not isinstance(design, Design):
        raise DpdesignInputError(explain("design", "a Design from design_gains or analyze", type(design).__name__,
                                         "Pass the result of dp.design_gains(...)."))
    eps = _budgets(eps_stars)
    priv = gain_privacy(design.system, design.network, design.K, design.observer_gain)
    adjacency = Adjacency(m=design.m, alpha=design.alpha, max_onset=design.max_onset)
    gains_rate = max(design.rate_parts["consensus"], design.rate_parts["observer"])
    lower = float(max(np.max(priv.norms.radius()), design.alpha))
    if decays is None:
        start = max(lower + 1e-2, gains_rate)
        if start >= 0.99:
            raise InfeasibleDesignError(explain("design", "gains whose rate leaves room below g = 0.99", f"lower limit {start:.4g}",
                                                "Pass decays explicitly."))
        decays = np.linspace(start, 0.99, count)
    decays = np.atleast_1d(np.asarray(decays, dtype=float))
    if np.any(decays <= lower) or np.any(decays >= 1):
        raise DpdesignInputError(explain("decays", f"values in ({lower:.4g}, 1) (above max(rho(M_i), alpha))",
                                         np.array2string(decays, precision=4), "Drop the decays at or below the bound."))
    N = design.network.N
    amplitude = np.empty((decays.size, eps.size))
    for k, g in enumerate(decays):
        unit = tight_amplitude(priv.norms, priv.idx, np.full(N, g), 1.0, adjacency)  # epsilon at c = 1
        amplitude[k] = np.max(unit) / eps
    rate = np.maximum(gains_rate, decays)
    return AmplitudeTradeoff(eps, decays, amplitude, rate)
