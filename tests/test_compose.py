"""dp.compose: the epsilon of R runs on the same private data, and budgets over R runs."""

from __future__ import annotations

import numpy as np
import pytest

import dpdesign as dp
from dpdesign.examples import example1
from dpdesign.privacy.gaussian import gaussian_delta


@pytest.fixture(scope="module")
def designs():
    ex = example1()
    kw = {"m": ex.m, "alpha": ex.alpha, "c": 1.0}
    laplace = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, **kw)
    gaussian = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, noise="gaussian", delta=1e-6, **kw)
    return ex, laplace, gaussian


def test_one_run_is_the_design(designs):
    _, laplace, gaussian = designs
    assert dp.compose(laplace, runs=1) == laplace.epsilon
    assert dp.compose(gaussian, runs=1) == pytest.approx(gaussian.epsilon, rel=1e-12)


def test_hundred_runs(designs):
    _, laplace, gaussian = designs
    assert dp.compose(laplace, runs=100) == 100 * laplace.epsilon
    many = dp.compose(gaussian, runs=100)
    assert gaussian.epsilon < many < 0.25 * 100 * gaussian.epsilon
    # the composed claim is the Gaussian mechanism of sensitivity mu sqrt(100), which meets delta there
    assert gaussian_delta(many, gaussian.mu * 10.0) <= gaussian.delta * (1 + 1e-9)


def test_gaussian_composition_matches_dp_accounting(designs):
    """R-fold self-composition of dp-accounting's Gaussian privacy loss distribution (an independent reference)."""
    pld = pytest.importorskip("dp_accounting.pld.privacy_loss_distribution")
    _, _, gaussian = designs
    dist = pld.from_gaussian_mechanism(1.0 / gaussian.mu, sensitivity=1.0, value_discretization_interval=1e-3).self_compose(10)
    ref = dist.get_epsilon_for_delta(1e-6)
    assert dp.compose(gaussian, runs=10) == pytest.approx(ref, rel=5e-3)
    assert dp.compose(gaussian, runs=10) <= ref * (1 + 1e-9)  # the PLD is pessimistic


def test_other_delta(designs):
    _, _, gaussian = designs
    assert dp.compose(gaussian, runs=1, delta=1e-3) < gaussian.epsilon < dp.compose(gaussian, runs=1, delta=1e-9)


def test_bad_input(designs):
    _, laplace, gaussian = designs
    with pytest.raises(dp.DpdesignInputError, match="runs"):
        dp.compose(laplace, runs=0)
    with pytest.raises(dp.DpdesignInputError, match="runs"):
        dp.compose(laplace, runs=2.0)
    with pytest.raises(dp.DpdesignInputError, match="delta"):
        dp.compose(laplace, runs=2, delta=1e-6)
    with pytest.raises(dp.DpdesignInputError, match="delta"):
        dp.compose(gaussian, runs=2, delta=1.5)
    with pytest.raises(dp.DpdesignInputError, match="design"):
        dp.compose("design", runs=2)


@pytest.mark.parametrize("noise, delta, c", [("laplace", None, 1.0), ("laplace", None, None), ("gaussian", 1e-6, 3.0),
                                             ("gaussian", 1e-6, None)])
def test_budget_over_runs(designs, noise, delta, c):
    ex, _, _ = designs
    R = 10
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, m=ex.m, alpha=ex.alpha, c=c, noise=noise, delta=delta, runs=R)
    assert d.certified and d.runs == R and d.eps_star == 5.0
    assert dp.compose(d, runs=R) <= 5.0 * (1 + 1e-9)
    # the budget is spent, not wasted, unless the noise already decays at the gains' own rate
    floor = max(d.consensus.radius, d.observer_gain.radius)
    assert dp.compose(d, runs=R) == pytest.approx(5.0, rel=1e-6) or np.allclose(d.g, floor)
    if noise == "laplace":
        assert d.epsilon == pytest.approx(0.5, rel=1e-6)
    else:
        assert dp.compose(d, runs=R) < 0.5 * R * d.epsilon  # runs compose far below R x epsilon
    back = dp.load_design(d.to_dict())
    assert back.runs == R and back.certified and any("runs" in cond.name for cond in back.conditions)


def test_analyze_flags_a_budget_missed_over_runs(designs):
    ex, laplace, _ = designs
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=laplace.K, L=laplace.L, g=laplace.g, c=laplace.c, m=ex.m, alpha=ex.alpha,
                   eps_star=5.0, runs=2)
    assert not d.certified
    assert any("2 runs" in name for name in d.failing)
    assert np.isclose(dp.compose(d, runs=2), 2 * d.epsilon)
