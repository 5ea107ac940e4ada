"""Privacy accounting: the epsilon of a given design, pure functions, no simulation.

Two accountants:

* ``"paper"`` -- the closed forms of the paper, each under its theorem's name
  (:mod:`dpdesign.privacy.paper`).
* ``"tight"`` (the default) -- a sound bound built from the impulse response of the
  estimate difference ``beta = xhat_y - xhat_y'`` of the observer *as implemented from
  measured outputs*, with a choice of bound (:data:`BOUNDS`): ``"vertex"`` (default,
  the exact worst vertex sequence of the first steps plus a proven remainder,
  :mod:`dpdesign.privacy.vertex`) or ``"triangle"`` (:mod:`dpdesign.privacy.triangle`).
  Either is never below the exact loss of any adjacent pair and, for the full-order
  observer, never above the paper's value.

Modules, one job each: :mod:`~dpdesign.privacy.neighbouring` (the neighbouring relation
and the noise schedules), :mod:`~dpdesign.privacy.dynamics` (the estimate-difference
dynamics and a gain pair's accounting inputs), :mod:`~dpdesign.privacy.impulse`
(cached impulse-response norms and their weighted sums), :mod:`~dpdesign.privacy.lyapunov`
(a closed-form geometric tail), :mod:`~dpdesign.privacy.triangle`,
:mod:`~dpdesign.privacy.vertex`, :mod:`~dpdesign.privacy.sound` (the sound accountant)
and :mod:`~dpdesign.privacy.paper`.

Switching topologies: :mod:`~dpdesign.privacy.switching` prices every switching signal among
a set of graphs at once (:func:`switching_epsilon`, :func:`switching_bound`): a common Lyapunov
norm of the degree dynamics (:mod:`~dpdesign.privacy.switching_rates`, :func:`switching_privacy`)
replaces the time invariance the fixed accountant's remainder uses.  The budget solve on
switching graphs is :func:`dpdesign.budget.switching.switching_decay`, the looseness report
:func:`dpdesign.analysis.looseness.switching_looseness`.

Gaussian noise (``noise="gaussian"``, (epsilon, delta)-DP): :mod:`~dpdesign.privacy.gaussian`
bounds the sensitivity mu of a whole broadcast sequence (:func:`gaussian_sensitivity`) and
converts it exactly (:func:`gaussian_epsilon`, :func:`gaussian_delta`, :func:`gaussian_mu`,
the analytic Gaussian mechanism); :mod:`~dpdesign.privacy.gaussian_switching` does the same
for every switching signal (:func:`gaussian_switching_mu`).

The neighbouring relation is an explicit object: :class:`Neighbouring` (``kind="output"``): one
agent's output differs by ``||dy(k)||_1 <= m h(k)`` in absolute time (default ``h = alpha^k``),
optionally for every onset up to ``max_onset`` (Definition 3 (adjacent outputs) with a finite
onset; unbounded onsets admit no finite epsilon with decaying noise); or :class:`InitialState`
(``kind="initial_state"``): one agent's initial state differs by ``||dx_i(0)||_1 <= m``, priced
exactly by :mod:`~dpdesign.privacy.initial_state` (the worst of the 2n vertices of the l1 ball).

References
----------
Zong et al., Theorems 3 (differential privacy, full order), 8 (differential privacy, reduced order), Corollaries 3 (privacy under polynomially decaying noise, full order), 4 (privacy under exponentially decaying noise, full order), 8 (privacy under polynomially decaying noise, reduced order), 9 (privacy under exponentially decaying noise, reduced order), 5 (closed-form epsilon, full order), 10 (closed-form epsilon, reduced order).
"""

from dpdesign.core.linalg import induced_1norm
from dpdesign.privacy.neighbouring import (
    NEIGHBOURINGS, SCHEDULES, ExponentialSchedule, GeneralSchedule, InitialState, Neighbouring, NoiseScale, PolynomialSchedule,
    neighbouring_relation,
)
from dpdesign.privacy.initial_state import InitialStateDynamics, initial_state_dynamics, initial_state_unit
from dpdesign.privacy.dynamics import DifferenceDynamics, GainPrivacy, full_order_dynamics, gain_privacy, reduced_order_dynamics
from dpdesign.privacy.gaussian import gaussian_delta, gaussian_epsilon, gaussian_mu, gaussian_sensitivity
from dpdesign.privacy.gaussian_switching import gaussian_switching_mu
from dpdesign.privacy.impulse import ImpulseNorms
from dpdesign.privacy.paper import (
    epsilon_cdpp, epsilon_cdppp, epsilon_con2, epsilon_con3, epsilon_con4, epsilon_con5, epsilon_dp1, epsilon_dp2,
)
from dpdesign.privacy.sound import BOUNDS, tight_epsilon
from dpdesign.privacy.switching import SwitchingBound, switching_bound, switching_epsilon
from dpdesign.privacy.switching_rates import SwitchingClass, SwitchingPrivacy, switching_privacy

__all__ = [
    "NEIGHBOURINGS",
    "SCHEDULES",
    "InitialState",
    "NoiseScale",
    "neighbouring_relation",
    "InitialStateDynamics",
    "initial_state_dynamics",
    "initial_state_unit",
    "Neighbouring",
    "ExponentialSchedule",
    "PolynomialSchedule",
    "GeneralSchedule",
    "DifferenceDynamics",
    "full_order_dynamics",
    "reduced_order_dynamics",
    "GainPrivacy",
    "gain_privacy",
    "ImpulseNorms",
    "BOUNDS",
    "tight_epsilon",
    "epsilon_dp1",
    "epsilon_con2",
    "epsilon_con3",
    "epsilon_cdpp",
    "epsilon_dp2",
    "epsilon_con4",
    "epsilon_con5",
    "epsilon_cdppp",
    "induced_1norm",
    "SwitchingClass",
    "SwitchingPrivacy",
    "SwitchingBound",
    "switching_privacy",
    "switching_bound",
    "switching_epsilon",
    "gaussian_delta",
    "gaussian_epsilon",
    "gaussian_mu",
    "gaussian_sensitivity",
    "gaussian_switching_mu",
]
