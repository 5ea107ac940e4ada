"""The privacy check of :func:`~dpdesign.analysis.verification.verify` for initial-state neighbouring.

Every agent class (same degree, g_i, c_i) gets the exact worst pair: the loss of each of the 2n
vertices ``+-m e_j`` of its initial-state ball, replayed by the protocol's own updates
(:func:`~dpdesign.analysis.pairs.initial_state.initial_state_pairs`, never the accountant's
matrices); the loss is convex in the initial-state difference, so that vertex is the worst pair.
Then a statistical audit of the worst class replays an initial-state pair on simulated
broadcasts (:func:`~dpdesign.analysis.initial_state_audit.audit_initial_state`).

References
----------
Zong et al., eqs. (4), (6), (24); Bichsel et al., S&P 2021.
"""

from __future__ import annotations

import numpy as np

from dpdesign.privacy.mechanism import Gaussian
from dpdesign.analysis.audit import DEFAULT_TRIALS as DEFAULT_AUDIT_TRIALS
from dpdesign.analysis.initial_state_audit import audit_initial_state
from dpdesign.analysis.pairs.initial_state import initial_state_pairs
from dpdesign.analysis.pairs.search import agent_classes
from dpdesign.analysis.verification.report import ClassTightness, PrivacyCheck

__all__ = ["initial_state_privacy_check"]

#: Relative slack of "found <= claimed" (the accountant is exact to ~1e-11 relative).
_SLACK = 1e-9


def initial_state_privacy_check(design, gen, search_agents: int | None, audit_trials: int | None, extra: dict) -> PrivacyCheck:
    """Exact worst initial-state pair per agent class against the claim, and an audit of the worst class."""
    claim = np.asarray(design.epsilon_i, float)
    gaussian = isinstance(design.mechanism, Gaussian)
    classes = sorted(agent_classes(design), key=lambda cl: (-float(np.max(claim[list(cl)])), cl[0]))
    chosen = classes if search_agents is None else classes[: min(search_agents, len(classes))]
    rows, found = [], []
    holds = sound_holds = True
    for cl in chosen:
        rep = cl[0]
        res = initial_state_pairs(design, rep)
        sound, claimed = float(design.epsilon_i_tight[rep]), float(claim[rep])
        mu_found = float(res.mu[res.worst]) if gaussian else float("nan")
        mu_sound = float(design.mu_i[rep]) if gaussian else float("nan")
        if gaussian:
            within, sound_ok = mu_found <= mu_sound * (1 + _SLACK), mu_found <= mu_sound * (1 + _SLACK)
        else:
            within, sound_ok = res.loss <= claimed * (1 + _SLACK), res.loss <= sound * (1 + _SLACK)
        gap = sound / res.loss - 1.0 if res.loss > 0 else float("inf")
        rows.append(ClassTightness(tuple(int(i) for i in cl), float(design.network.degrees[rep]), g=float(design.g[rep]),
                                   c=float(design.c[rep]), worst_found=float(res.loss), sound_epsilon=sound,
                                   claimed_epsilon=claimed, gap=gap, neglected=float(res.neglected), found_mu=mu_found,
                                   sound_mu=mu_sound))
        holds, sound_holds = holds and within, sound_holds and sound_ok
        found.append((res.loss - claimed, res.loss, rep, res.dy, mu_found))
    worst = max(found, key=lambda f: (f[1], f[0]))
    closest = max(found, key=lambda f: (f[0], f[1]))
    result = None
    if audit_trials != 0:
        n_audit = DEFAULT_AUDIT_TRIALS if audit_trials is None else audit_trials
        target, v = closest[2], closest[3][0]
        result = audit_initial_state(design, agent=target, v=v, trials=n_audit, rng=gen, **extra)
        holds = holds and result.lower <= claim[result.agent] * (1 + _SLACK)
    fields = {"noise": "gaussian", "delta": float(design.delta), "worst_mu": float(max(f[-1] for f in found))} if gaussian else {}
    return PrivacyCheck(bool(holds), float(design.epsilon), paper_pair_loss=float("nan"), worst_loss=float(worst[1]),
                        worst_agent=int(worst[2]), worst_pair=worst[3],
                        audit_lower=0.0 if result is None else float(result.lower),
                        audit_step=0 if result is None else int(result.step), tightness=tuple(rows),
                        sound_holds=bool(sound_holds), audit=result, searched_classes=len(chosen), total_classes=len(classes),
                        closest_loss=float(closest[1]), closest_agent=int(closest[2]), closest_pair=closest[3],
                        neighbouring="initial_state", **fields)
