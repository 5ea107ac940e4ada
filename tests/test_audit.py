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
    assert r.seconds < 60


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
