"""The Gaussian accountant on switching graphs: the sensitivity mu of the broadcasts for every switching signal.

Setting.  Gaussian noise of standard deviation ``sigma_i(k) = c_i g_i^k`` on every component of
agent i's broadcast and every received broadcast fixed: the whole broadcast sequence is one
Gaussian mechanism (:mod:`dpdesign.privacy.gaussian`) of sensitivity

    ``mu^2 = sum_k ||beta(k)||_2^2 / sigma_i(k)^2``,

where on a switching network the estimate difference beta follows the dynamics of agent i's
in-degree at each step.  At m = c = 1, scaled by ``g^-k`` (``dy(k) = alpha^k v(k)``,
``||v(k)||_1 <= 1``, ``r = alpha / g``), as in :mod:`dpdesign.privacy.switching`:

    ``z(k) = w(k) + r^k E v(k)``,  ``w(k+1) = Ft_sigma(k) z(k) + r^k Gt_sigma(k) v(k)``,  ``w(0) = 0``,

``Ft_d = F(d) / g``, ``Gt_d = G(d) / g``, and ``mu^2 = sum_k ||z(k)||_2^2 + [released] sum_k
r^(2k) ||v(k)||_2^2`` (the reduced observer releases its measured output).  The claim is the
sup over signals sigma and adjacent pairs v: the adversary may know (or pick) the signal.

**Quadratic supersolution.**  Take the common Lyapunov norm ``|y|_*`` of the agent's class
(:class:`~dpdesign.privacy.switching_rates.SwitchingClass`: ``|Ft_d y|_* <= rt |y|_*`` for every
d, ``rt = rate_lyapunov / g < 1``, and ``|y|_P <= |y|_*``) and ``c2^2 = max_{|x|_P <= 1} ||x||_2^2
= 1 / lambda_min(P)``.  Then

    ``Ubar(y) = c2^2 |y|_*^2 / (1 - rt^2)``

bounds the free squared sum ``sum_t ||Phi(t) y||_2^2`` along every signal and satisfies
``||y||_2^2 + Ubar(Ft_d y) <= Ubar(y)`` for every d.  So does a quadratic ``Ubar(y) = y' Q y``
with ``Q = kappa S``, ``kappa (S - Ft_d' S Ft_d) >= I`` for every d (S from Stein equations of the
degrees' matrices, :func:`_quadratic_tail`); it is used instead when it is smaller on the
states the inputs reach (the Lyapunov one is loose when g is close to the rate and P is
ill-conditioned: on random 2-state systems the adversary below reached as little as 0.31 of
the bound with it, and at least 0.86 with the choice).  The choice is made per (class, g)
before the search, so U is one function in the proof below.  The operator ``T[U](y) = ||y||_2^2 +
max_d U(Ft_d y)`` is monotone, so ``U = T^j[Ubar]`` is again an upper bound of the free
squared sum, and it is a maximum of positive semidefinite quadratic forms (over the
continuations and the products in ``|.|_*``).

**Proposition (soundness under arbitrary switching).**  Let ``What_k`` be the maximum over
degree choices ``sigma(0..k-1)`` and vertex inputs ``v(s) = +-e_j`` (s < k) of
``sqrt(Lambda_k + U(w(k)))``, ``Lambda_k = sum_{t<k} (||z(t)||_2^2 + [released] r^(2t))``, for an
all-interior problem (``z(0) = E v(0)``), and ``What_k^first`` the same with ``z(0) = 0`` (the
first output enters through G only).  Then for every k >= 1 the worst all-interior pair has
``mu* <= What_k / (1 - r^k)`` and every adjacent pair, along every signal,

    ``mu <= What_k^first + r^k mu*``.

*Proof.*  Fix sigma.  The map from v to the whole response ``Z = (z(k), [released] r^k v(k))_k``
is linear and mu is its l2 norm, so by the triangle inequality (in the norm, not in mu^2)
``mu(v) <= mu(v_head) + mu(v_rest)`` with ``v_head`` the first k inputs.  (i) The response of
``v_head`` is ``z(0..k-1)`` (and its released part) followed by the free response of ``w(k)``
along ``sigma(k..)``, whose squared norm is at most ``U(w(k))``.  For fixed sigma(0..k-1),
``sqrt(Lambda_k + U(w(k)))`` is a maximum of Euclidean norms of linear maps of
``(v(0..k-1))``, a convex function on a product of l1 balls: it is largest at a vertex, so at
most ``What_k`` (``What_k^first`` for a pair starting at step 0).  (ii) The inputs
``v(k + u)`` enter at absolute steps ``k + u`` along ``sigma(k + .)``, and ``g^-(k+t)
alpha^(k+u) = r^k g^-t alpha^u``: their response is ``r^k`` times the response of the
all-interior pair ``v(k + .)`` along the shifted signal.  The set of signals is shift
invariant, so its norm is at most ``r^k mu*``.  Applied to an all-interior pair this gives
``mu* <= What_k + r^k mu*`` with ``mu*`` finite (``g > rate_lyapunov``, ``g > alpha``).  QED.

**Overlap refinement.**  The triangle step adds the whole norm of the head's response to
that of the rest, but the rest's response lives on steps >= k, where the head's is only its
free response from ``w(k)``, of norm at most ``A_k = sqrt(Lambda_after + U(w))`` (``Lambda_after``
the free steps the search enumerates after the inputs).  So along every signal an
all-interior pair has ``mu^2 <= Lambda_k + (A_k + r^k mu*)^2`` with ``Lambda_k`` its head's
response before step k, and

    ``mu* <= V_k(mu*)``,  ``V_k(x) = max over vertex heads of sqrt(Lambda_k + (A_k + r^k x)^2)``

(``sqrt(Lambda_k + (A_k + c)^2)`` is the Euclidean norm of two nonnegative convex functions of
the head's inputs, so it is convex in them and largest at a vertex).  ``V_k`` is increasing
and convex in x with slope at most ``r^k < 1``, so the x with ``x <= V_k(x)`` form an interval
``[0, xhat]`` that holds mu*: any x with ``V_k(x) <= x`` is at least mu*, and then so is
``V_k(x)``.  :func:`_refine` starts from the triangle bound (itself at least mu*), iterates
``x <- V_k(x)`` and tries Aitken's estimate of the limit.  A node at depth t < k bounds
``V_k`` by ``sqrt(Lambda_t + (sqrt(U(w(t))) + r^t What_(k-t) + r^k x)^2)`` (its response before
t is exact; from t on it is the free response of w(t) plus that of the inputs t..k-1); with
x = 0 this is also the pruning bound of the What_k searches.  A first-step pair (released
output) is bounded the same way, ``mu <= V_k^first(mu*)``.  The refinement matters where
``r = alpha / g`` is near 1: at alpha = 0.9, g = 0.95 on the double integrator of the tests it
lowers the bound from 7.40 to 4.94 (a real pair found: 3.29); at alpha = 0.5 it meets the best
real pair (0.8817520 against 0.8817520 found).

**Common l2 gain.**  The storage-function bound of :mod:`dpdesign.privacy.gaussian_gain` holds
along every signal when one storage function serves every degree (``M_d(P, gamma) <= 0`` for
each d, verified; its lemma is then applied step by step whatever degree acts), with the head
``Omega_J`` maximised over degree sequences too (enumerated):
``mu^2 <= Omega_J^2 + gamma^2 r^(2J) / (1 - r^2)`` (:func:`~dpdesign.privacy.gaussian_gain.switching_gain_bound`).
It does not degrade as r -> 1; the vertex bound (with its refinement) and it are both sound and
the least is returned (the triangle bound keeps its one-input form, so it is never below).
On the double integrator of the path/cycle(4) tests it lowers the ends' mu at alpha = 0.9,
g = 0.95 from 4.94 to 3.290 (a real pair along a constant or alternating signal, found by
best-response ascent over thousands of steps: 3.285) and at alpha = 0.95, g = 0.99 from 5.88
to 3.479 (pair: 3.475); at alpha = 0.5 the vertex bound stays the least.

Onsets up to K0 multiply the all-interior value by ``g^-K0`` (an onset k0 is the interior pair
delayed by k0 along a shifted signal, with noise ``g^k0`` smaller).  An agent whose degree is
the same in every graph does not switch: it gets the fixed-graph Gaussian accountant
(:func:`~dpdesign.privacy.gaussian.gaussian_sensitivity`).

Branch and bound.  ``What_k`` is searched over nodes ``(t, w(t), Lambda_t)``: below depth k a
child fixes ``(sigma(t), v(t))``, from depth k to ``k + T_f`` only ``sigma(t)``, and a leaf is
worth ``sqrt(Lambda + U(w))``.  A node's bound is ``sqrt(Lambda_t + U(w(t))) + r^t What_(k-t)``
(t < k; the same split applied to the inputs t..k-1, and ``U(w(t))`` bounds the free part of
the first t inputs from t on because ``T[U] <= U``), so pruning is sound; ``What_1, What_2,
...`` are found in that order, the sizes between searched ones by ``What_k <= What_a + r^a
What_(k-a)``.  When the node budget runs out the largest bound of an open node is returned
(still sound).  Every node with all k inputs placed has ``sqrt(Lambda)``, the truncated mu of
a real pair along a real signal prefix: a lower bound on the sup, reported with its signal.

How tight: on the switching sets of ``tests/test_gaussian_switching.py`` (cycle/star/path(8),
Example 1's gains on the Petersen graph and the Petersen graph with two more edges, Example
2's reduced observer on its graph and a star, a directed 6-cycle and the cycle with three
chords) a brute-force adversary that does not use the bound (degree sequences of 7 steps
drawn from the set, held or repeated, x every vertex sequence of 4 to 7 inputs, run through
the protocol's own update) finds pairs with 0.97 to 1.00 of the claimed mu; there the
search's own lower bound is within 1% of the bound.  On 18 random
2-state plants and gains (two degrees, g halfway between the rate and 1) the same adversary
over 200 steps reaches 0.86 to 1.00 (median 0.98).

References
----------
B. Balle and Y.-X. Wang, ICML 2018, Theorem 8 (the Gaussian mechanism's exact (epsilon, delta) curve);
Zong et al., proofs of Theorems 3 (differential privacy, full order) and 8 (differential privacy, reduced order);
Jungers, *The Joint Spectral Radius*, Springer 2009 (common quadratic Lyapunov functions).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from dpdesign.privacy.gaussian import gaussian_sensitivity
from dpdesign.privacy.gaussian_gain import switching_gain_bound
from dpdesign.privacy.impulse import ImpulseNorms
from dpdesign.privacy.neighbouring import ExponentialSchedule, Neighbouring
from dpdesign.privacy.sound import check_bound, tight_epsilon
from dpdesign.privacy.switching import PRUNE, SearchResult, per_class, take_batch
from dpdesign.privacy.switching_rates import (
    SwitchingClass,
    SwitchingPrivacy,
    degree_products,
    degree_sequences,
)

__all__ = ["GaussianSwitchingBound", "class_mu", "gaussian_switching_bound", "gaussian_switching_mu"]

#: Free steps enumerated inside the supersolution U, and most free steps searched after the inputs.
_U_STEPS = 1
_FREE_MAX = 12
#: Input counts searched exactly (others by the recursion); node budget per search (a third of the Laplace search's: measured
#: within 0.5% of its bound at a third of the time); batch size; pruning slack.
_SIZES = (1, 2, 3, 4, 6, 8, 12, 16, 24)
_NODE_BUDGET = 40_000
#: The overlap refinement of the interior bound: input counts it searches (at least this many inputs), rounds, and the
#: relative gain below which it stops.
_REFINE_FROM = 4
_REFINE_ROUNDS = 4
_REFINE_TOL = 1e-3
_REFINE_STEP = 0.01
#: Scales theta of the Stein candidates of the quadratic tail (above 1: a common S with room to spare for the other degrees).
_STEIN_SCALES = (1.0, 1.05, 1.2)


class _Problem:
    """The scaled switching problem of one class at one decay g (m = c = 1), in squared l2 terms."""

    def __init__(self, cl: SwitchingClass, g: float, alpha: float) -> None:
        dyn = cl.dyn
        self.Ft, self.Gt, self.E = dyn.F / g, dyn.G / g, dyn.E[0]
        self.D, self.n, self.q = dyn.F.shape[0], dyn.F.shape[1], dyn.G.shape[2]
        self.released = bool(dyn.released)
        self.r = alpha / g
        self.rt = cl.rate_lyapunov / g
        P = 0.5 * (cl.P + cl.P.T)
        R = scipy.linalg.cholesky(P, lower=False)
        # |y|_*^2 = max over products Pi of length l < lift of ||R Pi y||_2^2 / rate^(2l)
        self.Wn = np.concatenate([R[None] @ degree_products(dyn.F, l) / cl.rate_lyapunov**l for l in range(cl.lift)])
        # c2^2 = 1 / lambda_min(P), with a relative margin for the eigenvalue's rounding
        lam_min = float(np.min(np.linalg.eigvalsh(P))) * (1.0 - 1e-9 * self.n)
        self.scale = 1.0 / (lam_min * (1.0 - self.rt**2))
        quadratic = _quadratic_tail(self.Ft, P)
        if quadratic is not None:
            probes = np.concatenate([np.eye(self.n), self.Gt.transpose(0, 2, 1).reshape(-1, self.n), self.E.T])
            lyap = self.scale * (np.einsum("mij,bj->bmi", self.Wn, probes) ** 2).sum(axis=2).max(axis=1)
            quad = np.einsum("bi,ij,bj->b", probes, quadratic, probes)
            if np.max(quad / np.maximum(lyap, 1e-300)) < 1.0:
                # a quadratic supersolution that is smaller on the states the inputs reach: use it instead
                self.Wn = scipy.linalg.cholesky(quadratic, lower=False)[None]
                self.scale = 1.0
        seqs = degree_sequences(self.D, _U_STEPS)
        Phi = np.empty((len(seqs), _U_STEPS + 1, self.n, self.n))
        Phi[:, 0] = np.eye(self.n)
        for t in range(_U_STEPS):
            Phi[:, t + 1] = self.Ft[seqs[:, t]] @ Phi[:, t]
        S, M = len(seqs), self.Wn.shape[0]
        self._head = Phi[:, :-1].reshape(S * _U_STEPS * self.n, self.n).T.copy()
        self._term = np.einsum("mij,sjk->smik", self.Wn, Phi[:, -1]).reshape(S * M * self.n, self.n).T.copy()
        self._S, self._M = S, M
        self.units = np.concatenate([np.eye(self.q), -np.eye(self.q)])
        # free steps after the inputs: until rt^T <= 1/20, at most _FREE_MAX, and D^T <= 2^12
        T = int(np.ceil(np.log(0.05) / np.log(max(self.rt, 1e-300)))) if self.rt > 0 else 0
        self.free = int(max(0, min(_FREE_MAX, T, int(12 / np.log2(max(self.D, 2))))))

    def U(self, y: np.ndarray) -> np.ndarray:
        """``T^j[Ubar](y)`` for y (b, n): the best of the D^j free continuations, then Ubar (module docstring)."""
        b = y.shape[0]
        head = (y @ self._head) ** 2
        head = head.reshape(b, self._S, -1).sum(axis=2)
        T = (y @ self._term).reshape(b, self._S, self._M, self.n)
        tail = self.scale * np.einsum("bsmi,bsmi->bsm", T, T).max(axis=2)
        return np.max(head + tail, axis=1)


def _quadratic_tail(Ft: np.ndarray, P: np.ndarray) -> np.ndarray | None:
    """A quadratic supersolution ``Q = kappa S`` (``kappa (S - Ft_d' S Ft_d) >= I`` for every d), or None.

    Then ``||y||_2^2 + y' Ft_d' Q Ft_d y <= y' Q y`` for every d, so ``y' Q y`` bounds the free
    squared sum along every signal like ``Ubar``.  Candidates S: the class's P and the Stein
    solutions ``S = I + Ft_d' S Ft_d`` of each degree (the exact free sum of a fixed degree) and
    of the mean matrix; the one with the least ``kappa lambda_max(S)`` is kept.  kappa is taken
    with a margin over the least eigenvalue of ``S - Ft_d' S Ft_d`` (rounding).
    """
    n = Ft.shape[1]
    candidates = [P]
    for M, theta in itertools.product((*Ft, Ft.mean(axis=0)), _STEIN_SCALES):
        try:
            S = scipy.linalg.solve_discrete_lyapunov(M.T / theta, np.eye(n))
        except (np.linalg.LinAlgError, ValueError):
            continue
        if np.all(np.isfinite(S)):
            candidates.append(0.5 * (S + S.T))
    best, value = None, np.inf
    for S in candidates:
        top = float(np.max(np.linalg.eigvalsh(S)))
        if not (np.isfinite(top) and top > 0):
            continue
        decrease = min(float(np.min(np.linalg.eigvalsh(0.5 * (S - F.T @ S @ F + (S - F.T @ S @ F).T)))) for F in Ft) - 1e-10 * top
        if decrease <= 0 or float(np.min(np.linalg.eigvalsh(S))) <= 0:
            continue
        kappa = (1.0 + 1e-9) / decrease
        if kappa * top < value:
            best, value = kappa * S, kappa * top
    return best


def _children(pb: _Problem, t: int, k: int, first: bool, w: np.ndarray, lam: np.ndarray):
    """The children of nodes at depth t: states w(t+1), squared sums Lambda_(t+1) and step codes."""
    width = 2 * pb.q + 1
    r = pb.r
    if t < k:
        units = pb.units[: pb.q] if t == 0 else pb.units  # mu(v) = mu(-v): fix the first sign
        Ev = np.zeros((len(units), pb.n)) if (first and t == 0) else r**t * units @ pb.E.T
        z = w[:, None, :] + Ev[None]  # (b, o, n)
        lam2 = lam[:, None] + np.einsum("bon,bon->bo", z, z) + (r ** (2 * t) if pb.released else 0.0)
        Gv = r**t * np.einsum("dnq,oq->don", pb.Gt, units)
        w2 = np.einsum("dnm,bom->bdon", pb.Ft, z) + Gv[None]
        lam2 = np.broadcast_to(lam2[:, None, :], w2.shape[:3])
        codes = (np.arange(pb.D)[:, None] * width + np.arange(len(units))[None, :]).reshape(-1)
    else:
        lam2 = np.broadcast_to((lam + np.einsum("bn,bn->b", w, w))[:, None], (w.shape[0], pb.D))
        w2 = np.einsum("dnm,bm->bdn", pb.Ft, w)
        codes = np.arange(pb.D) * width + 2 * pb.q
    return w2.reshape(-1, pb.n), np.ascontiguousarray(lam2).reshape(-1), codes


def _search(pb: _Problem, k: int, first: bool, W: np.ndarray, budget: int, tail: float = 0.0) -> SearchResult:
    """The largest ``sqrt(Lambda_k + (A_k + tail)^2)`` over k-input heads (module docstring), and the best real pair met.

    ``A_k = sqrt(Lambda_after + U(w))`` bounds the head's response from step k on (``Lambda_after``
    the free steps searched after the inputs); ``tail = 0`` gives What_k, ``tail = r^k x`` the
    overlap bound of the refinement.  A node at depth t < k is bounded by
    ``sqrt(Lambda_t + (sqrt(U(w(t))) + r^t What_(k-t) + tail)^2)``: the head's response before t
    is exact, and from t on it is the free response of w(t) plus that of the inputs t..k-1.
    """
    depth = k + pb.free
    queues: list[list] = [[] for _ in range(depth)]
    queues[0].append((np.zeros((1, pb.n)), np.zeros(1), np.array([np.inf]), np.zeros((1, 0), dtype=np.int64), np.zeros(1)))
    inc, low, nodes = 0.0, 0.0, 0
    best_path = np.zeros(0, dtype=np.int64)
    while True:
        live = [d for d in range(depth) if queues[d]]
        if not live:
            return SearchResult(inc, low, nodes, True, best_path)
        if nodes >= budget:
            open_bound = max(float(np.max(e[2])) for qd in queues for e in qd)
            return SearchResult(max(inc, open_bound), low, nodes, False, best_path)
        t = live[-1]
        w, lam, bnd, path, lamk = take_batch(queues[t])
        keep = bnd > inc * (1 + PRUNE)
        if not np.any(keep):
            continue
        w, lam, path, lamk = w[keep], lam[keep], path[keep], lamk[keep]
        w2, lam2, codes = _children(pb, t, k, first, w, lam)
        path2 = np.concatenate([np.repeat(path, codes.size, axis=0), np.tile(codes, w.shape[0])[:, None]], axis=1)
        nodes += lam2.size
        t2 = t + 1
        # Lambda up to step k: the children's own while the inputs are placed, then their parents'
        lamk2 = lam2 if t2 <= k else np.repeat(lamk, codes.size)
        if t2 >= k:
            top = int(np.argmax(lam2))
            if np.sqrt(lam2[top]) > low:
                low, best_path = float(np.sqrt(lam2[top])), path2[top].copy()
        u2 = pb.U(w2)
        if t2 >= k:
            vals = np.sqrt(lamk2 + (np.sqrt(lam2 - lamk2 + u2) + tail) ** 2)
            if t2 == depth:
                inc = max(inc, float(np.max(vals)))
                continue
            bound = vals  # T[U] <= U: the free steps below only lower it
        else:
            bound = np.sqrt(lam2 + (np.sqrt(u2) + pb.r**t2 * W[k - t2] + tail) ** 2)
        alive = np.flatnonzero(bound > inc * (1 + PRUNE))
        if alive.size:
            queues[t2].append((w2[alive], lam2[alive], bound[alive], path2[alive], lamk2[alive]))


@dataclass(frozen=True)
class GaussianSwitchingBound:
    """The Gaussian switching bound of one class at one decay g, at c = 1 times ``neighbouring.m``.

    Attributes
    ----------
    value : the sound sensitivity mu (every signal, every adjacent pair).
    interior : the bound ``mu*`` on an all-interior pair (onsets).
    lower : truncated mu of a real pair found by the search (a lower bound on the sup).
    sizes : input counts k searched exactly; ``best_k`` the one giving ``value``.
    nodes : nodes expanded; ``exact`` False if some search ran out of budget (still sound).
    reason : why the value is inf ("" otherwise).
    signal : the degrees of the pair behind ``lower``, step by step; ``dy`` (steps, q) its output
        difference (vertices ``+-m alpha^s e_j``).
    vertex, vertex_interior : the branch-and-bound bound alone (``bound="triangle"``: the
        triangle bound); ``value`` and ``interior`` are the least of it and the common l2-gain
        bound (vertex only; inf where no common certificate passed).
    """

    value: float
    interior: float
    lower: float
    sizes: tuple[int, ...]
    best_k: int
    nodes: int
    exact: bool
    reason: str = ""
    signal: tuple[float, ...] = ()
    dy: np.ndarray = field(default_factory=lambda: np.zeros((0, 1)), repr=False, compare=False)
    vertex: float = float("inf")
    vertex_interior: float = float("inf")


def gaussian_switching_bound(cl: SwitchingClass, g: float, neighbouring: Neighbouring, *,
                             bound: str = "vertex") -> GaussianSwitchingBound:
    """The bound of the module docstring for one class at decay ``g`` (``bound="triangle"``: k = 1 only, never below).

    Returns inf (with ``reason``) unless ``max(rate_lyapunov, alpha) < g < 1``.
    """
    check_bound(bound)
    g = float(g)
    alpha = neighbouring.alpha
    if not (np.isfinite(g) and alpha < g < 1 and g > cl.rate_lyapunov):
        why = (f"g = {g:.6g} is not above the common-Lyapunov rate {cl.rate_lyapunov:.6g} of degrees {cl.degrees} "
               f"and alpha = {alpha:g}, below 1 (joint spectral radius in [{cl.rate_lower:.6g}, {cl.rate_upper:.6g}])")
        return GaussianSwitchingBound(float("inf"), float("inf"), 0.0, (), 0, 0, False, why)
    pb = _Problem(cl, g, alpha)
    r = pb.r
    sizes = (1,) if bound == "triangle" else _SIZES
    W = np.full(sizes[-1] + 1, np.inf)
    W[0] = 0.0
    searched, nodes, exact = [], 0, True
    lower, path = 0.0, np.zeros(0, dtype=np.int64)
    for k in range(1, sizes[-1] + 1):
        W[k] = min((W[a] + r**a * W[k - a] for a in searched), default=np.inf)
        if k in sizes:
            found = _search(pb, k, False, W, _NODE_BUDGET)
            W[k], nodes, exact = min(W[k], found.upper), nodes + found.nodes, exact and found.exact
            searched.append(k)
            if not pb.released and found.lower > lower:  # full order: interior and first pairs coincide (E = 0)
                lower, path = found.lower, found.path
            if not found.exact or r**k < 1e-4:
                break
    interior, best_k = min((W[k] / (1 - r**k), k) for k in searched)
    if bound != "triangle":
        interior, best_k, more, refined = _refine(pb, W, searched, interior, best_k)
        nodes, exact = nodes + more, exact and refined
    value = interior
    if pb.released:
        value = float("inf")  # interior pairs are not pairs of the base problem: the first-step searches give value and lower
        for k in searched:
            tail = 0.0 if bound == "triangle" else r**k * interior
            found = _search(pb, k, True, W, _NODE_BUDGET, tail=tail)
            nodes, exact = nodes + found.nodes, exact and found.exact
            candidate = found.upper if tail else found.upper + r**k * interior
            if candidate < value:
                value, best_k = candidate, k
            if found.lower > lower:
                lower, path = found.lower, found.path
    vertex, vertex_interior = float(value), float(interior)
    if bound != "triangle":  # the common l2-gain bound (module note): sound too, the least is kept
        gain = switching_gain_bound(cl.dyn.F, cl.dyn.G, cl.dyn.E[0], pb.released, g, alpha,
                                    lyapunov=cl.P if cl.lift == 1 else None)
        if gain is not None:
            value, interior = min(value, gain.value), min(interior, gain.interior)
    signal, dy = _decode(cl, pb, path, neighbouring)
    m = neighbouring.m
    return GaussianSwitchingBound(value=m * float(value), interior=m * float(interior), lower=m * float(lower),
                                  sizes=tuple(searched), best_k=int(best_k), nodes=int(nodes), exact=bool(exact), reason="",
                                  signal=signal, dy=dy, vertex=m * vertex, vertex_interior=m * vertex_interior)


def _refine(pb: _Problem, W: np.ndarray, searched: list[int], interior: float, best_k: int) -> tuple[float, int, int, bool]:
    """The overlap bound on mu* (module docstring), from the triangle one: (bound, its k, nodes, every search exact).

    ``V_k(x)``, the largest ``sqrt(Lambda_k + (A_k + r^k x)^2)`` over k-input heads, is increasing
    and convex in x with slope at most ``r^k < 1``, and ``mu* <= V_k(mu*)``; so ``mu* <= V_k(x)``
    for every ``x >= mu*``, and ``V_k(x) <= x`` proves ``x >= mu*`` (the x with ``x <= V_k(x)``
    form an interval holding mu*).  One pass over the input counts picks k; the iteration
    ``x <- V_k(x)`` then converges at rate about ``r^k``, so after two steps Aitken's estimate of
    its limit, raised by ``_REFINE_STEP``, is tried and kept when it proves itself.
    """
    nodes, exact = 0, True

    def overlap(k: int, x: float) -> float:
        nonlocal nodes, exact
        found = _search(pb, k, False, W, _NODE_BUDGET, tail=pb.r**k * x)
        nodes, exact = nodes + found.nodes, exact and found.exact
        return found.upper

    refine = [k for k in searched if k >= _REFINE_FROM] or searched[-1:]
    y, k = min((overlap(k, interior), k) for k in refine)
    if y >= interior:
        return interior, best_k, nodes, exact
    xs = [interior, y]
    for _ in range(_REFINE_ROUNDS):
        if len(xs) >= 3 and xs[-1] - 2 * xs[-2] + xs[-3] > 0:
            guess = (xs[-1] - (xs[-1] - xs[-2]) ** 2 / (xs[-1] - 2 * xs[-2] + xs[-3])) * (1 + _REFINE_STEP)
            if guess < xs[-1]:
                at_guess = overlap(k, guess)
                if at_guess <= guess:  # guess >= the interval's end >= mu*, so V_k(guess) bounds mu*
                    xs.append(min(at_guess, xs[-1]))
                    break
        y = overlap(k, xs[-1])
        if y >= xs[-1]:
            break
        xs.append(y)
        if xs[-2] - y < _REFINE_TOL * y:
            break
    return xs[-1], k, nodes, exact


def _decode(cl: SwitchingClass, pb: _Problem, path: np.ndarray, neighbouring: Neighbouring) -> tuple[tuple[float, ...], np.ndarray]:
    """The degrees and the output difference of a search path."""
    width = 2 * pb.q + 1
    signal = tuple(float(cl.degrees[int(c) // width]) for c in path)
    codes = path % width
    codes = codes[codes < 2 * pb.q]
    dy = np.zeros((codes.size, pb.q))
    dy[np.arange(codes.size), codes % pb.q] = (np.where(codes < pb.q, 1.0, -1.0) * neighbouring.m
                                               * neighbouring.alpha ** np.arange(codes.size))
    return signal, dy


def _fixed_unit(cl: SwitchingClass, g: float, neighbouring: Neighbouring, bound: str) -> float:
    """A class whose degree never changes: the fixed-graph Gaussian accountant (its triangle: the l1 bound, ``||z||_2 <= ||z||_1``)."""
    norms = ImpulseNorms(cl.dyn)
    if not (g > norms.radius()[0] and g > neighbouring.alpha and g < 1):
        return float("inf")
    if bound == "triangle":
        return float(tight_epsilon(norms, np.zeros(1, int), ExponentialSchedule(np.ones(1), np.array([g])), neighbouring,
                                   bound="triangle")[0])
    return float(gaussian_sensitivity(norms, np.zeros(1, int), np.array([g]), neighbouring)[0])


#: Recent unit values: (id(class), g, m, alpha, max_onset, bound) -> (class, value); the class is kept so its id stays its own.
_CACHE: dict[tuple, tuple[SwitchingClass, float]] = {}


def class_mu(cl: SwitchingClass, g: float, neighbouring: Neighbouring, bound: str = "vertex") -> float:
    """Sound mu of one class at c = 1 and decay g for every switching signal, onsets included (cached; inf outside the domain)."""
    key = (id(cl), float(g), float(neighbouring.m), float(neighbouring.alpha), neighbouring.max_onset, bound)
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is cl:
        return hit[1]
    if len(_CACHE) > 4096:
        _CACHE.clear()
    if cl.fixed:
        value = _fixed_unit(cl, float(g), neighbouring, bound)
    else:
        sb = gaussian_switching_bound(cl, g, neighbouring, bound=bound)
        value = sb.value
        if neighbouring.max_onset and np.isfinite(value):
            with np.errstate(over="ignore"):
                value = max(value, sb.interior * float(np.exp(-neighbouring.max_onset * np.log(g))))
    _CACHE[key] = (cl, value)
    return value


def gaussian_switching_mu(priv: SwitchingPrivacy, c, g, neighbouring: Neighbouring, *, bound: str = "vertex") -> np.ndarray:
    """Sound sensitivity mu_i for every switching signal among the graphs (the adversary may know the signal).

    Parameters
    ----------
    priv : from :func:`~dpdesign.privacy.switching_rates.switching_privacy`.
    c, g : (N,) noise standard deviations ``sigma_i(k) = c_i g_i^k`` (per component).
    neighbouring : the neighbouring relation (default envelope ``h = alpha^k``; ``max_onset`` allowed).
    bound : "vertex" (default, the branch and bound of the module docstring) or "triangle"
        (its one-input case; never below).

    Returns
    -------
    ndarray (N,)
        ``mu_i >= sqrt(sum_k ||beta(k)||_2^2 / sigma_i(k)^2)`` for every signal and adjacent
        pair; inf where ``g_i`` is outside the accountant's domain.

    Raises
    ------
    DpdesignInputError
        Bad shapes, an unknown bound, or a general envelope.

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from dpdesign.model.system import as_system
    >>> from dpdesign.privacy import Neighbouring
    >>> from dpdesign.privacy.switching_rates import switching_privacy
    >>> sys_ = as_system(np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.0], [1.0]]), np.eye(2))
    >>> obs = SimpleNamespace(observer="full", L=0.5 * np.eye(2), coordinates=None)
    >>> priv = switching_privacy(sys_, np.array([[1.0, 2.0], [2.0, 2.0]]), np.array([[0.1, 0.3]]), obs)
    >>> mu = gaussian_switching_mu(priv, np.ones(2), np.full(2, 0.9), Neighbouring(1.0, 0.5))
    >>> bool(np.all(np.isfinite(mu)))
    True
    """
    return per_class(priv, c, g, neighbouring, bound, class_mu)
