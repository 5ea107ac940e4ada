"""Budget solver under both sound bounds, the public contract, and the one-way layers."""


import numpy as np
import pytest

import dpdesign.budget as budget_layer
import dpdesign.budget.fixed as budget
import dpdesign.privacy as privacy
from dpdesign.core.roots import bracketed_root
from dpdesign.core.errors import BudgetInfeasibleError, DpdesignInputError
from dpdesign.core.linalg import ALMOST_ONE
from dpdesign.privacy.dynamics import GainPrivacy
from dpdesign.examples import example1
from dpdesign.privacy import BOUNDS, Neighbouring, ExponentialSchedule, ImpulseNorms, full_order_dynamics, tight_epsilon


def example1_norms():
    ex = example1()
    return ex, ImpulseNorms(full_order_dynamics(ex.A, ex.B, ex.C, ex.K, ex.L, [3.0]))


@pytest.mark.parametrize("eps_star, max_onset", [(1.5, None), (3.0, None), (6.0, 3)])
def test_vertex_budget_meets_eps_star_with_no_larger_decay(eps_star, max_onset):
    ex, norms = example1_norms()
    idx = np.zeros(10, int)
    neighbouring = Neighbouring(ex.m, ex.alpha, max_onset=max_onset)
    g = {b: budget.tight_decay(norms, idx, ex.c, eps_star, neighbouring, np.zeros(10), bound=b) for b in BOUNDS}
    for b in BOUNDS:
        eps = tight_epsilon(norms, idx, ExponentialSchedule(ex.c, g[b]), neighbouring, bound=b)
        assert np.all(eps <= eps_star * (1 + 1e-12)) and np.all(eps >= eps_star * (1 - 1e-9))
    assert np.all(g["vertex"] <= g["triangle"]) and np.any(g["vertex"] < g["triangle"] - 1e-3)


def test_amplitude_is_proportional_and_vertex_needs_less_noise():
    ex, norms = example1_norms()
    idx, neighbouring = np.zeros(10, int), Neighbouring(ex.m, ex.alpha)
    c = {b: budget.tight_amplitude(norms, idx, ex.g, 2.0, neighbouring, bound=b) for b in BOUNDS}
    for b in BOUNDS:  # epsilon is exactly proportional to 1/c: the least c meets the budget with equality
        assert np.allclose(tight_epsilon(norms, idx, ExponentialSchedule(c[b], ex.g), neighbouring, bound=b), 2.0, rtol=1e-12)
    assert np.all(c["vertex"] < c["triangle"])


def test_vertex_feasible_where_triangle_is_not():
    """A budget between the two bounds at g -> 1 is met under the vertex bound and refused under the triangle."""
    ex, norms = example1_norms()
    idx, neighbouring = np.zeros(1, int), Neighbouring(ex.m, ex.alpha)
    one = np.array([ALMOST_ONE])
    tri = float(tight_epsilon(norms, idx, ExponentialSchedule(np.ones(1), one), neighbouring, bound="triangle")[0])
    ver = float(tight_epsilon(norms, idx, ExponentialSchedule(np.ones(1), one), neighbouring)[0])
    eps_star = 0.5 * (tri + ver)
    g = budget.tight_decay(norms, idx, np.ones(1), eps_star, neighbouring, np.zeros(1))
    assert float(tight_epsilon(norms, idx, ExponentialSchedule(np.ones(1), g), neighbouring)[0]) <= eps_star
    with pytest.raises(BudgetInfeasibleError):
        budget.tight_decay(norms, idx, np.ones(1), eps_star, neighbouring, np.zeros(1), bound="triangle")


@pytest.mark.parametrize("call", ["decay", "amplitude", "schedule"])
def test_bound_validated_at_the_door(call):
    ex, norms = example1_norms()
    idx, neighbouring = np.zeros(10, int), Neighbouring(ex.m, ex.alpha)
    with pytest.raises(DpdesignInputError, match="bound"):
        if call == "decay":
            budget.tight_decay(norms, idx, ex.c, 2.0, neighbouring, np.zeros(10), bound="exact")
        elif call == "amplitude":
            budget.tight_amplitude(norms, idx, ex.g, 2.0, neighbouring, bound=None)
        else:
            priv = GainPrivacy(norms, idx, np.array([0.61]), None, 0.95)
            budget.noise_schedule(priv, "full", "tight", ex.c, 2.0, neighbouring, np.zeros(10), bound="Vertex")


def test_contract_names_importable():
    for name in ["Neighbouring", "ExponentialSchedule", "PolynomialSchedule", "GeneralSchedule", "DifferenceDynamics",
                 "full_order_dynamics", "reduced_order_dynamics", "ImpulseNorms", "tight_epsilon", "epsilon_dp1", "epsilon_con2",
                 "epsilon_con3", "epsilon_cdpp", "epsilon_dp2", "epsilon_con4", "epsilon_con5", "epsilon_cdppp", "induced_1norm", "BOUNDS"]:
        assert hasattr(privacy, name), name
    for name in ["tight_decay", "tight_amplitude", "paper_decay_full", "paper_decay_reduced", "G_MARGIN", "paper_design_epsilon",
                 "tight_design_epsilon", "noise_schedule", "switching_decay", "switching_amplitude", "switching_noise_schedule",
                 "accuracy_schedule"]:
        assert name in budget_layer.__all__ and hasattr(budget_layer, name), name
    # the budget layer re-exports its own names, never the accounting's
    assert not set(budget_layer.__all__) & set(privacy.__all__)
    assert BOUNDS == ("vertex", "triangle")


def test_neighbouring_checked_at_the_door():
    for bad in ({"m": 0.0}, {"m": float("nan")}, {"alpha": 1.0}, {"alpha": 0.0}, {"h_constant": -1.0}):
        with pytest.raises(DpdesignInputError):
            Neighbouring(**bad)


# --------------------------------------------------------------------------- the one root search


@pytest.mark.parametrize("method", ["illinois", "bisect"])
def test_root_search_returns_the_accepted_end_near_a_closed_form_root(method):
    """phi(x) = 2 - x^2 on [0, 2]: the root is sqrt(2); the answer is never on the refused side."""
    calls = []

    def phi(x):
        calls.append(x)
        return 2.0 - x * x

    x = bracketed_root(phi, 0.0, 2.0, xtol=1e-12, method=method)
    assert 2.0 - x * x <= 0.0 and x - np.sqrt(2.0) <= 1e-11 * x
    assert all(0.0 <= p <= 2.0 for p in calls)
    if method == "illinois":
        assert len(calls) < 20  # superlinear: bisection needs about 40 for this width


def test_root_search_side_by_side_equals_one_at_a_time():
    """Array brackets are searched together, each as if alone (phi sees the open rows only)."""
    targets = np.array([0.3, 1.7, 2.9, 4.0])
    seen_rows = []

    def phi(x, rows):
        seen_rows.append(rows.copy())
        return targets[rows] - x**3

    together = bracketed_root(phi, np.zeros(4), np.full(4, 2.0), xtol=1e-13, ftol=1e-12)
    alone = [bracketed_root(lambda x, t=t: t - x**3, 0.0, 2.0, xtol=1e-13, ftol=1e-12) for t in targets]
    np.testing.assert_allclose(together, alone, rtol=1e-15)
    assert np.all(targets - together**3 <= 0) and np.allclose(together, np.cbrt(targets), rtol=1e-11)
    assert all(set(r) <= set(range(4)) for r in seen_rows)


def test_root_search_bisects_a_predicate_to_its_threshold():
    """A feasible/infeasible predicate (an LMI's answer): bisection halves the bracket down to xtol."""
    threshold = 0.637
    x = bracketed_root(lambda r: -1.0 if r >= threshold else 1.0, 0.5, 1.0, xtol=1e-9, method="bisect", steps=60)
    assert threshold <= x <= threshold * (1 + 1e-9)


def test_root_search_keeps_a_bad_top_rather_than_a_failing_point():
    """phi(hi) > 0 (a wrong bracket): hi comes back as given, never a point that fails."""
    assert bracketed_root(lambda x: 1.0 - 0.1 * x, 0.0, 2.0, xtol=1e-9) == 2.0
    with pytest.raises(DpdesignInputError, match="method"):
        bracketed_root(lambda x: -x, 0.0, 1.0, xtol=1e-9, method="brent")


def _priv_of(ex, observer):
    """The accounting inputs of a paper example's own gains, from the design analyze builds."""
    import dpdesign as dp
    from dpdesign.privacy.dynamics import gain_privacy

    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha, observer=observer,
                   T=getattr(ex, "T", None), accountant="tight")
    return gain_privacy(d.system, d.network, d.K, d.observer_gain)


@pytest.mark.parametrize("eps_star", [3.0, 5.0])
def test_noise_schedule_with_c_given_meets_the_budget_under_each_accountant(eps_star):
    """The decay the solver returns prices at eps_star again under the forward formula: the sound accountant, and the
    paper's closed forms (Corollary 5 full order, Corollary 10 reduced order: Theorems 5 and 10 solve these)."""
    from dpdesign.examples import example2
    from dpdesign.privacy import epsilon_cdpp, epsilon_cdppp

    ex = example1()
    priv = _priv_of(ex, "full")
    nb = Neighbouring(ex.m, ex.alpha)
    c = np.full(10, ex.c)
    g, c_out = budget.noise_schedule(priv, "full", "tight", c, eps_star, nb, np.zeros(10))
    assert c_out is c
    eps = tight_epsilon(priv.norms, priv.idx, ExponentialSchedule(c, g), nb)
    assert np.all(eps <= eps_star * (1 + 1e-12)) and np.allclose(eps, eps_star, rtol=1e-9)
    g, _ = budget.noise_schedule(priv, "full", "paper", c, eps_star, nb, np.zeros(10))
    l = priv.paper_l[priv.idx]
    assert np.all(g > np.maximum(l, ex.alpha))
    np.testing.assert_allclose(epsilon_cdpp(l, priv.L_norm, ex.m, c, g, ex.alpha), eps_star, rtol=1e-10)

    ex2 = example2()
    priv2 = _priv_of(ex2, "reduced")
    nb2 = Neighbouring(ex2.m, ex2.alpha)
    N = priv2.idx.size
    c2 = np.full(N, ex2.c)
    g2, _ = budget.noise_schedule(priv2, "reduced", "paper", c2, 2 * eps_star, nb2, np.zeros(N))
    v, w = priv2.paper_l[priv2.idx], priv2.paper_w[priv2.idx]
    assert np.all(g2 > np.maximum(v, ex2.alpha))
    np.testing.assert_allclose(epsilon_cdppp(v, w, ex2.m, c2, g2, ex2.alpha), 2 * eps_star, rtol=1e-10)


def test_noise_schedule_with_c_free_puts_g_above_the_envelope_decay_and_prices_c_exactly():
    """With c free, g sits G_MARGIN above max(rho(M_i), alpha) (the sound accountant's domain) and c_i is the least
    amplitude at that g: epsilon_i equals eps_star there.  Here alpha = 0.9 lies above rho(M_i) (0.5 on Example 1)."""
    from dpdesign.budget.decay import G_MARGIN

    ex = example1()
    priv = _priv_of(ex, "full")
    rho = priv.norms.radius()[priv.idx]
    nb = Neighbouring(ex.m, 0.9)
    assert np.all(rho < 0.9)
    g, c = budget.noise_schedule(priv, "full", "tight", None, 3.0, nb, np.zeros(10))
    np.testing.assert_allclose(g, 0.9 + G_MARGIN, rtol=0, atol=1e-15)
    eps = tight_epsilon(priv.norms, priv.idx, ExponentialSchedule(c, g), nb)
    np.testing.assert_allclose(eps, 3.0, rtol=1e-9)


def test_paper_budget_exists_exactly_when_eq_21_holds_and_its_refusal_names_the_threshold():
    """Theorem 5's quadratic has its root in (max(l_i, alpha), 1) iff m ||L||_1 < eps_star c_i (1 - alpha)(1 - l_i)
    (eq. (21)): the least c_i is m ||L||_1 / (eps_star (1 - alpha)(1 - l_i)).  Just above it the decay exists and
    prices at eps_star by Corollary 5; just below it the refusal names that c_i."""
    import re

    from dpdesign.privacy import epsilon_cdpp

    ex = example1()
    priv = _priv_of(ex, "full")
    l, eps_star = priv.paper_l[priv.idx], 2.0
    need = ex.m * priv.L_norm / (eps_star * (1 - ex.alpha) * (1 - l))
    g = budget.paper_decay_full(l, priv.L_norm, need * (1 + 1e-6), eps_star, ex.m, ex.alpha)
    assert np.all((g > np.maximum(l, ex.alpha)) & (g < 1))
    np.testing.assert_allclose(epsilon_cdpp(l, priv.L_norm, ex.m, need * (1 + 1e-6), g, ex.alpha), eps_star, rtol=1e-9)
    with pytest.raises(BudgetInfeasibleError) as info:
        budget.paper_decay_full(l, priv.L_norm, need * (1 - 1e-6), eps_star, ex.m, ex.alpha)
    named = [float(x) for x in re.findall(r"agent \d+: ([0-9.]+)", str(info.value))]
    assert named and np.allclose(named, need[0], rtol=1e-3)
