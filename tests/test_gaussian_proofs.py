"""Every step of the Gaussian accountants' proofs, each against something computed without them.

* the branch and bound of :mod:`dpdesign.privacy.gram_search` against enumeration of every
  vertex sequence, on draws where its greedy start misses the maximum;
* the vertex bound alone (``GaussianBound.vertex``) and the l2-gain bound alone
  (``GaussianBound.gain``) against brute-force pairs and the long-horizon ascent adversary,
  and their closed forms on scalar systems;
* the l2-gain certificate as a dissipation inequality on simulated inputs;
* a case where the onset term binds, and the onset pair found by the pair search;
* the switching accountant: triangle never below vertex on reduced switching sets, and the
  common l2-gain bound above pairs along constant and alternating signals.
"""

from __future__ import annotations

import itertools
from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.analysis.pairs.gaussian import search_gaussian_pair
from dpdesign.analysis.pairs.gaussian_ascent import ascend_along, ascend_gaussian_pair
from dpdesign.examples import example2
from dpdesign.model.switching import as_switching_network
from dpdesign.privacy.dynamics import DifferenceDynamics, gain_privacy
from dpdesign.privacy.impulse import ImpulseNorms
from dpdesign.privacy.neighbouring import Neighbouring
from dpdesign.privacy.gaussian import _vectors, gaussian_bound, gaussian_sensitivity
from dpdesign.privacy.gaussian_gain import (
    gain_bound,
    l2_certificate,
    scaled_system,
    switching_gain_bound,
)
from dpdesign.privacy.gaussian_switching import gaussian_switching_bound, gaussian_switching_mu
from dpdesign.privacy.gram_search import branch_and_bound
from dpdesign.privacy.switching_rates import switching_privacy

from .test_gaussian import _mu_of_pair, _random_dynamics, _vertex_pairs

A2 = np.array([[1.0, 0.1], [0.0, 1.0]])
B2 = np.array([[0.0], [1.0]])


# --------------------------------------------------------------------------- branch and bound


def _enumerated(vecs: np.ndarray, J: int, q: int) -> float:
    best = 0.0
    for combo in itertools.product(range(2 * q), repeat=J):
        S = sum((1.0 if c < q else -1.0) * vecs[s * q + c % q] for s, c in enumerate(combo))
        best = max(best, float(np.linalg.norm(S)))
    return best


@pytest.mark.parametrize("seed", [0, 20, 22, 32, 33, 56])
def test_branch_and_bound_reaches_the_enumerated_maximum_where_the_greedy_start_misses_it(seed):
    q, n, H, J, r = 2, 2, 7, 5, 0.8
    base = np.random.default_rng(seed).normal(size=(q, H * n))
    vecs = _vectors(base, None, J, n, r, False)
    gram = vecs @ vecs.T
    W = np.array([0.0] + [_enumerated(vecs, k, q) for k in range(1, J + 1)])  # exact: valid bounds on k free steps
    _, greedy, *_ = branch_and_bound(gram, J, q, W, r, budget=0)  # no node: the greedy start and its ascent
    assert greedy < W[J] * (1 - 1e-6)  # the case needs the search
    upper, lower, choice, _, exact = branch_and_bound(gram, J, q, W, r)
    assert exact and upper == pytest.approx(W[J], rel=1e-12) and lower == pytest.approx(W[J], rel=1e-12)
    signs, cols = np.sign(choice), np.abs(choice) - 1
    assert sorted(cols // q) == list(range(J))  # one vertex per step
    assert np.linalg.norm((signs[:, None] * vecs[cols]).sum(axis=0)) == pytest.approx(W[J], rel=1e-12)


@pytest.mark.parametrize("seed", [0, 33])
def test_a_search_out_of_nodes_returns_an_open_bound_above_the_maximum(seed):
    q, n, H, J, r = 2, 2, 7, 5, 0.8
    base = np.random.default_rng(seed).normal(size=(q, H * n))
    vecs = _vectors(base, None, J, n, r, False)
    W = np.array([0.0] + [_enumerated(vecs, k, q) for k in range(1, J + 1)])
    upper, lower, _, nodes, exact = branch_and_bound(vecs @ vecs.T, J, q, W, r, budget=8)
    assert not exact and nodes >= 8
    assert lower <= W[J] * (1 + 1e-12) <= upper * (1 + 1e-12)


# --------------------------------------------------------------------------- each bound alone against pairs


@pytest.mark.parametrize("seed, released, q", [(0, False, 1), (1, False, 2), (3, True, 2), (4, True, 2)])
def test_each_bound_alone_is_above_every_vertex_pair_and_the_vertex_bound_is_tight_at_fast_fade(seed, released, q):
    rng = np.random.default_rng(seed)
    dyn = _random_dynamics(rng, n=3, q=q, released=released, radius=0.5)
    g, alpha = 0.7, 0.1
    b = gaussian_bound(ImpulseNorms(dyn), 0, g, Neighbouring(1.0, alpha))
    brute = max(_mu_of_pair(dyn, 0, dy, g) for dy in _vertex_pairs(q, 6, alpha, 160))
    assert brute <= b.vertex * (1 + 1e-9) and brute <= b.gain * (1 + 1e-9)
    assert b.vertex <= brute * (1 + 1e-3)  # r^6 ~ 1e-5: the vertex bound is the worst pair
    assert b.value == min(b.vertex, b.gain) and b.interior == min(b.vertex_interior, b.gain_interior)


@pytest.mark.parametrize("seed, released, q, r", [(11, False, 1, 0.95), (12, False, 2, 0.9), (13, True, 1, 0.97),
                                                  (14, True, 2, 0.9), (15, False, 2, 0.6)])
def test_both_bounds_are_above_the_ascent_adversary_and_the_gain_bound_is_tight_at_slow_fade(seed, released, q, r):
    rng = np.random.default_rng(seed)
    dyn = _random_dynamics(rng, n=2, q=q, released=released, radius=0.6)
    g = 0.8
    b = gaussian_bound(ImpulseNorms(dyn), 0, g, Neighbouring(1.0, r * g))
    found = ascend_along(dyn, [0], g, r * g, rng=rng)
    assert found <= b.gain * (1 + 1e-9) and found <= b.vertex * (1 + 1e-9)
    assert found <= b.interior * (1 + 1e-9) or released  # full order: every pair is all-interior
    if r >= 0.9:
        assert b.gain <= found * 1.1  # within 10% of a real pair where the vertex bound degrades


def test_gain_bound_meets_the_closed_form_of_a_released_output():
    """Nothing but the released output: mu^2 = sum_k r^(2k) for the constant pair, and no pair has more."""
    dyn = DifferenceDynamics(np.array([[[0.3]]]), np.zeros((1, 1, 1)), np.zeros((1, 1, 1)), released=True)
    for r in (0.5, 0.9, 0.99):
        b = gain_bound(dyn.F[0], dyn.G[0], dyn.E[0], True, 0.9, 0.9 * r)
        exact = 1.0 / np.sqrt(1.0 - r * r)
        assert exact <= b.value * (1 + 1e-12) and b.value <= exact * (1 + 1e-4)


@pytest.mark.parametrize("r", [0.9, 0.99])
def test_the_gain_bound_meets_the_closed_form_of_a_positive_scalar_plant_at_slow_fade(r):
    """F = a > 0: the constant pair is the worst (every response is positive); its mu summed over 10^5 steps."""
    a, b_, g = 0.5, 1.0, 0.8
    dyn = DifferenceDynamics(np.array([[[a]]]), np.array([[[b_]]]), np.zeros((1, 1, 1)), released=False)
    x, total = 0.0, 0.0
    for k in range(100_000):
        total += x * x
        x = (a * x + b_ * r**k) / g
    exact = np.sqrt(total)
    bound = gaussian_bound(ImpulseNorms(dyn), 0, g, Neighbouring(1.0, r * g))
    assert exact <= bound.gain * (1 + 1e-9) and exact <= bound.vertex * (1 + 1e-9)
    assert bound.gain <= exact * 1.01
    if r == 0.9:
        assert bound.vertex <= exact * 1.01  # every response aligned, and r^J small: the vertex bound is exact too
    else:
        assert bound.vertex >= 2.0 * exact  # r^60 = 0.55: (W_J + tail) / (1 - r^J) degrades, the l2 gain does not


def test_certificates_are_dissipation_inequalities_on_simulated_inputs(rng):
    for _ in range(6):
        n, q = int(rng.integers(1, 4)), int(rng.integers(1, 3))
        released = bool(rng.integers(0, 2))
        F = rng.standard_normal((n, n))
        F *= rng.uniform(0.3, 0.9) / max(abs(np.linalg.eigvals(F)))
        G, E = rng.standard_normal((n, q)), (rng.standard_normal((n, q)) if released else np.zeros((n, q)))
        As, Bs, Cs, Ds = scaled_system(F, G, E, 0.95, released)
        certs = l2_certificate(As, Bs, Cs, Ds)
        assert certs
        w = np.linspace(0, np.pi, 4096)
        peak = max(np.linalg.norm(Cs @ np.linalg.solve(np.exp(1j * t) * np.eye(n) - As, Bs) + Ds, 2) for t in w)
        for cert in certs:
            assert cert.gamma >= peak * (1 - 1e-12)  # an l2 gain is at least the H-infinity norm
            for _trial in range(20):
                xi = rng.standard_normal(n)
                U = rng.standard_normal((200, q)) * rng.random((200, 1)) ** 3
                start = float(xi @ cert.P @ xi)
                energy = 0.0
                for u in U:
                    z = Cs @ xi + Ds @ u
                    energy += float(z @ z)
                    xi = As @ xi + Bs @ u
                assert energy <= start + cert.gamma**2 * float(np.sum(U * U)) + 1e-9 * (1 + energy)


def test_the_step_zero_storage_counts_for_the_reduced_observer():
    """E != 0: a pair whose first output is at step 0 starts at xi(0) = -E u(0); its bound is at least every such pair."""
    rng = np.random.default_rng(21)
    dyn = _random_dynamics(rng, n=2, q=1, released=True, radius=0.5)
    g, alpha = 0.8, 0.76
    b = gain_bound(dyn.F[0], dyn.G[0], dyn.E[0], True, g, alpha)
    found = ascend_along(dyn, [0], g, alpha, rng=rng)
    assert found <= b.value * (1 + 1e-9)
    assert b.value != b.interior  # the first pair and the interior pairs are bounded apart


# --------------------------------------------------------------------------- onset


def test_the_onset_term_binds_and_covers_the_onset_pair():
    """With max_onset K0 the claim is g^-K0 times the all-interior bound; the pair search at onset K0 stays below it."""
    ex = example2()
    K0, g = 3, 0.8
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, T=ex.T, observer="reduced", g=g, c=1.0, m=ex.m,
                   alpha=0.6, noise="gaussian", delta=1e-6, max_onset=K0)
    priv = gain_privacy(d.system, d.network, d.K, d)
    agent = 0
    j = int(priv.idx[agent])
    b = gaussian_bound(priv.norms, j, g, Neighbouring(ex.m, 0.6))
    assert b.interior * g**-K0 > b.value  # the onset term binds
    claim = float(gaussian_sensitivity(priv.norms, np.array([j]), np.array([g]), Neighbouring(ex.m, 0.6, max_onset=K0))[0])
    assert claim == pytest.approx(b.interior * g**-K0, rel=1e-12)
    assert d.mu_i[agent] == pytest.approx(claim, rel=1e-12)
    found = search_gaussian_pair(d, agent, rng=0, onset=K0)
    assert found.mu <= claim * (1 + 1e-9)
    assert found.mu > g * claim  # one step short of K0 would be beaten by this pair


# --------------------------------------------------------------------------- switching


def _reduced_switching(graphs):
    ex = example2()
    system = dp.as_system(ex.A, ex.B, ex.C)
    obs = SimpleNamespace(observer="reduced", L=ex.L, coordinates=system.reduced(ex.T), K=ex.K)
    sw = as_switching_network(graphs)
    return ex, switching_privacy(system, sw.degree_table, ex.K, obs), sw


@pytest.mark.parametrize("graphs", ["matching/star", "star/path"])
def test_triangle_is_never_below_vertex_on_reduced_switching_sets(graphs):
    ex = example2()
    sets = {"matching/star": [ex.graph, nx.star_graph(9)], "star/path": [nx.star_graph(9), nx.path_graph(10)]}
    _, priv, sw = _reduced_switching(sets[graphs])
    for g in (0.9, 0.97):
        nb = Neighbouring(ex.m, 0.5)
        tri = gaussian_switching_mu(priv, np.ones(sw.N), np.full(sw.N, g), nb, bound="triangle")
        ver = gaussian_switching_mu(priv, np.ones(sw.N), np.full(sw.N, g), nb, bound="vertex")
        assert np.all(tri >= ver * (1 - 1e-12))
        for cl in priv.classes:
            if cl.fixed:
                continue
            sb = gaussian_switching_bound(cl, g, nb)
            assert sb.lower <= sb.value * (1 + 1e-12)  # a real pair along a real signal
            tb = gaussian_switching_bound(cl, g, nb, bound="triangle")
            assert tb.value >= sb.value * (1 - 1e-12) and tb.lower <= tb.value * (1 + 1e-12)
            assert tb.value >= sb.vertex * (1 - 1e-12)  # the triangle is the vertex search's one-input case
            assert tb.value == tb.vertex  # the triangle bound is not mixed with the l2 gain
            assert sb.value == min(sb.vertex, sb.value) and sb.interior <= sb.vertex_interior


@pytest.mark.parametrize("alpha", [0.5, 0.9])
def test_common_gain_bound_is_above_pairs_along_constant_and_alternating_signals(alpha):
    obs = SimpleNamespace(observer="full", L=0.5 * np.eye(2), coordinates=None)
    system = dp.as_system(A2, B2, np.eye(2))
    priv = switching_privacy(system, np.array([[1.0, 2.0], [2.0, 2.0]]), np.array([[0.1, 0.3]]), obs)
    cl = next(c for c in priv.classes if not c.fixed)
    g = 0.985
    gain = switching_gain_bound(cl.dyn.F, cl.dyn.G, cl.dyn.E[0], cl.dyn.released, g, alpha,
                                lyapunov=cl.P if cl.lift == 1 else None)
    assert gain is not None
    sb = gaussian_switching_bound(cl, g, Neighbouring(1.0, alpha))
    value = sb.value
    assert value <= gain.value * (1 + 1e-12) and value <= sb.vertex * (1 + 1e-12)
    found = 0.0
    for signal in ([0], [1], [0, 1], [0, 0, 1]):
        pair = ascend_along(cl.dyn, signal, g, alpha, rng=0)
        assert pair <= gain.value * (1 + 1e-9) and pair <= sb.vertex * (1 + 1e-9)
        found = max(found, pair)
    assert gain.value <= found * 1.02  # the common l2 gain meets a real pair here (0.1% at alpha 0.9)
    if alpha == 0.5:
        assert sb.vertex <= found * 1.02  # and so does the refined vertex bound alone at fast fade


def test_a_mixed_supply_is_a_dissipation_inequality_and_lowers_the_weight_with_two_outputs(rng):
    """With two outputs the supply S = t (I + rho (s s' - I)) has diagonal t below gamma^2; the inequality holds on inputs."""
    F = np.array([[0.6, 0.5, 0.0], [-0.5, 0.6, 0.2], [0.0, 0.1, 0.3]])
    G = np.array([[1.0, 0.8], [0.3, -0.9], [0.5, 0.5]])
    As, Bs, Cs, Ds = scaled_system(F, G, np.zeros((3, 2)), 0.95, False)
    certs = l2_certificate(As, Bs, Cs, Ds)
    assert min(c.weight for c in certs) < min(c.gamma for c in certs) ** 2
    for cert in certs:
        for _trial in range(20):
            xi = np.zeros(3)
            U = np.sign(rng.standard_normal((150, 2))) * rng.random((150, 1))  # both outputs at once
            energy = 0.0
            for u in U:
                z = Cs @ xi + Ds @ u
                energy += float(z @ z)
                xi = As @ xi + Bs @ u
            # u' S u <= weight ||u||_1^2 on the l1 ball
            assert energy <= cert.weight * float(np.sum(np.abs(U).sum(axis=1) ** 2)) * (1 + 1e-9)


@pytest.mark.parametrize("released", [False, True])
def test_response_norm_is_the_simulated_mu_of_the_pair(released):
    """``response_norm`` (the accountant's own pair pricing) against the difference recursion run here, to the last step."""
    from dpdesign.privacy.gaussian import response_norm

    rng = np.random.default_rng(31)
    dyn = _random_dynamics(rng, n=2, q=2, released=released, radius=0.6)
    dy = rng.standard_normal((7, 2)) * 0.5 ** np.arange(7)[:, None]
    padded = np.vstack([dy, np.zeros((1, 2))])  # _mu_of_pair sums steps 0..len-2
    assert response_norm(dyn, 0, dy, 0.8) == pytest.approx(_mu_of_pair(dyn, 0, padded, 0.8), rel=1e-12)


def test_a_pair_that_moves_nothing_costs_no_delta():
    """mu = 0: the two output distributions are equal, delta(eps) = 0 at every eps; mu = inf: delta = 1."""
    from dpdesign.privacy.gaussian import gaussian_delta

    assert gaussian_delta(0.0, 0.0) == 0.0 and gaussian_delta(2.0, 0.0) == 0.0
    assert np.array_equal(gaussian_delta(np.array([0.0, 1.0]), np.array([0.0, np.inf])), np.array([0.0, 1.0]))
