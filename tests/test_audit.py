"""The black-box audit: valid (never above a sound epsilon), and with power."""

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.analysis.audit import audit, clopper_pearson
from dpdesign.examples import example1
from dpdesign.analysis.pairs import search_worst_pair


def test_clopper_pearson_closed_forms():
    """k = 0: upper = 1 - a^(1/n); k = n: lower = a^(1/n) (one-sided, level 1 - a)."""
    n, a = 50, 0.025
    lo, hi = clopper_pearson(np.array([0, n]), n, 1 - a)
    assert hi[0] == pytest.approx(1 - a ** (1 / n)) and lo[1] == pytest.approx(a ** (1 / n))
    assert lo[0] == 0.0 and hi[1] == 1.0
    # coverage by simulation at p = 0.3
    k = np.random.default_rng(0).binomial(n, 0.3, 4000)
    lo, hi = clopper_pearson(k, n, 0.95)
    assert np.mean(lo <= 0.3) >= 0.94 and np.mean(hi >= 0.3) >= 0.94


def test_detects_false_reduced_order_claim():
    """The paper's reduced-order formula drops the Lbar terms: it claims 4.375 where a pair loses 10.0."""
    A = np.array([[0.3, 0.1], [0.8, 1.05]])
    B, C = np.array([[0.0], [1.0]]), np.array([[0.0, 1.0]])
    d = dp.analyze(A, B, C, nx.petersen_graph(), K=[[0.3082, 0.3276]], L=[[1.0]], T=np.eye(2), g=0.7, c=1.0,
                   observer="reduced", accountant="paper")
    assert d.epsilon_i[0] == pytest.approx(4.375)
    r = audit(d, rng=0)  # default sample size
    assert r.lower > d.epsilon_i[0]
    assert r.lower <= r.pair_loss <= d.epsilon_i_tight[0] * (1 + 1e-9)
    assert r.replay_error < 1e-9  # the replayed observer is the simulator's


def test_half_split_selection_is_also_valid_and_detects():
    """select="half" (DP-Sniper's split of the simulated samples); Lbar = 1.5: claim 4.375, a pair loses 15.8."""
    A = np.array([[0.3, 0.1], [0.8, 1.05]])
    B, C = np.array([[0.0], [1.0]]), np.array([[0.0, 1.0]])
    d = dp.analyze(A, B, C, nx.petersen_graph(), K=[[0.3082, 0.3276]], L=[[1.5]], T=np.eye(2), g=0.7, c=1.0,
                   observer="reduced", accountant="paper")
    r = audit(d, trials=10000, rng=1, select="half")
    assert d.epsilon_i[0] < r.lower <= d.epsilon_i_tight[0]
    assert r.counts[2] == 5000


def test_example1_reaches_half_the_worst_pair():
    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    worst = search_worst_pair(d, 3, rng=0).loss
    r = audit(d, agent=3, rng=0)
    assert 0.5 * worst <= r.lower <= d.epsilon_i_tight[3]


@pytest.mark.parametrize("seed", range(3))
def test_never_above_sound_epsilon(seed):
    """Random sound designs (small systems, paths and cycles): the bound stays below epsilon_i_tight."""
    rng = np.random.default_rng([7, seed])
    n = 2
    A = rng.uniform(-1, 1, (n, n))
    B, C = rng.uniform(-1, 1, (n, 1)), rng.uniform(-1, 1, (1, n))
    G = nx.cycle_graph(4) if seed % 2 else nx.path_graph(4)
    try:
        d = dp.design_gains(A, B, C, G, float(rng.uniform(1, 4)), c=float(rng.uniform(0.5, 2)))
    except dp.DpdesignError:
        pytest.skip("no design for this draw")
    r = audit(d, trials=2000, rng=seed)
    assert 0.0 <= r.lower <= d.epsilon_i_tight[r.agent] * (1 + 1e-9)


@pytest.mark.parametrize("kwargs, match", [
    ({"trials": 10}, "trials"),
    ({"trials": 2.5}, "trials"),
    ({"agent": 99}, "agent"),
    ({"confidence": 1.5}, "confidence"),
    ({"steps": 10**7}, "steps"),
    ({"dy": np.zeros((3, 4))}, "dy"),
    ({"rng": "garbage"}, "rng"),
    ({"select": "all"}, "select"),
])
def test_door_checks(kwargs, match):
    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    with pytest.raises(dp.DpdesignInputError, match=match):
        audit(d, **kwargs)
    with pytest.raises(dp.DpdesignInputError, match="design"):
        audit({})


def test_conditioned_replay_gives_the_whole_network_statistic():
    """The audit statistic from agent i replayed alone (one fixed history) has the whole-network one's distribution.

    Both are samples of LLR = sum_k (|theta - xhat_y'| - |theta - xhat_y|) / b under y and
    under y'; the whole-network samples come from 4000 independent simulations of the
    10-agent network, the conditioned ones from one history.  Means within 5 standard
    errors of their difference and a two-sample Kolmogorov-Smirnov test at 1e-4.
    """
    from scipy import stats

    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    dy = search_worst_pair(d, 3, rng=0).dy[:3]
    net = audit(d, agent=3, dy=dy, trials=4000, rng=1, mode="network")
    alone = audit(d, agent=3, dy=dy, trials=4000, rng=2, mode="conditioned")
    assert "whole network" in net.conditioning and "fixed history" in alone.conditioning
    assert net.replay_error < 1e-9 and alone.replay_error < 1e-9
    for u, v in zip(net.llr, alone.llr):
        se = np.sqrt(u.var() / u.size + v.var() / v.size)
        assert abs(u.mean() - v.mean()) <= 5 * se
        assert stats.ks_2samp(u, v).pvalue > 1e-4
    # the model's exact mean: E LLR under y = sum (E|eta - w| - E|eta|) = sum (w + e^-w - 1) over the per-coordinate shifts w
    from dpdesign.analysis.audit import _terms_per_coordinate

    w = _terms_per_coordinate(d, 3, dy, alone.steps)
    se = alone.llr[0].std() / np.sqrt(alone.llr[0].size)
    assert abs(alone.llr[0].mean() - np.sum(w + np.exp(-w) - 1)) <= 5 * se


def test_large_network_audit_cost_does_not_grow_with_n():
    """mode="auto" conditions above NETWORK_AGENTS: a 3000-agent audit replays one agent against a fixed history.

    Its time (seconds, independent of N) is measured in benchmarks/bench_verify_scale.py, not asserted here.
    """
    from dpdesign.analysis.audit import NETWORK_AGENTS

    A, B, C = np.array([[1.2, 0.0], [0.0, 0.5]]), np.eye(2), np.array([[1.0, 0.0]])
    d = dp.design_gains(A, B, C, nx.random_regular_graph(6, 3000, seed=0), 5.0, c=1.0, m=1.0, alpha=0.5)
    assert d.network.N > NETWORK_AGENTS
    r = audit(d, rng=0)
    assert "fixed history" in r.conditioning and r.replay_error < 1e-9
    assert 0 <= r.lower <= d.epsilon_i_tight[r.agent] * (1 + 1e-9)
