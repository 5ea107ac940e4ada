"""The named sub-records a :class:`~dpdesign.design.result.Design` is assembled from.

A design is built in :mod:`dpdesign.design.build` from a gain pair, a noise schedule, the
neighbouring relation and what the call asked for (the provenance); its accounting, conditions
and rate parts are computed from them.  Passing these records by keyword, rather than two dozen
values in a row, means a swapped argument cannot silently make another design.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from dpdesign.core.validation import readonly
from dpdesign.privacy.mechanism import LAPLACE, Mechanism
from dpdesign.synthesis.consensus import ConsensusGain
from dpdesign.synthesis.observer import ObserverGain

__all__ = ["Accounting", "GainPair", "NoiseSchedule", "Provenance", "design_fields"]


@dataclass(frozen=True, eq=False)
class GainPair:
    """The consensus and observer gains of a design (with their certificates)."""

    consensus: ConsensusGain
    observer: ObserverGain


@dataclass(frozen=True, eq=False)
class NoiseSchedule:
    """The broadcast noise: ``b_i(k) = c_i g_i^k`` of ``mechanism``, and the runs on the same data its budget covers.

    ``shape`` is where the noise starts: "private_start" (from the first step a neighbouring
    pair can move) or "paper" (from k = 0); :meth:`dpdesign.design.result.Design.noise_scale`.
    """

    g: np.ndarray
    c: np.ndarray
    mechanism: Mechanism = LAPLACE
    runs: int = 1
    shape: str = "private_start"


@dataclass(frozen=True)
class Provenance:
    """How the design was asked for: its accountant, method, budget and notes."""

    accountant: str
    method: str
    eps_star: float | None
    notes: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class Accounting:
    """What the accountants found: per agent, the claimed, sound and paper epsilon (and a Gaussian design's mu_i).

    ``switching_privacy`` holds a switching design's accounting inputs (None on a fixed graph).
    """

    epsilon_i: np.ndarray
    epsilon_i_tight: np.ndarray
    epsilon_i_paper: np.ndarray
    mu_i: np.ndarray | None = None
    switching_privacy: Any = None


def design_fields(*, gains: GainPair, schedule: NoiseSchedule, accounting: Accounting, provenance: Provenance, m: float, alpha: float,
                  max_onset: int | None, rate_parts: Mapping[str, float], neighbouring: str = "output") -> dict[str, Any]:
    """The Design's own fields from its sub-records, by name (the rate is the largest of its parts).

    ``neighbouring`` is the privacy relation's kind ("output" or "initial_state"); ``m``,
    ``alpha`` and ``max_onset`` are its parameters.
    """
    coords = gains.observer.coordinates
    return {"K": readonly(gains.consensus.K), "L": readonly(gains.observer.L), "T": None if coords is None else readonly(coords.T),
            "consensus": gains.consensus, "observer_gain": gains.observer, "observer": gains.observer.observer,
            "g": schedule.g, "c": schedule.c, "mechanism": schedule.mechanism, "runs": schedule.runs, "schedule": schedule.shape,
            "epsilon_i": accounting.epsilon_i, "epsilon_i_tight": accounting.epsilon_i_tight,
            "epsilon_i_paper": accounting.epsilon_i_paper, "mu_i": accounting.mu_i,
            "switching_privacy": accounting.switching_privacy,
            "accountant": provenance.accountant, "method": provenance.method, "eps_star": provenance.eps_star,
            "notes": tuple(provenance.notes), "m": m, "alpha": alpha, "max_onset": max_onset, "neighbouring": neighbouring,
            "rate": max(rate_parts.values()), "rate_parts": rate_parts}
