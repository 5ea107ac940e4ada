"""verify on Gaussian designs: the pair search in the l2 geometry, the Gaussian likelihood-ratio audit, the report.

The references are independent of dpdesign.analysis: mu of a pair by a plain loop of the
protocol's observer (two hypotheses differ by one copy run on dy with silent neighbours),
brute force over every vertex sequence of a short horizon, and the closed-form privacy-loss
distribution N(+-mu^2/2, mu^2) of a Gaussian mechanism.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools

import networkx as nx
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats

import dpdesign as dp
from dpdesign.analysis.audit import _bound, audit, clopper_pearson
from dpdesign.analysis.pairs import (
    agent_classes, exact_gaussian_pair, exact_worst_pair, pair_loss, pair_sensitivity, search_gaussian_pair, search_worst_pair,
)
from dpdesign.analysis.simulation.api import simulate
from dpdesign.privacy.mechanism import Laplace
from dpdesign.analysis.verification.checks import privacy_check
from dpdesign.bench import random_case
from dpdesign.core.errors import DpdesignInputError
from dpdesign.examples import example1, example2
from dpdesign.model.protocol import control, estimate, observer_step, protocol_matrices
from dpdesign.model.switching import as_switching_network
from dpdesign.privacy.gaussian import gaussian_delta, gaussian_epsilon

DELTA = 1e-6
CASES = ["example1", "example2", "random", "digraph"]


def _digraph() -> nx.DiGraph:
    G = nx.DiGraph()
    G.add_edges_from([(j, (j + 1) % 6) for j in range(6)] + [(0, 3), (2, 5), (4, 1)])
    return G


@functools.cache
def gaussian_design(case: str, seed: int = 7):
    """Example 1 (full observer), Example 2 (reduced), a random plant and graph, a digraph: Gaussian noise at DELTA."""
    if case in ("example1", "example2"):
        ex = example1() if case == "example1" else example2()
        return dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha,
                          observer=ex.observer, T=ex.T, noise="gaussian", delta=DELTA)
    if case == "onset":
        ex = example1()
        return dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha,
                          noise="gaussian", delta=DELTA, max_onset=5)
    if case == "digraph":
        ex = example1()
        return dp.analyze(ex.A, ex.B, ex.C, _digraph(), K=ex.K, L=ex.L, g=ex.g[:6], c=ex.c[:6], m=ex.m, alpha=ex.alpha,
                          noise="gaussian", delta=DELTA)
    A, B, C, G = random_case(np.random.default_rng(seed), n_range=(2, 3), agents_range=(5, 8))
    return dp.design_gains(A, B, C, G, 2.0, noise="gaussian", delta=DELTA, m=1.0, alpha=0.5)


def _protocol_mu(design, agent: int, dy: np.ndarray, degrees, steps: int) -> np.ndarray:
    """mu of pairs dy (R, H, q) over ``steps`` steps: the protocol's observer on y and on y + dy, same broadcasts.

    The broadcasts agent i hears are the same under both, so its two controls differ by
    ``K (-d (xhat_y - xhat_y'))``: one copy of the observer run on dy with that control is the difference.
    """
    P = protocol_matrices(design)
    g, c = float(design.g[agent]), float(design.c[agent])
    R, H, q = dy.shape
    full = np.zeros((R, steps + 1, q))
    full[:, : min(H, steps + 1)] = dy[:, : steps + 1]
    x = np.zeros((R, P.p))
    total = np.zeros(R)
    for k in range(steps):
        beta = estimate(P, x, full[:, k])
        total += (beta * beta).sum(axis=1) / (c * g**k) ** 2
        d = float(degrees[k % len(degrees)])
        x = observer_step(P, x, full[:, k], full[:, k + 1], control(P, -d * beta))
    return np.sqrt(total)


def _all_vertex_pairs(design, H: int, onset: int = 0) -> np.ndarray:
    """Every vertex sequence dy(k0 + s) = +-m alpha^s e_j, s < H (both signs of the first step: nothing assumed)."""
    q = design.system.q
    rows = []
    for outs in itertools.product(range(q), repeat=H):
        for signs in itertools.product((1.0, -1.0), repeat=H):
            dy = np.zeros((onset + H, q))
            dy[onset + np.arange(H), outs] = np.array(signs) * design.m * design.alpha ** np.arange(H)
            rows.append(dy)
    return np.array(rows)


def _long_enough(design, agent: int) -> int:
    """Steps after which the scaled response is below 1e-13 of its start (the pair's mu has converged)."""
    return 3000 if float(design.g[agent]) > 0.97 else 1200


# --------------------------------------------------------------------------- the pair search


@pytest.mark.parametrize("case", CASES)
def test_search_never_beats_the_claim_and_reaches_the_sound_mu(case):
    """(b) every found pair has delta(eps_i; mu_pair) <= delta and mu_pair <= mu_i; found/sound >= 0.9 per class."""
    d = gaussian_design(case)
    ratios = []
    for cl in agent_classes(d):
        rep = cl[0]
        found = search_worst_pair(d, rep, rng=0, candidates=16)  # routes to the Gaussian search
        assert found.mu == pytest.approx(float(_protocol_mu(d, rep, found.dy[None], [d.network.degrees[rep]],
                                                            _long_enough(d, rep))[0]), rel=1e-8)
        assert found.loss == pytest.approx(gaussian_epsilon(DELTA, found.mu), rel=1e-12)
        assert gaussian_delta(float(d.epsilon_i[rep]), found.mu) <= DELTA * (1 + 1e-9)
        assert found.mu <= d.mu_i[rep] * (1 + 1e-9)
        ratios.append(found.mu / d.mu_i[rep])
    assert np.median(ratios) >= 0.9 and min(ratios) >= 0.9


@pytest.mark.parametrize("case, H", [("example1", 8), ("example2", 8), ("random", 5), ("digraph", 7), ("onset", 7)])
def test_search_reaches_the_brute_force_worst_pair_on_a_short_horizon(case, H):
    """(c) brute force over every vertex sequence of H steps (mu by the plain protocol loop) against the search and the enumeration."""
    d = gaussian_design(case)
    agent = int(np.argmax(d.epsilon_i))
    steps = _long_enough(d, agent)
    k0 = int(d.max_onset or 0)  # the search starts dy at the worst onset (a later one is g^-k0 larger)
    pairs = _all_vertex_pairs(d, H, k0)
    brute = float(np.max(_protocol_mu(d, agent, pairs, [d.network.degrees[agent]], steps)))
    found = search_gaussian_pair(d, agent, rng=1, horizon=H, candidates=8)
    assert found.mu == pytest.approx(brute, rel=1e-8)
    exact = exact_gaussian_pair(d, agent, H)
    assert exact.lower == pytest.approx(brute, rel=1e-8)
    # the enumeration's upper end bounds every pair: the full search's, and interior points of the l1 balls
    assert search_gaussian_pair(d, agent, rng=1).mu <= exact.upper
    gen = np.random.default_rng(0)
    raw = gen.standard_normal((200, H, d.system.q))
    raw *= (gen.random((200, H, 1)) / np.abs(raw).sum(axis=2, keepdims=True)) * d.m * d.alpha ** np.arange(H)[None, :, None]
    raw = np.concatenate([np.zeros((200, k0, d.system.q)), raw], axis=1)
    assert np.max(_protocol_mu(d, agent, raw, [d.network.degrees[agent]], steps)) <= brute * (1 + 1e-9)


@functools.cache
def _found(case: str, agent: int) -> float:
    return search_gaussian_pair(gaussian_design(case), agent, rng=0).mu


@given(case=st.sampled_from(["example1", "example2", "digraph"]), agent=st.integers(0, 5),
       signs=st.lists(st.sampled_from([-1.0, 1.0]), min_size=1, max_size=40),
       scale=st.floats(0.0, 1.0))
def test_no_drawn_pair_beats_the_search_or_the_claim(case, agent, signs, scale):
    """Any pair dy(s) = scale s_k m alpha^s e_0 (a vertex at scale 1, interior below) has mu <= found <= mu_i."""
    d = gaussian_design(case)
    H = len(signs)
    dy = np.zeros((H, d.system.q))
    dy[:, 0] = scale * np.array(signs) * d.m * d.alpha ** np.arange(H)
    mu = pair_sensitivity(d, agent, dy)
    assert mu <= _found(case, agent) * (1 + 1e-9) <= d.mu_i[agent] * (1 + 1e-9) ** 2


def test_gaussian_search_along_a_degree_sequence_reaches_brute_force():
    """The switching code path: the search and the enumeration along a periodic degree sequence (time-varying d(k))."""
    d = gaussian_design("example1")
    degrees = [3.0, 1.0, 2.0]
    H = 7
    pairs = _all_vertex_pairs(d, H)
    brute = float(np.max(_protocol_mu(d, 0, pairs, degrees, 1500)))
    found = search_gaussian_pair(d, 0, rng=0, horizon=H, degrees=degrees, candidates=8)
    assert found.mu == pytest.approx(brute, rel=1e-8)
    assert exact_gaussian_pair(d, 0, H, degrees=degrees).lower == pytest.approx(brute, rel=1e-8)
    assert pair_sensitivity(d, 0, found.dy, degrees=degrees) == pytest.approx(found.mu, rel=1e-12)


def test_pair_loss_of_a_gaussian_design_is_the_pairs_epsilon_at_delta():
    d = gaussian_design("example1")
    dy = np.array([[0.5], [-0.25], [0.125]])
    mu = float(_protocol_mu(d, 2, dy[None], [3.0], 1500)[0])
    assert pair_sensitivity(d, 2, dy) == pytest.approx(mu, rel=1e-9)
    assert pair_loss(d, 2, dy) == pytest.approx(gaussian_epsilon(DELTA, mu), rel=1e-9)


def test_the_laplace_milp_refuses_a_gaussian_design():
    with pytest.raises(DpdesignInputError, match="exact_gaussian_pair"):
        exact_worst_pair(gaussian_design("example1"), 0, steps=4)


def test_the_enumeration_refuses_too_many_sequences():
    with pytest.raises(DpdesignInputError, match="steps"):
        exact_gaussian_pair(gaussian_design("example1"), 0, 40)


# --------------------------------------------------------------------------- broken designs are caught


def _check(design, classes: int | None = None):
    """verify's privacy check without the audit, on the ``classes`` classes of largest claim (None: all)."""
    return privacy_check(design, np.random.default_rng(0), classes, 0, {})


@pytest.mark.parametrize("broken", ["noise", "claim"])
def test_a_claim_for_a_too_small_mu_is_caught_by_the_pair_search(broken):
    """(e) the record's noise halved (the true mu doubles), or mu_i and epsilon_i claimed 20% too small."""
    d = gaussian_design("example1")
    assert _check(d, 3).holds and _check(d, 3).sound_holds
    if broken == "noise":
        bad = dataclasses.replace(d, c=d.c / 2.0)
    else:
        mu = d.mu_i * 0.8
        eps = gaussian_epsilon(DELTA, mu)
        bad = dataclasses.replace(d, mu_i=mu, epsilon_i=eps, epsilon_i_tight=eps)
    p = _check(bad, 3)
    assert not p.holds and not p.sound_holds
    row = next(t for t in p.tightness if p.closest_agent in t.agents)
    assert row.found_mu > row.sound_mu and gaussian_delta(row.claimed_epsilon, row.found_mu) > DELTA


# --------------------------------------------------------------------------- the audit


@pytest.mark.parametrize("mode", ["network", "conditioned"])
def test_gaussian_llr_has_the_exact_privacy_loss_distribution(mode):
    """(d) the audit's LLR samples: mean +mu^2/2 under y, -mu^2/2 under y', variance mu^2, mu by the plain loop."""
    d = gaussian_design("example1")
    agent = 4
    dy = search_gaussian_pair(d, agent, rng=0).dy[:4]
    r = audit(d, agent=agent, dy=dy, trials=6000, rng=3, mode=mode)
    mu = float(_protocol_mu(d, agent, dy[None], [3.0], r.steps)[0])
    assert r.mu == pytest.approx(mu, rel=1e-9)
    n = r.trials
    for sample, mean in ((r.llr[0], mu * mu / 2), (r.llr[1], -mu * mu / 2)):
        assert abs(sample.mean() - mean) <= 4.5 * mu / np.sqrt(n)
        assert abs(sample.var(ddof=1) - mu * mu) <= 4.5 * mu * mu * np.sqrt(2.0 / (n - 1))
    assert r.noise == "gaussian" and r.delta == DELTA
    assert 0.0 <= r.lower <= d.epsilon_i[agent]
    assert r.pair_loss == pytest.approx(pair_loss(d, agent, dy), rel=1e-12)


def test_the_sniper_selection_of_a_gaussian_audit_stays_below_the_claim():
    d = gaussian_design("example2")
    r = audit(d, trials=4000, rng=2, mode="conditioned", select="half")
    assert r.noise == "gaussian" and 0.0 <= r.lower <= d.epsilon_i[r.agent]
    assert r.counts[2] == 2000


def test_the_audit_bound_subtracts_delta():
    """The (epsilon, delta) bound log((p1_lcb - delta) / p2_ucb), and no bound when p1_lcb <= delta."""
    n, conf = 1000, 0.95
    a = np.r_[np.ones(300), np.zeros(n - 300)]
    b = np.r_[np.ones(50), np.zeros(n - 50)]
    level = 1 - (1 - conf) / 2
    lo, _ = clopper_pearson(np.array(300), n, level)
    _, hi = clopper_pearson(np.array(50), n, level)
    for delta in (0.0, 0.05):
        lower, counts = _bound(a, b, 0.5, 1, conf, delta)
        assert counts == (300, 50, n)
        assert lower == pytest.approx(np.log((lo - delta) / hi), rel=1e-12)
    assert _bound(a, b, 0.5, 1, conf, float(lo))[0] == 0.0


@pytest.mark.parametrize("noise", ["gaussian", "laplace"])
def test_the_audit_replays_the_attacked_agents_own_degree(noise):
    """On an irregular graph the replayed estimates of an agent whose degree differs from agent 0's equal the simulator's."""
    d = gaussian_design("digraph")
    if noise == "laplace":
        d = dataclasses.replace(d, mechanism=Laplace(), mu_i=None)
    assert len(set(np.asarray(d.network.degrees).tolist())) > 1
    agent = int(np.argmax(np.asarray(d.network.degrees) != d.network.degrees[0]))
    r = audit(d, agent=agent, dy=np.array([[0.5], [0.25]]), trials=400, rng=0, mode="network")
    assert r.replay_error <= 1e-9


def test_a_much_too_small_noise_is_caught_by_the_audit():
    """The record's noise divided by 10 (the true mu is 10 x the claimed): the audit's lower bound exceeds the claim."""
    d = gaussian_design("example1")
    bad = dataclasses.replace(d, c=d.c / 10.0)
    agent = int(np.argmax(bad.epsilon_i))
    r = audit(bad, agent=agent, trials=8000, rng=0, mode="conditioned")
    assert r.lower > bad.epsilon_i[agent]


# --------------------------------------------------------------------------- verify and its report


@pytest.mark.parametrize("case", CASES)
def test_verify_holds_and_reports_epsilon_at_delta(case):
    """(a) verify holds; the report's privacy section speaks of (epsilon, delta) at the design's delta."""
    d = gaussian_design(case)
    r = dp.verify(d, trials=20, steps=60, rng=0, audit_trials=2000)
    p = r.privacy
    assert r.privacy.holds and p.sound_holds and p.noise == "gaussian" and p.delta == DELTA
    assert p.worst_loss == pytest.approx(max(t.worst_found for t in p.tightness), rel=1e-12)
    assert p.worst_mu == pytest.approx(max(t.found_mu for t in p.tightness), rel=1e-12)
    for t in p.tightness:
        assert t.worst_found == pytest.approx(gaussian_epsilon(DELTA, t.found_mu), rel=1e-12)
        assert t.sound_mu == pytest.approx(d.mu_i[t.agents[0]], rel=1e-12) and t.mu_ratio <= 1 + 1e-9
    assert p.audit.noise == "gaussian" and p.audit.lower <= d.epsilon_i[p.audit.agent]
    text = r.report()
    assert f"Gaussian mechanism, (epsilon, delta)-DP at delta = {DELTA:g}" in text
    assert f"lower bound {p.audit.lower:.4g} on epsilon at delta = {DELTA:g}" in text
    assert "found mu" in text and "found/snd" in text
    assert r.to_dict()["privacy"]["noise"] == "gaussian"
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dpdesign.plots import plot_tightness

    ax = plot_tightness(r)  # the figure names delta and ranks by mu
    assert ax.get_ylabel() == f"epsilon at delta = {DELTA:g} (privacy loss)"
    ratio = np.median([t.found_mu / d.mu_i[t.agents[0]] for t in p.tightness])
    assert f"median found/sound mu {ratio:.4g}" in ax.get_title()
    plt.close(ax.figure)


def test_laplace_reports_are_unchanged_by_the_gaussian_route():
    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    r = dp.verify(d, trials=20, steps=60, rng=0, audit_trials=2000)
    p = r.privacy
    assert p.noise == "laplace" and p.delta is None and np.isnan(p.worst_mu)
    assert all(np.isnan(t.found_mu) for t in p.tightness)
    assert p.audit.noise == "laplace" and p.audit.delta == 0.0
    text = r.report()
    assert f"largest loss found {p.worst_loss:.5g}" in text and "Gaussian" not in text


def _switching(design):
    """The design on two 10-agent graphs switching (the Petersen graph and a 3-regular circulant)."""
    sw = as_switching_network([nx.petersen_graph(), nx.circulant_graph(10, [1, 5])])
    return dataclasses.replace(design, network=sw)


def test_the_switching_check_of_a_gaussian_design_searches_mu_along_the_signals():
    """The switching path of a Gaussian design (a record whose claim is inflated 3x, so it is sound for any signal)."""
    d = gaussian_design("example1")
    mu = 3.0 * d.mu_i
    eps = gaussian_epsilon(DELTA, mu)
    dsw = _switching(dataclasses.replace(d, mu_i=mu, epsilon_i=eps, epsilon_i_tight=eps))
    p = _check(dsw, 2)
    assert p.holds and p.noise == "gaussian" and p.sequences > 2 and len(p.tightness) == 2
    for t in p.tightness:
        rep = t.agents[0]
        held = search_worst_pair(dsw, rep, rng=0, candidates=8, sequence=[0])
        assert t.found_mu >= held.mu * (1 - 1e-6)  # the signals tried include graph 0 held
        assert t.worst_found == pytest.approx(gaussian_epsilon(DELTA, t.found_mu), rel=1e-12)


def test_the_switching_check_of_a_laplace_design_is_unchanged():
    ex = example1()
    d = _switching(dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha))
    p = _check(d, 2)
    assert p.noise == "laplace" and all(np.isnan(t.found_mu) for t in p.tightness)
    for t in p.tightness:
        assert t.worst_found <= t.sound_epsilon * (1 + 1e-9)


# --------------------------------------------------------------------------- slow Monte Carlo


@pytest.mark.slow
def test_default_gaussian_audit_matches_the_normal_privacy_loss_and_stays_below_the_claim():
    d = gaussian_design("example1")
    r = audit(d, rng=5)
    mu = r.mu
    for sample, mean in ((r.llr[0], mu * mu / 2), (r.llr[1], -mu * mu / 2)):
        assert stats.kstest(sample, "norm", args=(mean, mu)).pvalue > 1e-3
    assert 0.0 < r.lower <= d.epsilon_i[r.agent]


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 2, 4, 5])
def test_search_on_random_gaussian_classes(seed):
    d = gaussian_design("random", seed)
    for cl in agent_classes(d):
        found = search_worst_pair(d, cl[0], rng=seed)
        assert gaussian_delta(float(d.epsilon_i[cl[0]]), found.mu) <= DELTA * (1 + 1e-9)
        assert 0.9 <= found.mu / d.mu_i[cl[0]] <= 1 + 1e-9


@pytest.mark.slow
def test_gaussian_accuracy_matches_a_long_noise_only_run():
    """The accuracy formula for Gaussian noise (variance sigma^2 = 2 (sigma / sqrt 2)^2) against 3200 noise-only runs.

    The deviation at k >= 15 is dominated by the offset on A's unstable mode, so the checkpoints
    are almost perfectly correlated (one draw of 50 runs can sit 3 standard errors low at all of them).
    """
    d = gaussian_design("example1")
    exact = dp.accuracy(d, steps=60)
    N, n = d.network.N, d.system.n
    sim = simulate(d, steps=60, trials=3200, rng=11, x0=np.zeros((N, n)), record="all")
    avg = np.einsum("i,kitd->ktd", np.asarray(exact.weights, float), sim.x)
    sq = np.sum(avg**2, axis=-1)
    for k in (1, 5, 15, 60):
        se = sq[k].std(ddof=1) / np.sqrt(sq.shape[1])
        assert abs(sq[k].mean() - exact.agreement_msd[k]) <= 4 * se
