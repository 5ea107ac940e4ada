"""Budget solver under both sound bounds, the public contract, and the one-way layers."""


import numpy as np
import pytest

import dpdesign.budget.fixed as budget
import dpdesign.privacy as privacy
from dpdesign.core.errors import BudgetInfeasibleError, DpdesignInputError
from dpdesign.core.linalg import ALMOST_ONE
from dpdesign.privacy.dynamics import GainPrivacy
from dpdesign.examples import example1
from dpdesign.privacy import BOUNDS, Adjacency, ExponentialSchedule, ImpulseNorms, full_order_dynamics, tight_epsilon



def example1_norms():
    ex = example1()
    return ex, ImpulseNorms(full_order_dynamics(ex.A, ex.B, ex.C, ex.K, ex.L, [3.0]))


@pytest.mark.parametrize("eps_star, max_onset", [(1.5, None), (3.0, None), (6.0, 3)])
def test_vertex_budget_meets_eps_star_with_no_larger_decay(eps_star, max_onset):
    ex, norms = example1_norms()
    idx = np.zeros(10, int)
    adj = Adjacency(ex.m, ex.alpha, max_onset=max_onset)
    g = {b: budget.tight_decay(norms, idx, ex.c, eps_star, adj, np.zeros(10), bound=b) for b in BOUNDS}
    for b in BOUNDS:
        eps = tight_epsilon(norms, idx, ExponentialSchedule(ex.c, g[b]), adj, bound=b)
        assert np.all(eps <= eps_star * (1 + 1e-12)) and np.all(eps >= eps_star * (1 - 1e-9))
    assert np.all(g["vertex"] <= g["triangle"]) and np.any(g["vertex"] < g["triangle"] - 1e-3)


def test_amplitude_is_proportional_and_vertex_needs_less_noise():
    ex, norms = example1_norms()
    idx, adj = np.zeros(10, int), Adjacency(ex.m, ex.alpha)
    c = {b: budget.tight_amplitude(norms, idx, ex.g, 2.0, adj, bound=b) for b in BOUNDS}
    for b in BOUNDS:  # epsilon is exactly proportional to 1/c: the least c meets the budget with equality
        assert np.allclose(tight_epsilon(norms, idx, ExponentialSchedule(c[b], ex.g), adj, bound=b), 2.0, rtol=1e-12)
    assert np.all(c["vertex"] < c["triangle"])


def test_vertex_feasible_where_triangle_is_not():
    """A budget between the two bounds at g -> 1 is met under the vertex bound and refused under the triangle."""
    ex, norms = example1_norms()
    idx, adj = np.zeros(1, int), Adjacency(ex.m, ex.alpha)
    one = np.array([ALMOST_ONE])
    tri = float(tight_epsilon(norms, idx, ExponentialSchedule(np.ones(1), one), adj, bound="triangle")[0])
    ver = float(tight_epsilon(norms, idx, ExponentialSchedule(np.ones(1), one), adj)[0])
    eps_star = 0.5 * (tri + ver)
    g = budget.tight_decay(norms, idx, np.ones(1), eps_star, adj, np.zeros(1))
    assert float(tight_epsilon(norms, idx, ExponentialSchedule(np.ones(1), g), adj)[0]) <= eps_star
    with pytest.raises(BudgetInfeasibleError):
        budget.tight_decay(norms, idx, np.ones(1), eps_star, adj, np.zeros(1), bound="triangle")


@pytest.mark.parametrize("call", ["decay", "amplitude", "schedule"])
def test_bound_validated_at_the_door(call):
    ex, norms = example1_norms()
    idx, adj = np.zeros(10, int), Adjacency(ex.m, ex.alpha)
    with pytest.raises(DpdesignInputError, match="bound"):
        if call == "decay":
            budget.tight_decay(norms, idx, ex.c, 2.0, adj, np.zeros(10), bound="exact")
        elif call == "amplitude":
            budget.tight_amplitude(norms, idx, ex.g, 2.0, adj, bound=None)
        else:
            priv = GainPrivacy(norms, idx, np.array([0.61]), None, 0.95)
            budget.noise_schedule(priv, "full", "tight", ex.c, 2.0, adj, np.zeros(10), bound="Vertex")


def test_contract_names_importable():
    for name in ["Adjacency", "ExponentialSchedule", "PolynomialSchedule", "GeneralSchedule", "DifferenceDynamics",
                 "full_order_dynamics", "reduced_order_dynamics", "ImpulseNorms", "tight_epsilon", "epsilon_dp1", "epsilon_con2",
                 "epsilon_con3", "epsilon_cdpp", "epsilon_dp2", "epsilon_con4", "epsilon_con5", "epsilon_cdppp", "induced_1norm", "BOUNDS"]:
        assert hasattr(privacy, name), name
    for name in ["tight_decay", "tight_amplitude", "paper_decay_full", "paper_decay_reduced", "G_MARGIN", "GainPrivacy", "gain_privacy",
                 "paper_design_epsilon", "tight_design_epsilon", "noise_schedule"]:
        assert hasattr(budget, name), name
    assert BOUNDS == ("vertex", "triangle")


def test_adjacency_checked_at_the_door():
    for bad in ({"m": 0.0}, {"m": float("nan")}, {"alpha": 1.0}, {"alpha": 0.0}, {"h_constant": -1.0}):
        with pytest.raises(DpdesignInputError):
            Adjacency(**bad)
