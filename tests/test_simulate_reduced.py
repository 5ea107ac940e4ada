"""Reduced-order designs with several unmeasured states (n - q >= 2) through simulate and verify.

The reduced observer estimates the n - q unmeasured coordinates x1 of ``xbar = T x``; its
error ``e = x1 - x1hat`` obeys ``e(k+1) = (A11 - Lbar A21) e(k)`` whatever the noise, since
each agent knows its own input.  The simulated error is compared with that recursion run
directly in numpy from the blocks of ``Abar``.
"""

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp

from .strategies import chain


@pytest.fixture(scope="module", params=[3, 4], ids=["n3q1", "n4q1"])
def design(request):
    A, B, C = chain(request.param)
    d = dp.design_gains(A, B, C, nx.cycle_graph(5), 5.0, observer="reduced", c=1.0, m=1.0, alpha=0.5)
    assert d.observer == "reduced" and d.system.n - d.system.q == request.param - 1
    return d


def error_recursion(design, e0: np.ndarray, steps: int) -> np.ndarray:
    """(steps + 1, N, n - q): e(k) = (A11 - Lbar A21)^k e0 for each agent, from the blocks of Abar = T A T^-1."""
    T = np.asarray(design.T, float)
    Abar = T @ design.system.A @ np.linalg.inv(T)
    p = design.system.n - design.system.q
    F = Abar[:p, :p] - np.asarray(design.L, float) @ Abar[p:, :p]
    out = [e0]
    for _ in range(steps):
        out.append(out[-1] @ F.T)
    return np.array(out)


def observer_rho(design) -> float:
    T = np.asarray(design.T, float)
    Abar = T @ design.system.A @ np.linalg.inv(T)
    p = design.system.n - design.system.q
    return float(np.max(np.abs(np.linalg.eigvals(Abar[:p, :p] - np.asarray(design.L, float) @ Abar[p:, :p]))))


def test_simulated_observer_error_is_the_error_recursion(design):
    steps, p = 40, design.system.n - design.system.q
    sim = dp.simulate(design, steps=steps, trials=6, rng=1)
    # the observer starts at zero, so e(0) is x1(0); every run starts from the same x0
    want = error_recursion(design, sim.x[0, :, 0, :p], steps)
    got = sim.x[..., :p] - sim.xhat[..., :p]
    assert np.allclose(got, want[:, :, None, :], rtol=0, atol=1e-10)
    # the measured block of the estimate is the measurement itself
    assert np.array_equal(sim.xhat[..., p:], sim.x[..., p:])
    stats = dp.simulate(design, steps=steps, trials=6, rng=1, record="stats")
    want_ms = np.einsum("kid,kid->k", want, want)
    assert np.allclose(stats.observer_ms, want_ms, rtol=1e-8, atol=1e-20)


def test_observer_error_decays_at_the_observer_radius(design):
    steps = 60
    sim = dp.simulate(design, steps=steps, trials=4, rng=2, record="stats")
    # log ms = a + 2 k log r + p log k allows the k^p factor of (nearly) repeated eigenvalues
    k = np.arange(10, 41)
    X = np.stack([np.ones(k.size), k, np.log(k)], axis=1)
    coef = np.linalg.lstsq(X, np.log(sim.observer_ms[k]), rcond=None)[0]
    assert np.exp(coef[1] / 2) == pytest.approx(observer_rho(design), rel=0.02)
    assert observer_rho(design) == pytest.approx(design.rate_parts["observer"], rel=1e-6)


def test_verify_accepts_several_unmeasured_states(design):
    # verify sizes its own runs (the default): with a fixed 60 runs the rate test's stated false-alarm rate applies
    # to each seed, and one seed of the new noise streams is such an alarm (the fit converges to the claim)
    report = dp.verify(design, rng=0, audit_trials=1000)
    assert report.holds, report.report()
    assert report.privacy.audit is not None and report.privacy.audit.replay_error <= 1e-9
