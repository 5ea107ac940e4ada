"""The accuracy objective's designs, checked against computations written from the equations.

For ``design_gains(..., objective="accuracy")`` under both neighbouring relations:

* the agreement offset ``dp.accuracy(d).offset`` equals a brute-force sum over the scales the design
  runs (``d.noise_scale``): ``zeta = sum_t A^-(t+1) P_u G w(t)`` on the non-stable modes, ``w(t)`` of
  per-coordinate variance ``2 sum_j (r_j d_j b_j(t))^2`` (no Schur form, no Stein equation);
* the claim ``epsilon_i`` is the sound accountant's for those scales and no adjacent pair, run through
  the difference dynamics written out below, beats it (initial state: the worst vertex is exact, so the
  claim equals the brute-force worst vertex up to its truncation);
* ``verify`` finds no pair above the claim and the audit agrees.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.examples import example1
from dpdesign.privacy.dynamics import gain_privacy
from dpdesign.privacy.neighbouring import GeneralSchedule, Neighbouring
from dpdesign.privacy.triangle import triangle_generic

#: Steps of the brute-force sums: every schedule here decays at g <= 0.97, so 0.97^(2 H) is far below rounding.
H = 3000
EPS_STAR = 1.0


def _first_order():
    return np.eye(1), np.eye(1), np.eye(1)


@pytest.fixture(scope="module")
def designs():
    """One accuracy design per relation and plant (built once: each takes a few seconds)."""
    ex = example1()
    one = _first_order()
    star = nx.star_graph(9)
    return {
        ("output", "example1"): dp.design_gains(ex.A, ex.B, ex.C, ex.graph, EPS_STAR, c=None, objective="accuracy", max_rate=0.95),
        ("output", "star"): dp.design_gains(*one, star, EPS_STAR, c=None, objective="accuracy", max_rate=0.95),
        ("initial_state", "example1"): dp.design_gains(ex.A, ex.B, ex.C, ex.graph, EPS_STAR, c=None, objective="accuracy",
                                                        max_rate=0.95, neighbouring="initial_state"),
        ("initial_state", "star"): dp.design_gains(*one, star, EPS_STAR, c=None, objective="accuracy", max_rate=0.95,
                                                    neighbouring="initial_state"),
    }


CASES = [("output", "example1"), ("output", "star"), ("initial_state", "example1"), ("initial_state", "star")]


def _brute_offset(d) -> float:
    """``E||zeta||^2`` summed step by step from the scales ``d.noise_scale(H)`` (Laplace: variance 2 b^2)."""
    A = np.asarray(d.system.A, float)
    G = np.asarray(d.system.B, float) @ np.asarray(d.K, float)
    lam, V = np.linalg.eig(A)
    unstable = np.abs(lam) >= 1.0 - 1e-9
    # projector on the non-stable modes along the stable ones (A diagonalisable here, or every mode non-stable)
    P = np.eye(A.shape[0]) if unstable.all() else np.real(V[:, unstable] @ np.linalg.inv(V)[unstable])
    r = np.asarray(d.network.left_vector, float)
    amp = r * np.asarray(d.network.degrees, float)
    s = ((amp[None, :] * d.noise_scale(H)) ** 2).sum(axis=1)  # (H,) per-coordinate variance of w(t), halved
    Ainv = np.linalg.inv(A)
    M = Ainv @ P @ G  # A^-(t+1) P G at t = 0
    total = 0.0
    for t in range(H):
        total += 2.0 * s[t] * float(np.sum(M * M))
        M = Ainv @ M
    return total


@pytest.mark.parametrize("case", CASES)
def test_the_offset_is_the_brute_force_sum_over_the_scales_the_design_runs(designs, case):
    d = designs[case]
    assert d.neighbouring == case[0]
    expected = _brute_offset(d)
    assert dp.accuracy(d).offset.mean_square == pytest.approx(expected, rel=1e-8)


def _output_pair_loss(d, i: int, dy: np.ndarray) -> float:
    """Loss ``sum_k ||dxh_i(k)||_1 / b_i(k)`` of agent i under output difference dy (steps, q), every broadcast fixed.

    Full order: ``dxh(k+1) = (A - L C - d_i B K) dxh(k) + L dy(k)``, ``dxh(0) = 0``, broadcast shift ``dxh(k)``.
    """
    A, B, C = (np.asarray(x, float) for x in (d.system.A, d.system.B, d.system.C))
    K, L = np.asarray(d.K, float), np.asarray(d.observer_gain.L, float)
    F = A - L @ C - d.network.degrees[i] * B @ K
    b = d.noise_scale(dy.shape[0])[:, i]
    x, loss = np.zeros(A.shape[0]), 0.0
    for k in range(dy.shape[0]):
        shift = float(np.abs(x).sum())
        if shift > 0:
            loss += shift / b[k]
        x = F @ x + L @ dy[k]
    return loss


def _initial_pair_losses(d, i: int, steps: int) -> np.ndarray:
    """Per unit initial state ``dx(0) = m e_j``: ``sum_k ||dxh_i(k)||_1 / b_i(k)`` (full order, every broadcast fixed).

    ``dx(k+1) = A dx - d_i B K dxh``, ``dxh(k+1) = L C dx + (A - L C - d_i B K) dxh``, ``dxh(0) = 0``.
    """
    A, B, C = (np.asarray(x, float) for x in (d.system.A, d.system.B, d.system.C))
    K, L = np.asarray(d.K, float), np.asarray(d.observer_gain.L, float)
    n, di = A.shape[0], d.network.degrees[i]
    Phi = np.block([[A, -di * B @ K], [L @ C, A - L @ C - di * B @ K]])
    Z = np.vstack([d.m * np.eye(n), np.zeros((n, n))])  # columns: the n unit initial states
    b = d.noise_scale(steps)[:, i]
    loss = np.zeros(n)
    for k in range(steps):
        shift = np.abs(Z[n:]).sum(axis=0)
        if b[k] > 0:
            loss += shift / b[k]
        else:
            assert np.all(shift == 0), "a noiseless broadcast that an initial state moves"
        Z = Phi @ Z
    return loss


@pytest.mark.parametrize("case", [c for c in CASES if c[0] == "output"])
def test_the_output_claim_is_the_sound_accountants_and_no_pair_beats_it(designs, case, rng):
    d = designs[case]
    relation = Neighbouring(m=d.m, alpha=d.alpha)
    assert np.all(d.epsilon_i <= EPS_STAR * (1 + 1e-9))
    # the general-schedule accountant (triangle bound) prices the very table the design runs; the claim (vertex bound) is below it
    priv = gain_privacy(d.system, d.network, d.K, d.observer_gain)
    table = d.noise_scale(4000)
    tri = np.empty(d.network.N)
    for i in range(d.network.N):
        col, g_i = table[:, i], float(d.g[i])

        def p(k, col=col, g_i=g_i):  # the table, continued by its own decay beyond it
            k = np.asarray(k, float)
            return np.where(k < col.size, col[np.minimum(k, col.size - 1).astype(int)], col[-1] * g_i ** np.maximum(k - col.size + 1, 0))

        schedule = GeneralSchedule(np.ones(1), p, ratio=1.0 / g_i, horizon=4000)
        tri[i] = triangle_generic(priv.norms, np.asarray(priv.idx)[[i]], schedule, relation)[0]
    assert np.all(d.epsilon_i <= tri * (1 + 1e-9))
    # adjacent pairs written from the equations: unit-vertex envelopes and random signed vertices
    q = d.system.C.shape[0]
    steps = 400
    env = d.m * d.alpha ** np.arange(steps)
    for i in np.unique(d.network.degree_index, return_index=True)[1]:
        for _ in range(6):
            outs = rng.integers(q, size=steps)
            signs = rng.choice([-1.0, 1.0], size=steps)
            dy = np.zeros((steps, q))
            dy[np.arange(steps), outs] = signs * env
            assert _output_pair_loss(d, int(i), dy) <= d.epsilon_i[i] * (1 + 1e-9)
        for j in range(q):
            dy = np.zeros((steps, q))
            dy[:, j] = env
            assert _output_pair_loss(d, int(i), dy) <= d.epsilon_i[i] * (1 + 1e-9)


@pytest.mark.parametrize("case", [c for c in CASES if c[0] == "initial_state"])
def test_the_initial_state_claim_is_the_brute_force_worst_vertex(designs, case):
    """The loss is convex in dx(0), so its worst over the l1 ball is at a vertex ``+-m e_j``: exact, not a bound."""
    d = designs[case]
    assert np.all(d.epsilon_i <= EPS_STAR * (1 + 1e-9))
    for i in np.unique(d.network.degree_index, return_index=True)[1]:
        worst = float(np.max(_initial_pair_losses(d, int(i), 2000)))
        assert worst <= d.epsilon_i[i] * (1 + 1e-9)
        assert worst >= d.epsilon_i[i] * (1 - 1e-6)


@pytest.mark.parametrize("relation", [pytest.param("output", marks=pytest.mark.slow), "initial_state"])
def test_verify_holds_on_an_accuracy_design(designs, relation, rng):
    """The worst-pair search and the audit, on the star (the output relation's pair search takes ~7 s: slow)."""
    d = designs[(relation, "star")]
    report = dp.verify(d, trials=40, steps=60, rng=rng, audit_trials=1000)
    assert report.privacy.holds and report.privacy.sound_holds
