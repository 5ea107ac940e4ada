"""The vertex bound's branch and bound against enumeration of every vertex sequence, and its triangle cap at any alpha.

``W_J = max ||sum_{s<J} sigma_s a_{s,j_s}||_1`` over the (2q)^J vertex sequences, with ``a_s`` the
response delayed by s steps and scaled by r^s (the proposition in :mod:`dpdesign.privacy.vertex`).
The cases below are drawn so that the greedy start and its coordinate ascent miss the maximum: only
a correct bound on the free steps (``r^(d+1) W_(J-d-1)``) lets the search prune and still reach it.
"""

import itertools

import numpy as np
import pytest

from dpdesign.privacy import ExponentialSchedule, ImpulseNorms, Neighbouring, full_order_dynamics, tight_epsilon
from dpdesign.privacy.vertex import _branch_and_bound, _greedy_extend, _local_search, _shifted, vertex_bound


def enumerate_max(vecs):
    q = vecs[0].shape[0]
    best = 0.0
    for combo in itertools.product(range(2 * q), repeat=len(vecs)):
        S = sum((1.0 if c < q else -1.0) * vecs[s][c % q] for s, c in enumerate(combo))
        best = max(best, float(np.abs(S).sum()))
    return best


@pytest.mark.parametrize("seed", [0, 4, 24, 27])
def test_branch_and_bound_reaches_the_enumerated_maximum_where_the_greedy_start_misses_it(seed):
    q, n, H, J, r = 2, 2, 6, 5, 0.8
    base = np.random.default_rng(seed).normal(size=(q, H * n))
    vecs = [_shifted(base, s, n, r) for s in range(J)]
    W = np.array([0.0] + [enumerate_max(vecs[:k]) for k in range(1, J + 1)])  # exact: a valid bound on k free steps
    start = _greedy_extend(vecs, np.zeros(0, int), np.zeros(0))
    assert _local_search(vecs, *start)[2] < W[J] * (1 - 1e-6)  # the case needs the search
    upper, lower, outs, signs, _, exact = _branch_and_bound(vecs, W, r, start, 60_000)
    assert exact and upper == lower == pytest.approx(W[J], rel=1e-12)
    assert float(np.abs(sum(signs[s] * vecs[s][outs[s]] for s in range(J))).sum()) == pytest.approx(W[J], rel=1e-12)


@pytest.mark.parametrize("alpha", [0.3, 0.8])
def test_vertex_bound_is_capped_by_the_triangle_bound_of_its_own_alpha(alpha):
    """Example 1's dynamics at an envelope decay other than 0.5: the reported triangle bound is the triangle accountant's,
    and the real pair behind ``lower`` stays below the value, which stays below that triangle bound."""
    from dpdesign.examples import example1

    ex = example1()
    norms = ImpulseNorms(full_order_dynamics(ex.A, ex.B, ex.C, ex.K, ex.L, [3.0]))
    g = 0.9
    nb = Neighbouring(ex.m, alpha)
    vb = vertex_bound(norms, 0, g, nb)
    tri = float(tight_epsilon(norms, [0], ExponentialSchedule(np.ones(1), np.array([g])), nb, bound="triangle")[0])
    assert vb.triangle == pytest.approx(tri, rel=1e-12)
    assert vb.lower <= vb.value <= vb.triangle * (1 + 1e-12)
