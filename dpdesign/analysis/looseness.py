"""How loose the switching accountant is: its loss against the worst fixed graph and real pairs along periodic signals.

Per class of agents (:class:`~dpdesign.privacy.switching_rates.SwitchingClass`) the sound
switching loss is compared with two lower bounds on the true supremum over signals and
adjacent pairs: the worst pair the worst-pair search
(:func:`dpdesign.analysis.pairs.search_worst_pair`) finds along every short periodic signal,
and the exact loss of the real pair behind the switching bound's own search.  The loss is
epsilon for a Laplace design (:func:`dpdesign.privacy.switching.switching_epsilon`) and the
sensitivity mu for a Gaussian one
(:func:`dpdesign.privacy.gaussian_switching.gaussian_switching_mu`): epsilon at delta is an
increasing function of mu, and mu is what the Gaussian bounds and searches measure.

References
----------
Zong et al., Definition 3 (adjacent outputs), Theorems 3 (differential privacy, full order) and 8 (differential privacy, reduced order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dpdesign.analysis.pairs.checks import MAX_PERIOD
from dpdesign.analysis.pairs.losses import is_gaussian, pair_loss, pair_sensitivity
from dpdesign.analysis.pairs.search import search_worst_pair
from dpdesign.privacy.gaussian import gaussian_sensitivity
from dpdesign.privacy.gaussian_switching import gaussian_switching_bound, gaussian_switching_mu
from dpdesign.privacy.neighbouring import Neighbouring, ExponentialSchedule
from dpdesign.privacy.impulse import ImpulseNorms
from dpdesign.privacy.sound import tight_epsilon
from dpdesign.privacy.switching import periodic_degree_sequences, switching_bound, switching_epsilon
from dpdesign.privacy.switching_rates import SwitchingClass, SwitchingPrivacy, switching_privacy

__all__ = ["ClassLooseness", "switching_looseness"]


@dataclass(frozen=True)
class ClassLooseness:
    """How loose the switching bound is for one class (one representative agent).

    Attributes
    ----------
    agents, degrees : the class.
    measure : "epsilon" (a Laplace design) or "mu" (a Gaussian design: every number below is a
        sensitivity mu, and ``ratio`` a ratio of mu).
    sound : the switching epsilon or mu (sound for every signal).
    fixed_worst : the largest fixed-graph sound epsilon over the class's degrees (the
        fixed vertex bound at each degree: a switching signal may stay on one graph, so the
        true sup is at least the fixed sup, which this bound approaches from above).
    periodic_worst : the largest loss of a real adjacent pair found along periodic signals
        (worst-pair search along each): a lower bound on the true sup.
    periodic_sequence : the degrees (one period) of that worst signal.
    search_lower : the exact loss (:func:`dpdesign.analysis.pairs.pair_loss`) of the best real pair the
        switching bound's own search met, along its signal then holding the last degree
        (0 for classes whose degree never changes).
    ratio : ``sound / max(periodic_worst, search_lower)`` (1 = tight; the exact sup lies between).
    """

    agents: tuple[int, ...]
    degrees: tuple[float, ...]
    sound: float
    fixed_worst: float
    periodic_worst: float
    periodic_sequence: tuple[float, ...]
    search_lower: float
    ratio: float
    measure: str = "epsilon"


def switching_looseness(design, *, priv: SwitchingPrivacy | None = None, bound: str = "vertex", max_period: int = 3,
                        rng=0, candidates: int = 16, lyapunov_program=None) -> tuple[ClassLooseness, ...]:
    """Per class: the sound switching loss, the worst fixed-graph loss and the worst periodic pair found.

    The loss is epsilon for a Laplace design and the sensitivity mu for a Gaussian design
    (``ClassLooseness.measure`` says which).

    Parameters
    ----------
    design : a Design whose ``network`` switches (has ``degree_table``); its K, L, g, c, m, alpha are used.
    priv : its :func:`~dpdesign.privacy.switching_rates.switching_privacy`; by default the design's own (``design.switching_privacy``,
        what its epsilon was priced with), else computed.
    bound : the switching bound.
    max_period : longest periodic signal tried (all primitive sequences of the class's degrees).
    rng, candidates : the worst-pair search's random starts.
    lyapunov_program : passed to :func:`~dpdesign.privacy.switching_rates.switching_privacy` when ``priv`` is None.

    Returns
    -------
    tuple of ClassLooseness

    """
    if priv is None:
        priv = getattr(design, "switching_privacy", None)
    if priv is None:
        priv = switching_privacy(design.system, design.network.degree_table, design.K, design.observer_gain,
                                 lyapunov_program=lyapunov_program)
    neighbouring = Neighbouring(design.m, design.alpha, max_onset=design.max_onset)
    gaussian = is_gaussian(design)
    loss_of = pair_sensitivity if gaussian else pair_loss
    sound_all = (gaussian_switching_mu if gaussian else switching_epsilon)(priv, design.c, design.g, neighbouring, bound=bound)
    out = []
    for cl in priv.classes:
        rep = cl.agents[0]
        g, c = float(design.g[rep]), float(design.c[rep])
        fixed = float(np.max(_fixed_each(cl, g, neighbouring, gaussian))) / c
        worst, worst_seq = 0.0, (cl.degrees[0],)
        for seq in periodic_degree_sequences(cl.degrees, max_period):
            found = search_worst_pair(design, rep, rng=rng, candidates=candidates, degrees=seq)
            value = found.mu if gaussian else found.loss
            if value > worst:
                worst, worst_seq = value, tuple(float(x) for x in seq)
        sound = float(sound_all[rep])
        lower = 0.0
        if not cl.fixed:
            # the real pair behind the search's lower bound, priced exactly along its signal (then held)
            sb = (gaussian_switching_bound if gaussian else switching_bound)(cl, g, neighbouring, bound=bound)
            if sb.dy.shape[0]:
                held = np.array(sb.signal + (sb.signal[-1],) * (MAX_PERIOD - len(sb.signal)))
                lower = float(loss_of(design, rep, sb.dy, degrees=held))
        best = max(worst, lower)
        out.append(ClassLooseness(cl.agents, cl.degrees, sound, fixed, worst, worst_seq, lower,
                                  sound / best if best > 0 else float("inf"), "mu" if gaussian else "epsilon"))
    return tuple(out)


def _fixed_each(cl: SwitchingClass, g: float, neighbouring: Neighbouring, gaussian: bool = False) -> np.ndarray:
    """The fixed accountant's vertex bound (epsilon, or mu for Gaussian noise) at each of the class's degrees (c = 1)."""
    norms = ImpulseNorms(cl.dyn)
    rho = norms.radius()
    out = np.full(len(cl.degrees), np.inf)
    ok = (g > rho) & (g > neighbouring.alpha) & (g < 1)
    if np.any(ok):
        idx = np.flatnonzero(ok)
        if gaussian:
            out[idx] = gaussian_sensitivity(norms, idx, np.full(idx.size, g), neighbouring)
        else:
            out[idx] = tight_epsilon(norms, idx, ExponentialSchedule(np.ones(idx.size), np.full(idx.size, g)), neighbouring)
    return out
