"""Repeated runs on the same private data: :func:`compose`, the epsilon of R runs of a design.

Each run draws fresh noise, but the adjacent pair (one agent's two output streams) is the
same in every run, so the privacy losses of the runs add up.

* Laplace noise: pure epsilon-DP composes to ``R epsilon_i`` (basic composition, exact
  for pure DP's worst case: the loss of every run can reach epsilon_i on the same event).
* Gaussian noise: R Gaussian mechanisms of sensitivity mu_i compose to one Gaussian
  mechanism of sensitivity ``mu_i sqrt(R)`` (the privacy losses are independent
  ``N(mu^2/2, mu^2)``, so their sum is ``N(R mu^2/2, R mu^2)``), whose exact (epsilon, delta)
  curve is :func:`dpdesign.privacy.gaussian.gaussian_delta`: about ``sqrt(R)`` times the
  one-run epsilon instead of R times.

References
----------
J. Dong, A. Roth and W. J. Su, "Gaussian differential privacy", J. R. Stat. Soc. B 84 (2022),
Corollary 3.3 (composition of Gaussian mechanisms).
C. Dwork and A. Roth, *The Algorithmic Foundations of Differential Privacy*, 2014, Theorem 3.16 (basic composition).
"""

from __future__ import annotations

import numpy as np

from dpdesign.core.errors import DpdesignInputError, explain
from dpdesign.core.validation import integer
from dpdesign.design.result import Design, check_design
from dpdesign.privacy.gaussian import check_delta
from dpdesign.privacy.mechanism import Gaussian, Mechanism

__all__ = ["compose", "composed_epsilon_i"]

#: Most runs accepted (far beyond any deployment; keeps sqrt(R) and R epsilon finite).
MAX_RUNS = 10**12


def composed_epsilon_i(mechanism: Mechanism, epsilon_i: np.ndarray, mu_i: np.ndarray | None, runs: int) -> np.ndarray:
    """Per agent, the epsilon of ``runs`` runs: ``runs epsilon_i`` (Laplace) or the mechanism of ``mu_i sqrt(runs)`` at delta.

    The mechanism's loss is epsilon_i itself (Laplace) or the sensitivity mu_i (Gaussian).
    """
    return mechanism.compose(mu_i if isinstance(mechanism, Gaussian) else epsilon_i, runs)


def compose(design: Design, runs: int, delta: float | None = None) -> float:
    """The epsilon of ``runs`` runs of a design on the same private data (the worst agent).

    Parameters
    ----------
    design : a :class:`~dpdesign.design.Design`.
    runs : number of runs, an integer >= 1.
    delta : for a Gaussian design, the delta to state epsilon at (default: the design's
        delta).  A Laplace design is pure epsilon-DP: delta must be None.

    Returns
    -------
    float
        ``max_i`` of the composed epsilon_i: ``runs * design.epsilon`` under Laplace noise,
        the epsilon at delta of sensitivity ``mu_i sqrt(runs)`` under Gaussian noise.

    Raises
    ------
    DpdesignInputError
        Not a Design, runs not an integer >= 1, or delta given for a Laplace design / not in (0, 1).

    Examples
    --------
    >>> import dpdesign as dp
    >>> from dpdesign.examples import example1
    >>> ex = example1()
    >>> d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, m=ex.m, alpha=ex.alpha)
    >>> bool(dp.compose(d, runs=3) == 3 * d.epsilon)
    True
    """
    design = check_design(design)
    runs = integer("runs", runs, minimum=1, maximum=MAX_RUNS, fix="Pass the number of runs on the same data, e.g. runs=10.")
    mechanism = design.mechanism
    if not isinstance(mechanism, Gaussian):
        if delta is not None:
            raise DpdesignInputError(explain("delta", "None for a Laplace design (pure epsilon-DP)", repr(delta),
                                             "Drop delta, or design with noise='gaussian'."))
    elif delta is not None:
        mechanism = Gaussian(check_delta(delta))  # the same mechanism stated at another delta
    return float(np.max(composed_epsilon_i(mechanism, design.epsilon_i, design.mu_i, runs)))
