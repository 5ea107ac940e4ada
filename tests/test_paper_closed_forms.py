"""The paper-recipe budget (Theorems 5 and 10) against its own closed forms, solved here by a bracketing root finder.

Theorem 5 (design for a privacy budget, full order) solves Corollary 5's eq. (20),
``eps_i = m g ||L||_1 / (c (g - l)(g - alpha))``, for the least decay g_i in (max(l_i, alpha), 1) that
meets eps_star; the decay exists iff eq. (21), ``m ||L||_1 < eps_star c_i (1 - alpha)(1 - l_i)``.
Theorem 10 (design for a privacy budget, reduced order) does the same with Corollary 10's
``eps_i = m g (w + g - v) / (c (g - v)(g - alpha))`` and eq. (34), ``m (w_i + 1 - v_i) < eps_star c_i (1 - alpha)(1 - v_i)``.
Here each least decay is found by scipy's brentq on the corollary's formula written out, and each
threshold from the equation; the refusals must print that threshold per agent.
"""

import re

import numpy as np
import pytest
import scipy.optimize

import dpdesign.budget.fixed as budget
from dpdesign.budget.decay import G_MARGIN
from dpdesign.core.errors import BudgetInfeasibleError
from dpdesign.examples import example1
from dpdesign.privacy import ImpulseNorms, Neighbouring, full_order_dynamics
from dpdesign.privacy.dynamics import GainPrivacy

M, ALPHA, EPS = 0.5, 0.5, 2.0
NUM = r"([0-9]+(?:\.[0-9]+)?(?:e[-+]?[0-9]+)?)"


def eq20(l, L_norm, c, g):
    return M * g * L_norm / (c * (g - l) * (g - ALPHA))


def cor10(v, w, c, g):
    return M * g * (w + g - v) / (c * (g - v) * (g - ALPHA))


def least_decay_brentq(eps, floor):
    """The least g in (floor, 1) with eps(g) <= EPS (eps decreasing from +inf at the floor)."""
    return scipy.optimize.brentq(lambda g: eps(g) - EPS, floor + 1e-12, 1.0 - 1e-15, xtol=1e-15, rtol=1e-15)


def named_amplitudes(message):
    return {int(i): float(x) for i, x in re.findall(r"agent (\d+): " + NUM, message)}


# --------------------------------------------------------------------------- full order: Theorem 5, eq. (20), eq. (21)


def test_theorem_5_root_is_the_least_decay_meeting_eq_20():
    l = np.array([0.3, 0.61, 0.45, 0.7])
    c = np.array([1.2, 2.0, 5.0, 3.0])
    L_norm = 0.95
    g = budget.paper_decay_full(l, L_norm, c, EPS, M, ALPHA)
    ref = [least_decay_brentq(lambda x, i=i: eq20(l[i], L_norm, c[i], x), max(l[i], ALPHA)) for i in range(l.size)]
    np.testing.assert_allclose(g, ref, rtol=1e-12)
    np.testing.assert_allclose(eq20(l, L_norm, c, g), EPS, rtol=1e-9)


def test_theorem_5_refusal_prints_the_least_amplitude_of_eq_21_for_each_failing_agent():
    l = np.array([0.3, 0.61, 0.45, 0.7])
    L_norm = 0.95
    need = M * L_norm / (EPS * (1 - ALPHA) * (1 - l))  # eq. (21) with equality
    c = need * np.array([1.01, 0.99, 1.5, 0.9])  # agents 1 and 3 fall short
    with pytest.raises(BudgetInfeasibleError) as err:
        budget.paper_decay_full(l, L_norm, c, EPS, M, ALPHA)
    message = str(err.value)
    assert message.startswith("eps_star: expected m ||L||_1 < eps_star c_i (1 - alpha)(1 - l_i) (Theorem 5 "
                              "(design for a privacy budget, full order), eq. (21)); found violated for 2 agent(s).")
    named = named_amplitudes(message)
    assert sorted(named) == [1, 3]
    np.testing.assert_allclose([named[1], named[3]], need[[1, 3]], rtol=1e-3)
    assert message.endswith("; or use accountant='tight'.")
    assert ">= 1" not in message


def test_theorem_5_refuses_any_amplitude_when_l_reaches_1():
    """eq. (21) needs l_i < 1: with l_i >= 1 no c_i works, and the refusal says so instead of printing an amplitude."""
    l = np.array([0.61, 1.2, 1.0])
    with pytest.raises(BudgetInfeasibleError) as err:
        budget.paper_decay_full(l, 0.95, np.full(3, 1e6), EPS, M, ALPHA)
    message = str(err.value)
    assert "found violated for 2 agent(s)." in message
    assert message.endswith("found violated for 2 agent(s). l_i = ||A - LC - d_i BK||_1 >= 1 for agents [1, 2] (max 1.2): "
                            "no c works for them under the paper's accountant; or use accountant='tight'.")
    assert "Raise c" not in message


def test_theorem_5_refusal_names_both_kinds_of_failing_agent():
    """Agents short of eq. (21)'s amplitude and agents with l_i >= 1 fail together: both are named, each with its fix."""
    l = np.array([0.3, 1.1, 0.7, 0.5])
    L_norm = 0.95
    need = M * L_norm / (EPS * (1 - ALPHA) * (1 - l[[0, 2, 3]]))
    c = np.array([need[0] * 1.1, 1e6, need[1] * 0.9, need[2] * 1.2])  # agent 2 short, agent 1 beyond any c
    with pytest.raises(BudgetInfeasibleError) as err:
        budget.paper_decay_full(l, L_norm, c, EPS, M, ALPHA)
    message = str(err.value)
    assert "found violated for 2 agent(s). Raise c above: agent 2: " in message
    assert sorted(named_amplitudes(message)) == [2]
    np.testing.assert_allclose(named_amplitudes(message)[2], need[1], rtol=1e-3)
    assert "l_i = ||A - LC - d_i BK||_1 >= 1 for agents [1] (max 1.1)" in message


# --------------------------------------------------------------------------- reduced order: Theorem 10, Corollary 10, eq. (34)


V = np.array([0.1, 0.3, 0.6, 0.2])
W = np.array([0.86, 0.2, 0.5, 0.0])
NEED = M * (W + 1 - V) / (EPS * (1 - ALPHA) * (1 - V))  # eq. (34) with equality


def test_theorem_10_root_is_the_least_decay_meeting_corollary_10():
    """Just above eq. (34)'s amplitude (the root near 1) and well above it (near the floor): both are the least decay."""
    for factor in (1 + 1e-6, 1.5, 4.0):
        c = NEED * factor
        g = budget.paper_decay_reduced(V, W, c, EPS, M, ALPHA)
        ref = [least_decay_brentq(lambda x, i=i, c=c: cor10(V[i], W[i], c[i], x), max(V[i], ALPHA)) for i in range(V.size)]
        np.testing.assert_allclose(g, ref, rtol=1e-10)
        assert np.all((g > np.maximum(V, ALPHA)) & (g < 1))


def test_theorem_10_refusal_prints_the_least_amplitude_of_eq_34_for_each_failing_agent():
    c = NEED * np.array([0.98, 1.02, 0.95, 1.3])
    with pytest.raises(BudgetInfeasibleError) as err:
        budget.paper_decay_reduced(V, W, c, EPS, M, ALPHA)
    message = str(err.value)
    assert message.startswith("eps_star: expected m (w_i + 1 - v_i) < eps_star c_i (1 - alpha)(1 - v_i) (Theorem 10 "
                              "(design for a privacy budget, reduced order), eq. (34)); found violated for 2 agent(s). Raise c above: ")
    named = named_amplitudes(message)
    assert sorted(named) == [0, 2]
    np.testing.assert_allclose([named[0], named[2]], NEED[[0, 2]], rtol=1e-3)
    assert message.endswith(", or use accountant='tight'.")
    # the printed amplitudes are the threshold: 1% above them the decay exists
    budget.paper_decay_reduced(V, W, np.where(c < NEED, NEED * 1.01, c), EPS, M, ALPHA)


# --------------------------------------------------------------------------- the schedule with c free, paper accountant


def test_paper_schedule_with_c_free_prices_eq_20_at_the_fastest_decay():
    """c None: g_i = max(floor_i, max(rho(M_i), alpha, l_i) + G_MARGIN), and c_i makes eq. (20) equal eps_star there."""
    ex = example1()
    norms = ImpulseNorms(full_order_dynamics(ex.A, ex.B, ex.C, ex.K, ex.L, [3.0]))
    l = np.array([0.61])
    priv = GainPrivacy(norms, np.zeros(3, int), l, None, 0.95)
    floor = np.array([0.0, 0.8, 0.0])
    g, c = budget.noise_schedule(priv, "full", "paper", None, EPS, Neighbouring(M, ALPHA), floor)
    np.testing.assert_allclose(g, [0.61 + G_MARGIN, 0.8, 0.61 + G_MARGIN], rtol=1e-15)
    np.testing.assert_allclose(eq20(0.61, 0.95, c, g), EPS, rtol=1e-12)
    eps = budget.paper_design_epsilon(priv, "full", c, g, M, ALPHA)
    np.testing.assert_allclose(eps, EPS, rtol=1e-12)
    # outside Corollary 5's hypotheses (g_i <= l_i) the paper has no value: nan, not a number
    assert np.all(np.isnan(budget.paper_design_epsilon(priv, "full", c, np.array([0.6, 0.95, 0.55]), M, ALPHA)[[0, 2]]))


@pytest.mark.parametrize("v_i", [0.6, 0.65])  # one root is v_i itself: only rounding decided which of these was refused
def test_theorem_10_with_w_zero_meets_a_budget_that_every_decay_above_v_meets(v_i):
    v, w, c = np.array([v_i]), np.array([0.0]), np.array([2.0])
    assert M * (w + 1 - v) < EPS * c * (1 - ALPHA) * (1 - v)  # eq. (34) holds
    assert cor10(v, w, c, v + 1e-6) < EPS  # and so does the budget just above v_i
    g = budget.paper_decay_reduced(v, w, c, EPS, M, ALPHA)
    assert np.all((g > v) & (cor10(v, w, c, g) <= EPS * (1 + 1e-12)))
