"""Refusals of the accounting and budget layers: each names the argument, the value it needs, and a fix that works.

Every message has the four parts of :func:`dpdesign.core.errors.explain` ("argument: expected ...; found
....  fix").  Where a refusal prints a number (the least c_i, the largest m, the least eps_star), the
number is checked by acting on it: just past it the call succeeds, just short of it the call is refused
again, so the advice is both right and tight.  Where it prints a threshold of the paper (eq. (21),
eq. (34)), the threshold is computed here from the paper's formula.

rename-labels: skip (the closed forms are looked up by their labels, to check the printed citation)
"""

import re

import numpy as np
import pytest

import dpdesign.budget.fixed as budget
from dpdesign.core.citations import cite
from dpdesign.core.errors import BudgetInfeasibleError, DpdesignInputError, InfeasibleDesignError
from dpdesign.examples import example1
from dpdesign.privacy import (
    BOUNDS, DifferenceDynamics, ExponentialSchedule, ImpulseNorms, Neighbouring, PolynomialSchedule, epsilon_cdpp, epsilon_cdppp, epsilon_con2, epsilon_con4,
    epsilon_con5, full_order_dynamics, tight_epsilon,
)


#: A number as the messages print it (``:.4g``: no trailing point, maybe an exponent).
NUM = r"([0-9]+(?:\.[0-9]+)?(?:e[-+]?[0-9]+)?)"


def _numbers(pattern, text):
    return [float(x) for x in re.findall(pattern.replace("NUM", NUM), text)]


def _example1_norms():
    ex = example1()
    return ex, ImpulseNorms(full_order_dynamics(ex.A, ex.B, ex.C, ex.K, ex.L, [3.0]))


# --------------------------------------------------------------------------- the neighbouring relation


@pytest.mark.parametrize("kwargs, expected, found, fix", [
    ({"m": 0.0}, "a finite envelope amplitude > 0", "0.0", "Pass e.g. m=1.0."),
    ({"m": float("inf")}, "a finite envelope amplitude > 0", "inf", "Pass e.g. m=1.0."),
    ({"alpha": 1.0}, "an envelope decay in (0, 1)", "1.0", "Pass e.g. alpha=0.5."),
    ({"h_constant": 0.0}, "a finite constant C > 0 with h(k) <= C alpha^k", "0.0",
     "State the envelope's geometric bound, e.g. h_constant=2.0."),
])
def test_neighbouring_refusal_names_the_argument_its_range_and_a_valid_value(kwargs, expected, found, fix):
    """The fix proposes a value; that value is accepted."""
    (argument,) = kwargs
    with pytest.raises(DpdesignInputError) as err:
        Neighbouring(**kwargs)
    assert str(err.value) == f"{argument}: expected {expected}; found {found}. {fix}"
    proposed = float(re.search(rf"{argument}=([0-9]+\.[0-9]+)", fix).group(1))
    assert getattr(Neighbouring(**{argument: proposed}), argument) == proposed


# --------------------------------------------------------------------------- the paper's closed forms


@pytest.mark.parametrize("call, argument, label, found", [
    (lambda h: epsilon_con2(1.2, 0.9, 0.5, 1.0, h), "l_i", "con2", "l_i = 1.2"),
    (lambda h: epsilon_con4(1.5, 0.3, 0.5, 1.0, h), "v_i", "con4", "v_i = 1.5"),
    (lambda h: epsilon_con5(0.8, 0.3, 0.5, 1.0, 0.7, h), "v_i", "con5",
     "v_i = 0.8, g_i = 0.7"),
    (lambda h: epsilon_cdpp(0.8, 0.9, 0.5, 1.0, 0.7, 0.5), "l_i", "CDPP",
     "max(l_i - g_i) = 0.1"),
    (lambda h: epsilon_cdppp(0.5, 0.3, 0.5, 1.0, 0.7, 0.8), "alpha", "CDPPP",
     "alpha = 0.8, min g_i = 0.7"),
])
def test_closed_form_refusal_cites_its_corollary_in_full_and_the_offending_values(call, argument, label, found):
    """The hypothesis and the fix both cite the corollary as docs/paper_numbering.rst prints it (number and name)."""
    with pytest.raises(InfeasibleDesignError) as err:
        call(lambda b: 0.5**b)
    message = str(err.value)
    corollary = cite(label)
    assert message.startswith(f"{argument}: expected ")
    assert f"(hypothesis of {corollary}); found {found}. The paper's {corollary} does not apply; use accountant='tight'." in message


def test_polynomial_conditions_state_the_matrix_norm_they_bound():
    with pytest.raises(InfeasibleDesignError, match=re.escape("l_i: expected l_i = ||A - LC - d_i BK||_1 < 1 (hypothesis of")):
        epsilon_con2(1.2, 0.9, 0.5, 1.0, lambda b: 0.5**b)
    with pytest.raises(InfeasibleDesignError, match=re.escape("v_i: expected v_i = ||A11 - d_i B1 K1||_1 < 1 (hypothesis of")):
        epsilon_con4(1.5, 0.3, 0.5, 1.0, lambda b: 0.5**b)


# --------------------------------------------------------------------------- the budget: the sound accountant


def test_unreachable_budget_names_a_least_c_a_largest_m_and_a_least_eps_star_that_each_work():
    """Even g -> 1 misses eps_star: each of the three remedies the refusal prints is feasible just past its number
    and refused just short of it (the loss at g -> 1 is m/c times a unit loss, so the numbers are exact)."""
    ex, norms = _example1_norms()
    idx = np.zeros(3, int)
    c = np.array([0.01, 0.02, 0.01])
    eps_star, floor = 2.0, np.zeros(3)
    nb = Neighbouring(ex.m, ex.alpha)
    with pytest.raises(BudgetInfeasibleError) as err:
        budget.tight_decay(norms, idx, c, eps_star, nb, floor)
    message = str(err.value)
    assert message.startswith("eps_star: expected a budget reachable with noise decay g_i < 1 (tight accountant); found ")
    assert "for 3 agent(s)" in message
    need_c = _numbers(r"agent \d: NUM", message)
    (least,) = _numbers(r"\(least NUM\)", message)
    (m_max,) = _numbers(r"lower m below NUM", message)
    (eps_min,) = _numbers(r"raise eps_star above NUM", message)
    assert len(need_c) == 3 and need_c[0] == need_c[1] == need_c[2]  # one degree: the same least amplitude
    assert np.isclose(eps_min, 2 * least, rtol=1e-3)  # the smaller c misses by twice as much
    slack = 1e-2  # the numbers are printed to 4 digits
    budget.tight_decay(norms, idx, np.array(need_c) * (1 + slack), eps_star, nb, floor)
    budget.tight_decay(norms, idx, c, eps_star, Neighbouring(m_max * (1 - slack), ex.alpha), floor)
    budget.tight_decay(norms, idx, c, eps_min * (1 + slack), nb, floor)
    for refused in [(np.array(need_c) * (1 - slack), eps_star, nb), (c, eps_star, Neighbouring(m_max * (1 + slack), ex.alpha)),
                    (c, eps_min * (1 - slack), nb)]:
        with pytest.raises(BudgetInfeasibleError):
            budget.tight_decay(norms, idx, refused[0], refused[1], refused[2], floor)


def test_unreachable_budget_lists_six_agents_and_counts_the_rest():
    from dpdesign.budget.decay import agents_text

    text = agents_text(np.arange(9), np.linspace(1.0, 9.0, 9))
    assert text == ("agent 0: 1, agent 1: 2, agent 2: 3, agent 3: 4, agent 4: 5, agent 5: 6 (and 3 more)")
    assert agents_text(np.array([4, 7]), np.array([0.5, 0.25])) == "agent 4: 0.5, agent 7: 0.25"


# --------------------------------------------------------------------------- the sound accountant's domain


def test_decay_outside_the_domain_names_the_agent_and_the_interval():
    ex, norms = _example1_norms()
    rho = float(norms.radius()[0])
    g = np.array([max(rho, ex.alpha), 0.9, 0.95])
    for bound in BOUNDS:
        with pytest.raises(InfeasibleDesignError) as err:
            tight_epsilon(norms, np.zeros(3, int), ExponentialSchedule(np.ones(3), g), Neighbouring(ex.m, ex.alpha), bound=bound)
        assert str(err.value) == (f"g[0]: expected a decay in (max(rho(M_i), alpha), 1) = ({max(rho, ex.alpha):.6g}, 1); "
                                  f"found g = {g[0]:.6g}. Raise g_i above the spectral radius of the estimate-difference "
                                  "dynamics and alpha.")


def test_decay_outside_the_domain_names_the_offending_agent():
    ex, norms = _example1_norms()
    g = np.array([0.9, max(float(norms.radius()[0]), ex.alpha), 0.95])
    with pytest.raises(InfeasibleDesignError, match=re.escape("g[1]: expected")):
        tight_epsilon(norms, np.zeros(3, int), ExponentialSchedule(np.ones(3), g), Neighbouring(ex.m, ex.alpha))


def test_general_envelope_refusals_name_the_promise():
    _, norms = _example1_norms()
    sched = PolynomialSchedule(np.ones(1))
    h = lambda k: 0.5 ** np.asarray(k, float)
    with pytest.raises(DpdesignInputError) as err:
        tight_epsilon(norms, [0], sched, Neighbouring(1.0, 0.5, h=h))
    assert str(err.value).startswith("neighbouring.h_constant: expected the promise h(k) <= C alpha^k for every k")
    assert str(err.value).endswith("pass Neighbouring(h=..., h_constant=C).")
    with pytest.raises(DpdesignInputError) as err:  # h(0) = 1 is above the promised 0.5 alpha^0
        tight_epsilon(norms, [0], sched, Neighbouring(1.0, 0.5, h=h, h_constant=0.5))
    assert str(err.value) == ("neighbouring.h: expected h(k) finite, >= 0 and at most h_constant alpha^k = 0.5 * 0.5^k; "
                              "found h(0) = 1. Fix the envelope or state a larger h_constant.")
    with pytest.raises(DpdesignInputError) as err:
        tight_epsilon(norms, [0], sched, Neighbouring(1.0, 0.5, max_onset=3))
    assert str(err.value).startswith("max_onset: expected None for non-exponential schedules or general envelopes; found 3.")


# --------------------------------------------------------------------------- unstable difference dynamics


def _scalar_norms(*f):
    """Scalar full-order difference dynamics beta(k+1) = f beta(k) + dy(k), one row per f."""
    F = np.array(f, dtype=float)[:, None, None]
    return ImpulseNorms(DifferenceDynamics(F, np.ones_like(F), np.zeros_like(F), False))


def test_budget_names_only_the_agent_whose_difference_dynamics_do_not_contract():
    """rho(F) = 1.05 for agent 1: no g < 1 prices it; the stable agents' budget (eq. (20) at l = 0.6, L = 1, a root
    of 10 (g - 0.6)(g - 0.5) = g) is untouched, and the refusal names agent 1 alone."""
    norms = _scalar_norms(0.6, 1.05)
    nb = Neighbouring(1.0, 0.5)
    g = budget.tight_decay(norms, np.array([0, 0]), np.ones(2), 10.0, nb, np.zeros(2))
    np.testing.assert_allclose(g, (12 + np.sqrt(24.0)) / 20, rtol=1e-12)
    with pytest.raises(BudgetInfeasibleError) as err:
        budget.tight_decay(norms, np.array([0, 1, 0]), np.ones(3), 10.0, nb, np.zeros(3))
    message = str(err.value)
    assert "for 1 agent(s)" in message and "agent 1:" in message and "agent 0" not in message and "agent 2" not in message


def test_budget_refusal_for_unstable_dynamics_says_why_instead_of_printing_inf():
    with pytest.raises(BudgetInfeasibleError) as err:
        budget.tight_decay(_scalar_norms(0.6, 1.05), np.array([0, 1]), np.ones(2), 10.0, Neighbouring(1.0, 0.5), np.zeros(2))
    assert "inf" not in str(err.value) and "below 0;" not in str(err.value)


def test_decay_at_exactly_the_spectral_radius_is_outside_the_domain():
    """The domain is open at rho(F): at g = rho(F) = 0.6 (above alpha) the loss series diverges, so it is refused."""
    norms = _scalar_norms(0.6)
    assert norms.radius()[0] == 0.6
    for bound in BOUNDS:
        with pytest.raises(InfeasibleDesignError, match=re.escape("g[0]: expected a decay in (max(rho(M_i), alpha), 1) = (0.6, 1)")):
            tight_epsilon(norms, [0], ExponentialSchedule(np.ones(1), np.array([0.6])), Neighbouring(1.0, 0.5), bound=bound)
