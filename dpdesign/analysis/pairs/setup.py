"""What a worst-pair search runs on: the agent's responses in the onset's frame, the dy horizon and the ranking view.

Shared by the Laplace search (:mod:`~dpdesign.analysis.pairs.search`) and the Gaussian one
(:mod:`~dpdesign.analysis.pairs.gaussian`): both rank vertex sequences on the same
responses, cut where the lags carry all but 1e-5 of the response, and both bound what the
cuts hide by the same l1 triangle tails (an l1 bound is also an l2 bound).

References
----------
Zong et al., Definition of adjacent outputs, Theorems 3 (differential privacy, full order) and 8 (differential privacy, reduced order).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from dpdesign.analysis.pairs.checks import check_agent, check_degrees
from dpdesign.analysis.pairs.responses import MAX_DY, Response, design_response, dy_horizon
from dpdesign.core.validation import integer

__all__ = ["SearchSetup", "search_setup"]


@dataclass(frozen=True, eq=False)
class SearchSetup:
    """The inputs of one agent's search.

    ``resp`` the full responses (onset frame), ``view`` the ones the ranking uses (cut at
    ``Ts`` lags), ``H`` the dy steps searched, ``k0`` the onset, ``late`` whether it is > 0,
    ``shift`` = ``g^-k0`` (how much a late onset multiplies a loss), ``degs`` the agent's
    degree period from step 0, ``neglected`` the proven bound on what steps >= H and lags past
    the response can add (in the loss's units, times ``shift``).
    """

    agent: int
    resp: Response = field(repr=False)
    view: Response = field(repr=False)
    H: int
    k0: int
    late: bool
    shift: float
    degs: np.ndarray = field(repr=False)
    neglected: float


def search_setup(design, agent: int, *, horizon: int | None, onset: int | None, degrees=None, sequence=None,
                 norm: str = "l1") -> SearchSetup:
    """Responses, horizon and view of ``agent``'s search (see :func:`~dpdesign.analysis.pairs.search_worst_pair`).

    ``norm`` ("l1" Laplace, "l2" Gaussian) is the norm of the single-impulse pair whose value
    sets the dy horizon (later steps add below 1e-9 of it).
    """
    agent = check_agent(design, agent)
    if horizon is not None:
        horizon = integer("horizon", horizon, minimum=1, maximum=MAX_DY, fix=f"Pass a dy horizon between 1 and {MAX_DY}, or None.")
    k0 = int(design.max_onset or 0) if onset is None else integer("onset", onset, minimum=0, maximum=100_000, fix="Pass an onset step >= 0.")
    degs = check_degrees(design, agent, degrees, sequence)
    # the search runs in the onset's time frame: the degrees seen from step k0 on
    resp = design_response(design, agent, degrees=np.roll(degs, -(k0 % len(degs))))
    late = k0 > 0
    shift = resp.g ** (-k0) if late else 1.0
    # the value of one impulse at the first step is a real pair's: a lower bound on the worst
    one = resp.lag if late else resp.first
    per_output = np.abs(one).sum(axis=(0, 1)) if norm == "l1" else np.sqrt((one * one).sum(axis=(0, 1)))
    reference = resp.weight * float(np.max(per_output))
    H, rest = dy_horizon(resp, reference)
    if horizon is not None:
        H = horizon
        rest = float(np.max(resp.total_lag)) * resp.weight * resp.a**H / (1 - resp.a) if resp.a < 1 else float("inf")
    # The search ranks sequences on the lags that carry all but 1e-5 of the response (the final
    # value is re-evaluated exactly).
    norms = np.abs(resp.lag if resp.lag_phase is None else resp.lag_phase).sum(axis=(-2, -1)).reshape(-1, resp.length).max(axis=0)
    remaining = np.cumsum(norms[::-1])[::-1]
    Ts = int(min(resp.length, max(64, H + 2, int(np.argmax(remaining <= 1e-5 * remaining[0])) or resp.length)))
    view = replace(resp, first=resp.first[:Ts], lag=resp.lag[:Ts], powers=resp.powers[:Ts],
                   lag_phase=None if resp.lag_phase is None else resp.lag_phase[:, :Ts],
                   powers_phase=None if resp.powers_phase is None else resp.powers_phase[:, :Ts])
    eval_tail = resp.weight * max(float(np.max(resp.tail_first)), float(np.max(resp.tail_lag))) / max(1 - min(resp.a, 1 - 1e-12), 1e-12)
    return SearchSetup(agent, resp, view, H, k0, late, shift, degs, shift * (rest + eval_tail))
