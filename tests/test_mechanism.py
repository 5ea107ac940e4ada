"""The Mechanism type: Laplace and Gaussian against independent references (closed forms, dp-accounting, the libraries' oracles)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

import dpdesign as dp
from dpdesign.analysis.pairs.losses import is_gaussian
from dpdesign.examples import example1
from dpdesign.privacy.mechanism import LAPLACE, Gaussian, Laplace, Mechanism, as_mechanism


def _curve(eps: float, mu: float) -> float:
    """Balle and Wang's exact curve, written out with scipy's normal cdf (not dpdesign's log-space form)."""
    return float(norm.cdf(mu / 2 - eps / mu) - np.exp(eps) * norm.cdf(-mu / 2 - eps / mu))


def test_gaussian_oracle_mu_one_delta_at_one():
    """The DP libraries' oracle: the Gaussian mechanism of mu = 1 has delta(1) = 0.126936; its epsilon at that delta is 1."""
    assert _curve(1.0, 1.0) == pytest.approx(0.126936, abs=1e-6)
    assert float(Gaussian(delta=_curve(1.0, 1.0)).epsilon(1.0)) == pytest.approx(1.0, rel=1e-9)


@pytest.mark.parametrize("mu", [0.3, 1.0, 2.5])
@pytest.mark.parametrize("delta", [1e-3, 1e-6])
def test_gaussian_epsilon_lies_on_the_exact_curve(mu, delta):
    """epsilon(mu) is the least epsilon at which the written-out curve meets delta (a root: the curve crosses delta there)."""
    eps = float(Gaussian(delta).epsilon(mu))
    assert _curve(eps, mu) == pytest.approx(delta, rel=1e-6)
    assert _curve(eps * (1 - 1e-4), mu) > delta


def test_gaussian_epsilon_matches_dp_accounting():
    """Google's dp-accounting privacy loss distribution of the Gaussian mechanism (sensitivity 1, sigma = 1/mu)."""
    pld = pytest.importorskip("dp_accounting.pld.privacy_loss_distribution")
    for mu in (0.5, 1.0, 2.0):
        dist = pld.from_gaussian_mechanism(1.0 / mu, sensitivity=1.0, value_discretization_interval=1e-4)
        for delta in (1e-3, 1e-6):
            ref = dist.get_epsilon_for_delta(delta)  # pessimistic: never below the exact epsilon, and close to it
            ours = float(Gaussian(delta).epsilon(mu))
            assert ours <= ref * (1 + 1e-9)
            assert ours >= ref * (1 - 2e-3)


def test_gaussian_composition_matches_dp_accounting():
    """R runs compose to the mechanism of sensitivity mu sqrt(R): dp-accounting's R-fold self-composed PLD agrees."""
    pld = pytest.importorskip("dp_accounting.pld.privacy_loss_distribution")
    mu, runs, delta = 0.7, 5, 1e-5
    dist = pld.from_gaussian_mechanism(1.0 / mu, sensitivity=1.0, value_discretization_interval=1e-4).self_compose(runs)
    ref = dist.get_epsilon_for_delta(delta)
    ours = float(Gaussian(delta).compose(mu, runs))
    assert ours <= ref * (1 + 1e-9)
    assert ours >= ref * (1 - 3e-3)
    assert ours == pytest.approx(float(Gaussian(delta).epsilon(mu * np.sqrt(runs))), rel=1e-15)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(0.0, 50.0), min_size=1, max_size=6), st.integers(1, 1000))
def test_laplace_composes_to_r_epsilon(losses, runs):
    """Basic composition: R runs of pure epsilon-DP cost R epsilon, agent by agent."""
    np.testing.assert_array_equal(Laplace().compose(losses, runs), runs * np.asarray(losses))
    np.testing.assert_array_equal(Laplace().epsilon(losses), np.asarray(losses))


def test_laplace_oracle_three_and_two_compose_to_four():
    """The libraries' oracle: 3 x Lap(1) + 2 x Lap(2) on a sensitivity-1 query compose to epsilon 3 * 1 + 2 * 0.5 = 4."""
    assert float(Laplace().compose(1.0, 3) + Laplace().compose(0.5, 2)) == 4.0


def test_loss_targets_invert_composition():
    """The largest per-run loss meeting eps_star over R runs composes back to eps_star."""
    assert LAPLACE.loss_target(6.0, 3) == 2.0
    g = Gaussian(1e-6)
    mu = g.loss_target(2.0, 4)
    assert float(g.compose(mu, 4)) == pytest.approx(2.0, rel=1e-9)


def test_the_interface_values():
    assert (Laplace.name, Laplace.norm, Laplace().delta) == ("laplace", 1, None)
    assert (Gaussian.name, Gaussian.norm, Gaussian(1e-6).delta) == ("gaussian", 2, 1e-6)
    assert Laplace().describe() == "Laplace, pure epsilon-DP"
    assert Gaussian(1e-6).describe() == "Gaussian, delta = 1e-06"
    # frozen, hashable, comparable
    assert Gaussian(1e-6) == Gaussian(1e-6) and Gaussian(1e-6) != Gaussian(1e-5) and Laplace() == LAPLACE
    assert len({Gaussian(1e-6), Gaussian(1e-6), Laplace()}) == 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        Gaussian(1e-6).delta = 0.5
    assert issubclass(Laplace, Mechanism) and issubclass(Gaussian, Mechanism)


@pytest.mark.parametrize(("noise", "delta", "match"), [
    ("uniform", None, "noise: expected one of"),
    ("laplace", 1e-6, "delta: expected None with noise='laplace'"),
    ("gaussian", None, "delta: expected a probability in"),
    ("gaussian", 1.5, "delta: expected a probability in"),
    ("gaussian", True, "delta: expected a probability in"),
    (Gaussian(1e-6), 1e-5, "delta: expected None or 1e-06"),
])
def test_as_mechanism_refuses_with_the_argument_named(noise, delta, match):
    with pytest.raises(dp.DpdesignInputError, match=match):
        as_mechanism(noise, delta)


def test_as_mechanism_parses_names_and_passes_mechanisms():
    assert as_mechanism("laplace") is LAPLACE
    assert as_mechanism("gaussian", 1e-6) == Gaussian(1e-6)
    assert as_mechanism(Gaussian(1e-6), 1e-6) == Gaussian(1e-6)


@pytest.fixture(scope="module")
def gaussian_designs():
    ex = example1()
    kw = {"m": ex.m, "alpha": ex.alpha, "method": "riccati", "c": None}
    by_name = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 4.0, noise="gaussian", delta=1e-6, **kw)
    by_object = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 4.0, noise=Gaussian(1e-6), **kw)
    return by_name, by_object


def test_a_design_holds_its_mechanism_and_still_says_its_name(gaussian_designs):
    by_name, by_object = gaussian_designs
    assert by_name.mechanism == Gaussian(1e-6) and by_name.noise == "gaussian" and by_name.delta == 1e-6
    np.testing.assert_array_equal(by_name.epsilon_i, by_object.epsilon_i)
    np.testing.assert_array_equal(by_name.c, by_object.c)
    # the design's epsilon_i are its mechanism's epsilon of the recorded sensitivities
    np.testing.assert_array_equal(by_name.epsilon_i, by_name.mechanism.epsilon(by_name.mu_i))
    assert dp.compose(by_name, runs=4) == pytest.approx(float(np.max(Gaussian(1e-6).epsilon(by_name.mu_i * 2.0))), rel=1e-12)


def test_is_gaussian_asks_a_design_never_guesses_laplace(gaussian_designs):
    """An object without a mechanism is an error, not quietly a Laplace design."""
    assert is_gaussian(gaussian_designs[0])
    assert not is_gaussian(dataclasses.replace(gaussian_designs[0], mechanism=Laplace(), mu_i=None))

    class NoNoise:
        pass

    with pytest.raises(AttributeError):
        is_gaussian(NoNoise())
