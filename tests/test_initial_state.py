"""Initial-state neighbouring: the accountant against an adversary written from the protocol's equations alone.

The adversary below never touches dpdesign's accountant, difference systems or protocol module:
it runs agent i's plant and observer twice, from ``x_i(0)`` and ``x_i(0) + v``, against the same
(random) received broadcasts, straight from the paper's equations (eq. (4), the full-order
observer eq. (6), the reduced-order observer eq. (24) from measured outputs), in extended
precision, and sums the Laplace likelihood-ratio bound ``||xhat - xhat'||_1 / b(k)`` (Gaussian:
``||xhat - xhat'||_2^2 / sigma(k)^2``) over the steps where the schedule has noise.  The claim must
never be below it, and (the loss is convex in v) one of the vertices ``+-m e_j`` must reach it.
"""

from __future__ import annotations

import json

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.analysis.initial_state_audit import audit_initial_state
from dpdesign.analysis.pairs.initial_state import initial_state_pair_loss, initial_state_pairs
from dpdesign.core.errors import DpdesignInputError
from dpdesign.examples import example1, example2
from dpdesign.privacy.initial_state import full_order_initial, initial_state_dynamics, initial_state_unit, vertex_losses

LD = np.longdouble


def adversary(design, agent: int, v: np.ndarray, received: np.ndarray, x0: np.ndarray, steps: int, *, start: int) -> float:
    """Loss of the pair (x0, x0 + v) of ``agent`` from two runs of the protocol's equations (Laplace, or mu for Gaussian).

    ``received[k]`` is ``sum_j a_ij theta_j(k)`` (the same in both runs); ``start`` the first noisy step.
    """
    A, B, C = (np.asarray(M, LD) for M in (design.system.A, design.system.B, design.system.C))
    K, L = np.asarray(design.K, LD), np.asarray(design.L, LD)
    d = LD(design.network.degrees[agent])
    c, g = LD(design.c[agent]), LD(design.g[agent])
    gaussian = design.noise == "gaussian"
    runs = []
    for init in (np.asarray(x0, LD), np.asarray(x0, LD) + np.asarray(v, LD)):
        if design.observer == "full":
            x, xhat, shown = init.copy(), np.zeros(A.shape[0], LD), []
            for k in range(steps):
                shown.append(xhat.copy())  # theta_i(k) - eta_i(k)
                u = K @ (received[k] - d * xhat)
                x, xhat = A @ x + B @ u, A @ xhat + B @ u + L @ (C @ x - C @ xhat)
        else:
            T = np.asarray(design.T, LD)
            Ti = np.linalg.inv(np.asarray(design.T, float)).astype(LD)
            Ab, Bb = T @ A @ Ti, T @ B
            q = C.shape[0]
            p = A.shape[0] - q
            A11, A12, A21, A22, B1, B2 = Ab[:p, :p], Ab[:p, p:], Ab[p:, :p], Ab[p:, p:], Bb[:p], Bb[p:]
            xb, x1hat, shown = T @ init, np.zeros(p, LD), []
            for k in range(steps):
                y = xb[p:]
                est = np.concatenate([x1hat, y])
                shown.append(est)
                u = K @ (received[k] - d * est)
                xb_next = Ab @ xb + Bb @ u
                ybar = xb_next[p:] - A22 @ y - B2 @ u
                x1hat = A11 @ x1hat + A12 @ y + B1 @ u + L @ (ybar - A21 @ x1hat)
                xb = xb_next
        runs.append(np.array(shown))
    diff = runs[0] - runs[1]
    b = c * g ** np.arange(steps).astype(LD)
    keep = np.arange(steps) >= start
    assert np.all(diff[~keep] == 0), "a noiseless step was moved: the schedule would leak"
    if gaussian:
        return float(np.sqrt(np.sum((diff[keep] ** 2).sum(axis=1) / b[keep] ** 2)))
    return float(np.sum(np.abs(diff[keep]).sum(axis=1) / b[keep]))


def _horizon(design, agent: int) -> int:
    """Steps with ``g^k >= 1e-6`` (extended precision keeps the cancellation below 1e-12 there)."""
    return int(np.floor(np.log(1e-6) / np.log(float(design.g[agent]))))


def _claim(design, agent: int) -> float:
    return float(design.mu_i[agent]) if design.noise == "gaussian" else float(design.epsilon_i[agent])


def _check_against_adversary(design, rng, *, random_v: int = 6) -> None:
    agent = int(rng.integers(design.network.N))
    n, H = design.system.n, _horizon(design, agent)
    received = rng.standard_normal((H, n)).astype(LD)
    x0 = rng.standard_normal(n)
    claim = _claim(design, agent)
    start = design.noise_start
    vertex = [adversary(design, agent, design.m * s * np.eye(n)[j], received, x0, H, start=start) for j in range(n) for s in (1, -1)]
    # the claim is never beaten ...
    assert max(vertex) <= claim * (1 + 1e-9)
    # ... and the worst vertex is the accountant's worst column over the same H steps (two independent codes, one sum)
    dyn, idx = initial_state_dynamics(design.system, design.network, design.K, design.observer_gain)
    norm = "l2" if design.noise == "gaussian" else "l1"
    head, _ = vertex_losses(dyn, int(idx[agent]), float(design.g[agent]), start=start, norm=norm, steps=H)
    scale = design.m / design.c[agent]
    expected = scale * (np.sqrt(head) if norm == "l2" else head)
    assert np.allclose(sorted(vertex[::2]), sorted(expected), rtol=1e-9) and np.allclose(vertex[::2], vertex[1::2], rtol=1e-12)
    for _ in range(random_v):
        v = rng.standard_normal(n)
        v *= design.m * rng.uniform(0.2, 1.0) / np.abs(v).sum()
        assert adversary(design, agent, v, received, x0, H, start=start) <= max(vertex) * (1 + 1e-12)


def _with_margin(design, margin: float = 0.78):
    """The same gains with every g_i at max(g_i, rho(Phi_i) / margin, 0.5), so the loss is not all in the tail beyond the
    adversary's horizon (g^H ~ 1e-6); None when rho(Phi_i) is too close to 1 for that."""
    dyn, idx = initial_state_dynamics(design.system, design.network, design.K, design.observer_gain)
    g = np.maximum(np.maximum(design.g, dyn.radius[idx] / margin), 0.5)
    if np.any(g >= 0.97):
        return None
    return dp.analyze(design.system.A, design.system.B, design.system.C, design.network.adjacency.toarray(), K=design.K, L=design.L,
                      T=design.T, g=g, c=design.c, m=design.m, alpha=design.alpha, observer=design.observer,
                      neighbouring="initial_state", schedule=design.schedule, noise=design.noise, delta=design.delta)


@pytest.mark.parametrize("observer", ["full", "reduced"])
@pytest.mark.parametrize("schedule", ["private_start", "paper"])
def test_example_designs_never_lose_more_than_the_claim(observer, schedule, rng):
    ex = example1() if observer == "full" else example2()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, T=ex.T, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha, observer=observer,
                   neighbouring="initial_state", schedule=schedule)
    assert d.neighbouring == "initial_state" and d.certified
    checked = _with_margin(d)
    assert checked is not None
    _check_against_adversary(checked, rng)


@pytest.mark.parametrize("noise", ["laplace", "gaussian"])
@pytest.mark.parametrize("observer", ["full", "reduced"])
def test_random_systems_never_lose_more_than_the_claim(noise, observer, rng):
    for _ in range(3):
        n = int(rng.integers(2, 4))
        q = int(rng.integers(1, n))
        A = rng.standard_normal((n, n))
        A *= rng.uniform(0.7, 1.1) / np.max(np.abs(np.linalg.eigvals(A)))
        B, C = rng.standard_normal((n, int(rng.integers(1, 3)))), rng.standard_normal((q, n))
        graph = nx.connected_watts_strogatz_graph(6, 2, 0.5, seed=int(rng.integers(1 << 30)))
        kw = {"noise": "gaussian", "delta": 1e-5} if noise == "gaussian" else {}
        try:
            d = dp.design_gains(A, B, C, graph, 2.0, method="riccati", observer=observer, c=None, neighbouring="initial_state", **kw)
        except dp.DpdesignError:
            continue  # not every draw is consensusable with these gains; the others are the test
        checked = _with_margin(d)
        if checked is not None:
            _check_against_adversary(checked, rng, random_v=3)


def test_first_order_deadbeat_closed_form():
    """A = B = C = 1, K = 1/d, L = 1: dx = (1, 1, 0, ...), dxh = (0, 1, 0, ...): the only moved broadcast is k = 1,
    so epsilon_i = m / b_i(1) = m / (c g) for both schedules (the paper's noise at k = 0 buys nothing)."""
    G = nx.petersen_graph()
    for schedule in ("private_start", "paper"):
        d = dp.analyze(np.eye(1), np.eye(1), np.eye(1), G, K=[[1 / 3]], L=[[1.0]], g=0.4, c=2.0, m=0.7, neighbouring="initial_state",
                       schedule=schedule)
        assert np.allclose(d.epsilon_i, 0.7 / (2.0 * 0.4), rtol=1e-10)
    dyn = full_order_initial(np.eye(1), np.eye(1), np.eye(1), np.array([[1 / 3]]), np.eye(1), [3.0])
    assert dyn.first_moved == 1 and dyn.radius[0] < 1e-7
    assert initial_state_unit(dyn, [0], [0.4], norm="l2")[0] == pytest.approx(1 / 0.4, rel=1e-10)


def test_pairs_replay_the_claim_and_the_audit_stays_below(rng):
    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 1.0, m=ex.m, alpha=ex.alpha, neighbouring="initial_state", c=None)
    res = initial_state_pairs(d, 3)
    assert res.loss == pytest.approx(d.epsilon_i[3], rel=1e-9) and res.loss <= d.epsilon_i[3] * (1 + 1e-9)
    assert initial_state_pair_loss(d, 3, 0.5 * res.v) == pytest.approx(0.5 * res.loss, rel=1e-12)  # linear in v
    for mode in ("network", "conditioned"):
        a = audit_initial_state(d, trials=2000, rng=rng, mode=mode)
        assert a.replay_error < 1e-9 and 0.0 <= a.lower <= d.epsilon_i[a.agent]
    report = dp.verify(d, trials=40, steps=40, rng=rng, audit_trials=1000)
    assert report.privacy.holds and report.privacy.sound_holds and report.privacy.neighbouring == "initial_state"


def test_budget_record_and_refusals():
    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 2.0, m=ex.m, alpha=ex.alpha, neighbouring="initial_state", c=None)
    assert d.certified and np.allclose(d.epsilon_i, 2.0, rtol=1e-9)
    fixed = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 2.0, m=ex.m, alpha=ex.alpha, neighbouring="initial_state", c=40.0)
    assert fixed.epsilon <= 2.0 * (1 + 1e-9)
    back = dp.load_design(json.loads(json.dumps(d.to_dict())))
    assert back.neighbouring == "initial_state" and back.schedule == d.schedule and np.allclose(back.epsilon_i, d.epsilon_i, rtol=1e-12)
    assert "initial state within l1 distance m" in d.report()
    with pytest.raises(DpdesignInputError, match="accountant"):
        dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, accountant="paper", neighbouring="initial_state")
    with pytest.raises(DpdesignInputError, match="max_onset"):
        dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, max_onset=3, neighbouring="initial_state")
    with pytest.raises(DpdesignInputError, match="neighbouring"):
        dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, neighbouring="outputs")
    with pytest.raises(DpdesignInputError, match="schedule"):
        dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, schedule="late")


def test_accuracy_objective_under_initial_state():
    """On the budget curve every agent meets eps_star exactly; the offset is never above the rate objective's when that
    design's g is below the ceiling; deadbeat first-order gains on the Petersen graph make the secret a one-shot, where
    the offset tends to the Laplace family's floor F = Var n eps^2 / (2 m^2) = 1 (one moved broadcast of scale m/eps)."""
    G = nx.petersen_graph()
    d = dp.design_gains(np.eye(1), np.eye(1), np.eye(1), G, 0.5, m=1.0, neighbouring="initial_state", c=None,
                        objective="accuracy", K=[[1 / 3]], L=[[1.0]])
    assert d.certified and np.allclose(d.epsilon_i, 0.5, rtol=1e-9)
    F = dp.accuracy(d).offset.mean_square * 10 * 0.5**2 / 2
    assert 1.0 <= F <= 1.0 + 1e-5  # g at the accountant's limit 1e-3: F = 1 / (1 - g^2)
    assert F == pytest.approx(1.0 / (1.0 - d.g[0] ** 2), rel=1e-9)
    ex = example1()
    rate = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 2.0, m=ex.m, alpha=ex.alpha, neighbouring="initial_state", c=None,
                           method="riccati")
    acc = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 2.0, m=ex.m, alpha=ex.alpha, neighbouring="initial_state", c=None,
                          method="riccati", objective="accuracy", max_rate=0.97)
    assert np.all(acc.g <= 0.97) and np.allclose(acc.epsilon_i, 2.0, rtol=1e-9)
    assert dp.accuracy(acc).offset.mean_square <= dp.accuracy(rate).offset.mean_square * (1 + 1e-12)
