"""A sound privacy accountant for switching topologies: epsilon_i for every switching signal.

Setting.  Agent i's estimate difference under adjacent outputs obeys (at m = c = 1,
scaled by ``g^-k``, ``dy(k) = alpha^k v(k)``, ``||v(k)||_1 <= 1``, ``r = alpha / g``)

    ``z(k) = w(k) + r^k E v(k)``,  ``w(k+1) = Ft_sigma(k) z(k) + r^k Gt_sigma(k) v(k)``,  ``w(0) = 0``,

with ``Ft_d = F(d) / g``, ``Gt_d = G(d) / g`` the difference dynamics at the agent's
in-degree d of the graph active at step k (full order: ``F = A - LC - d BK``, ``G = L``,
``E = 0``; reduced order: :func:`~dpdesign.privacy.dynamics.reduced_order_dynamics`, and the
first output ``y(0)`` enters through G only: ``z(0) = 0``).  The loss of a pair along a
switching signal sigma is ``ell = sum_k ||z(k)||_1 + [released] sum_k r^k ||v(k)||_1``; the
claim is ``sup over sigma and v``, so the adversary may know (or pick) the signal.

**Common Lyapunov norm.**  For a lift p (1 to 4), ``P > 0`` with ``Pi' P Pi <= rho^(2p) P`` for
every product Pi of p of the F(d) (from Stein equations, or the LMI of :func:`~dpdesign.synthesis.lmi.lyapunov_program`
applied to the products when the caller passes it; its rate re-checked from the matrices as ``(max_Pi ||R Pi R^-1||_2)^(1/p)``
with ``P = R'R``).  The norm ``|y|_* = max_{l < p, Pi of length l} |Pi y|_P / rho^l`` then
contracts under every F(d) by rho: for ``l < p - 1`` the product ``Pi F(d)`` has length
``l + 1 < p`` and ``|Pi F(d) y|_P / rho^l <= rho |y|_*``; for ``l = p - 1`` it has length p and
``|Pi F(d) y|_P <= rho^p |y|_P <= rho^p |y|_*``.  (p = 1 is a common quadratic Lyapunov
function; longer lifts approach the joint spectral radius.)  With
``c2 = max_{|x|_P <= 1} ||x||_1`` (a maximum over sign vectors), ``||y||_1 <= c2 |y|_P <= c2 |y|_*``,
and with ``rt = rho / g < 1``,

    ``Ubar(y) = c2 |y|_* / (1 - rt)``  bounds the free loss ``sum_t ||Phi(t) y||_1`` of every signal,

and satisfies the Bellman inequality ``||y||_1 + Ubar(Ft_d y) <= Ubar(y)`` for every d
(``||y||_1 <= c2 |y|_*`` and ``|Ft_d y|_* <= rt |y|_*``).  The operator
``T[U](y) = ||y||_1 + max_d U(Ft_d y)`` is monotone, so ``U_j = T^j[Ubar]`` is again such a
supersolution, decreasing in j, and still an upper bound of the free loss; ``U_j`` is
sublinear (a maximum of sums of norms), hence subadditive.

**Proposition (soundness under arbitrary switching).**  Let ``What_k`` be the maximum over
degree choices ``sigma(0..k-1)`` and vertex inputs ``v(s) = +-e_j`` (s < k) of
``sum_{t<k} ||z(t)||_1 + U(w(k))`` for an all-interior problem (``z(0) = E v(0)``), U one of the
supersolutions above.  Then for every k >= 1 the worst all-interior pair loses at most
``V* <= (What_k + rel_k) / (1 - r^k)``, ``rel_k = [released] sum_{s<k} r^s``, and a pair
starting at step 0 at most ``What_k^first + rel_k + r^k V*`` (What^first with ``z(0) = 0``).

*Proof.*  Fix sigma.  Split v into its first k inputs and the rest; the map from v to z is
linear, so by the triangle inequality the x-part of the loss is at most that of the first
k inputs plus that of the rest.  (i) The first k inputs' loss over all time is
``sum_{t<k} ||z(t)||_1`` plus the free loss of ``w(k)`` along ``sigma(k..)``, which is at most
``U(w(k))``; as a function of ``(v(0..k-1))`` this is convex (U convex) on a product of l1
balls, so at most its value at a vertex, at most ``What_k``.  Their released part is at most
``rel_k``.  (ii) The rest: inputs ``v(k + u)`` enter at absolute steps ``k + u`` along the
signal ``sigma(k + .)``, and ``g^-(k+t) alpha^(k+u) = r^k g^-t alpha^u``, so their loss is
``r^k`` times the loss of the all-interior pair ``v(k + .)`` along the shifted signal
``sigma(k + .)``.  Time invariance, used by the fixed accountant at this point, fails under
switching, but the set of all signals is shift invariant (every shifted signal is a signal),
so the sup over signals of that loss is at most ``V*``: the loss of the rest is at most
``r^k V*``.  Applied to an all-interior pair this gives ``V* <= What_k + rel_k + r^k V*`` with
``V*`` finite (``g > rho_P``, ``g > alpha``), hence the claims.  QED.

Branch and bound.  ``What_k`` is searched over nodes ``(t, w(t), Lambda_t = sum_{u<t} ||z(u)||_1)``:
below depth k a child fixes ``(sigma(t), v(t))``, from depth k to ``k + T_f`` only ``sigma(t)``
(zero inputs), and a leaf at depth ``k + T_f`` is worth ``Lambda + U_2(w)``.  A node's bound is
``Lambda_t + U_2(w(t)) + r^t What_(k-t)`` (t < k; the same split applied to the inputs t..k-1,
the Bellman inequality for the free part of the earlier inputs, and shift invariance), so
pruning is sound; ``What_1, What_2, ...`` are found in that order ("Russian doll"), the sizes
between searched ones by the recursion ``What_k <= What_a + r^a What_(k-a)``.  When the node
budget runs out the largest bound of any open node is returned (still sound), and every
node's ``Lambda`` with all k inputs placed is the truncated loss of a real pair (a lower bound).

References
----------
Zong et al., Definition 3 (adjacent outputs), Theorems 3 (differential privacy, full order) and 8 (differential privacy, reduced order);
Jungers, *The Joint Spectral Radius*, Springer 2009 (common quadratic Lyapunov functions and product bounds).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import product
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from dpdesign.core.errors import BudgetInfeasibleError, DpdesignInputError, SolverFailedError, explain
from dpdesign.core.linalg import ALMOST_ONE, spectral_radius
from dpdesign.model.system import System
from dpdesign.privacy.adjacency import Adjacency, ExponentialSchedule
from dpdesign.privacy.dynamics import DifferenceDynamics, full_order_dynamics, reduced_order_dynamics
from dpdesign.privacy.impulse import ImpulseNorms
from dpdesign.privacy.sound import check_bound, tight_epsilon

if TYPE_CHECKING:
    from dpdesign.synthesis.observer import ObserverGain

__all__ = ["SwitchingClass", "SwitchingPrivacy", "SwitchingBound", "ClassLooseness", "switching_privacy", "switching_bound",
           "switching_epsilon", "switching_decay", "switching_looseness", "product_rates"]

#: Longest products enumerated for the rate bounds (and at most _MAX_PRODUCTS of them per length).
_RATE_LENGTH = 8
_MAX_PRODUCTS = 4096
#: Lower-bound products: lengths up to this (all sequences).
_LOWER_LENGTH = 4
#: Relative slack on the re-checked Lyapunov rate (rounding in the check itself).
_RATE_SLACK = 1e-9
#: Bisection steps of the LMI rate, and the margin an LMI solve must exceed (that of dpdesign.synthesis.lmi).
_LMI_STEPS = 16
_MARGIN_TOL = 1e-7
#: Free steps enumerated inside the supersolution U (T^_U_STEPS[Ubar]), and free steps searched after the inputs.
_U_STEPS = 1
_FREE_MAX = 12
#: Input sizes searched exactly (others by recursion); node budget per search; batch size.
_SIZES = (1, 2, 3, 4, 6, 8, 12, 16, 24)
_NODE_BUDGET = 120_000
_BATCH = 512
_PRUNE = 1e-12
#: g is kept this far above the singular point max(rho_P, alpha) by the budget solve.
G_MARGIN = 1e-3


# --------------------------------------------------------------------------- dynamics and rates


@dataclass(frozen=True, eq=False)
class SwitchingClass:
    """Agents that see the same set of in-degrees across the graphs, and their difference dynamics.

    Attributes
    ----------
    agents : the agents of the class.
    degrees : the distinct in-degrees (sorted) an agent of the class takes across the graphs;
        under arbitrary switching only this set matters.
    dyn : the difference dynamics at each of ``degrees`` (stacked on axis 0).
    P : the common Lyapunov matrix of the products of length ``lift``:
        ``Pi' P Pi <= rate_lyapunov^(2 lift) P`` for every product Pi of ``lift`` of the F(d) (re-checked).
    lift : the product length p of that certificate (1: a common Lyapunov matrix of the F(d)).
    rate_lyapunov : ``(max_Pi ||R Pi R^-1||_2)^(1/lift)`` with ``P = R'R``: the rate of the norm
        ``|y|_* = max_{l < lift, Pi of length l} |Pi y|_P / rate^l``, in which every F(d) contracts
        by ``rate_lyapunov`` (the rate the accountant uses).
    rate_products : ``min_p max_sigma ||F_sigma(p) ... F_sigma(1)||^(1/p)`` over enumerated products
        (2-norm and P-norm; a proven joint spectral radius bound).
    rate_upper : ``min(rate_lyapunov, rate_products)``, a proven bound of the joint spectral radius.
    rate_lower : ``max rho(product)^(1/p)`` over products of length <= 4, a lower bound of it.
    rate_fixed : ``max_d rho(F(d))`` (the fixed graphs' rates), ``<= rate_lower``.
    c2 : ``max_{|x|_P <= 1} ||x||_1``.
    """

    agents: tuple[int, ...]
    degrees: tuple[float, ...]
    dyn: DifferenceDynamics = field(repr=False)
    P: np.ndarray = field(repr=False)
    lift: int
    rate_lyapunov: float
    rate_products: float
    rate_upper: float
    rate_lower: float
    rate_fixed: float
    c2: float

    @property
    def fixed(self) -> bool:
        """The agent's degree is the same in every graph: its dynamics do not switch."""
        return len(self.degrees) == 1


@dataclass(frozen=True, eq=False)
class SwitchingPrivacy:
    """Accounting inputs of a gain pair (K, L) on switching graphs: one :class:`SwitchingClass` per degree set.

    Attributes
    ----------
    degree_table : (s, N) in-degrees, ``degree_table[l, i] = d_i(G_l)``.
    classes : the agent classes.
    class_of : (N,) index of each agent's class.
    released : reduced-order observer (the measured output is part of the broadcast).
    """

    degree_table: np.ndarray = field(repr=False)
    classes: tuple[SwitchingClass, ...]
    class_of: np.ndarray
    released: bool

    @property
    def N(self) -> int:
        return int(self.class_of.size)

    @property
    def rate_upper(self) -> np.ndarray:
        """(N,) proven joint-spectral-radius bound of each agent's difference dynamics."""
        return np.array([cl.rate_upper for cl in self.classes])[self.class_of]

    @property
    def rate_lyapunov(self) -> np.ndarray:
        """(N,) the common-Lyapunov rate: the switching accountant needs ``g_i`` above it."""
        return np.array([cl.rate_lyapunov for cl in self.classes])[self.class_of]

    @property
    def rate_domain(self) -> np.ndarray:
        """(N,) the rate ``g_i`` must exceed for a finite epsilon_i: ``rho(F(d))`` for an agent whose
        degree never changes (it is priced by the fixed accountant), else the common-Lyapunov rate."""
        return np.array([cl.rate_fixed if cl.fixed else cl.rate_lyapunov for cl in self.classes])[self.class_of]


def _dynamics(system: System, K: np.ndarray, obs: "ObserverGain", degrees: np.ndarray) -> DifferenceDynamics:
    if obs.observer == "full":
        return full_order_dynamics(system.A, system.B, system.C, K, obs.L, degrees)
    return reduced_order_dynamics(obs.coordinates, K, obs.L, degrees)


def _sequences(D: int, p: int) -> np.ndarray:
    if p == 0:
        return np.zeros((1, 0), dtype=int)
    return np.array(list(product(range(D), repeat=p)), dtype=int).reshape(-1, p)


def _products(F: np.ndarray, p: int) -> np.ndarray:
    """All products ``F[s_p-1] ... F[s_0]`` of length p (s over D^p), shape (D^p, n, n)."""
    seqs = _sequences(F.shape[0], p)
    out = np.broadcast_to(np.eye(F.shape[1]), (len(seqs),) + F.shape[1:]).copy()
    for t in range(p):
        out = F[seqs[:, t]] @ out
    return out


def product_rates(F: np.ndarray, R: np.ndarray | None = None) -> tuple[float, float]:
    """``(lower, upper)`` bounds of the joint spectral radius of the matrices ``F`` (D, n, n).

    lower: ``max rho(product)^(1/p)`` over all products of length ``p <= 4`` (a product of length
    p repeated forever is a signal, so its rate is reached).  upper: ``min_p max ||product||^(1/p)``
    over lengths ``p <= 8`` (at most 4096 products each) in the 2-norm and, given ``R``, in the
    norm ``|x| = ||R x||_2`` (submultiplicativity: every product of length kp is at most the
    bound^(kp)).
    """
    F = np.asarray(F, float)
    D = F.shape[0]
    lower = 0.0
    upper = float("inf")
    Rinv = None if R is None else np.linalg.inv(R)
    for p in range(1, _RATE_LENGTH + 1):
        if D**p > _MAX_PRODUCTS:
            break
        prods = _products(F, p)
        if p <= _LOWER_LENGTH:
            lower = max(lower, float(np.max(np.atleast_1d(spectral_radius(prods)))) ** (1.0 / p))
        upper = min(upper, float(np.max(np.linalg.norm(prods, 2, axis=(1, 2)))) ** (1.0 / p))
        if Rinv is not None:
            upper = min(upper, float(np.max(np.linalg.norm(R @ prods @ Rinv, 2, axis=(1, 2)))) ** (1.0 / p))
    return lower, upper


def _lyapunov_rate(F: np.ndarray, P: np.ndarray) -> tuple[float, np.ndarray] | None:
    """``(max_d ||R F_d R^-1||_2 (1 + slack), R)`` with ``P = R'R``, or None when P is not positive definite."""
    P = 0.5 * (P + P.T)
    try:
        R = scipy.linalg.cholesky(P, lower=False)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(R)):
        return None
    Rinv = scipy.linalg.solve_triangular(R, np.eye(R.shape[0]))
    rate = float(np.max(np.linalg.norm(R @ F @ Rinv, 2, axis=(1, 2))))
    return rate * (1.0 + _RATE_SLACK), R


def _common_lyapunov(F: np.ndarray, lower: float, upper: float, program_factory=None) -> tuple[np.ndarray, float]:
    """A common Lyapunov matrix P of the F's and its re-checked rate.

    Candidates, each re-checked by :func:`_lyapunov_rate` (the least rate is kept): P = I;
    Stein solutions (of each matrix, of their sum, and of the switched Stein equation
    ``P = I + sum_d F_d' P F_d / r^2`` at rates r above its threshold); and, given
    ``program_factory`` (the synthesis layer's ``lyapunov_program``, passed in by callers above
    this layer), the LMI solution at each feasible rate of a bisection.
    """
    n = F.shape[1]
    best: tuple[np.ndarray, float] = (np.eye(n), float(np.max(np.linalg.norm(F, 2, axis=(1, 2)))) * (1 + _RATE_SLACK))
    for cand in _stein_candidates(F, lower):
        checked = _lyapunov_rate(F, cand)
        if checked is not None and checked[0] < best[1]:
            best = (cand, checked[0])
    if F.shape[0] == 1 or program_factory is None:
        return best
    program = program_factory(tuple(F))
    # P = I is feasible at any rate above max_d ||F_d||_2: the bracket's top
    lo, hi = lower, min(max(upper, lower), float(np.max(np.linalg.norm(F, 2, axis=(1, 2))))) * 1.001 + 1e-12
    for _ in range(_LMI_STEPS):
        if hi - lo <= 1e-7 * hi:
            break
        mid = 0.5 * (lo + hi)
        try:
            t = program.margin(mid, what="common Lyapunov matrix of the switching difference dynamics")
        except SolverFailedError:
            t = -1.0
        if t > _MARGIN_TOL:
            checked = _lyapunov_rate(F, program.solution["P"])
            if checked is not None and checked[0] < best[1]:
                best = (program.solution["P"], checked[0])
            hi = mid
        else:
            lo = mid
    return best


def _lifted_lyapunov(F: np.ndarray, lower: float, program_factory=None) -> tuple[np.ndarray, int, float]:
    """The common Lyapunov certificate of the products of length p = 1..4 (at most 16 products) with the least rate.

    The rate of length p is ``(max_Pi ||R Pi R^-1||_2)^(1/p)``, re-checked from P; a longer
    lift is kept only when it lowers the rate by more than 1e-3 (relative): its norm costs
    more products to evaluate.
    """
    D = F.shape[0]
    P, rate = _common_lyapunov(F, lower, float(np.max(np.linalg.norm(F, 2, axis=(1, 2)))), program_factory)
    best = (P, 1, rate)
    for p in range(2, 5):
        if D == 1 or D**p > 16 or best[2] <= lower * (1 + 1e-3):
            break
        prods = _products(F, p)
        lo = float(np.max(np.atleast_1d(spectral_radius(prods))))
        hi = float(np.max(np.linalg.norm(prods, 2, axis=(1, 2))))
        Pp, rate_p = _common_lyapunov(prods, lo, hi, program_factory)
        if rate_p ** (1.0 / p) < best[2] * (1 - 1e-3):
            best = (Pp, p, rate_p ** (1.0 / p))
    return best


def _stein_candidates(F: np.ndarray, lower: float) -> list[np.ndarray]:
    """Candidate Lyapunov matrices from linear equations only (no solver); each is re-checked by the caller."""
    n = F.shape[1]
    out = []
    for theta in (1.02, 1.1, 1.3):
        r = max(lower * theta, 1e-6)
        try:
            for Fd in F:
                P = scipy.linalg.solve_discrete_lyapunov((Fd / r).T, np.eye(n))
                if np.all(np.isfinite(P)):
                    out.append(0.5 * (P + P.T))
        except (np.linalg.LinAlgError, ValueError):
            continue
    if F.shape[0] > 1:
        try:
            S = sum(scipy.linalg.solve_discrete_lyapunov((Fd / max(lower * 1.1, 1e-6)).T, np.eye(n)) for Fd in F)
            if np.all(np.isfinite(S)):
                out.append(0.5 * (S + S.T))
        except (np.linalg.LinAlgError, ValueError):
            pass
        # switched Stein equation P = I + sum_d F_d' P F_d / r^2: solvable with P > 0 for r^2 above
        # rho(sum_d F_d' (x) F_d'), and then F_d' P F_d <= r^2 (P - I) for every d
        if n * n <= 400:
            M = sum(np.kron(Fd.T, Fd.T) for Fd in F)
            rs = float(np.max(np.abs(np.linalg.eigvals(M)))) ** 0.5
            for theta in (1.001, 1.01, 1.05, 1.2):
                r = max(rs * theta, 1e-12)
                try:
                    vec = np.linalg.solve(np.eye(n * n) - M / r**2, np.eye(n).reshape(-1))
                except np.linalg.LinAlgError:
                    continue
                P = vec.reshape(n, n)
                if np.all(np.isfinite(P)):
                    out.append(0.5 * (P + P.T))
    return out


def _c2(P: np.ndarray) -> float:
    """``max_{x' P x <= 1} ||x||_1 = max_sigma sqrt(sigma' P^-1 sigma)`` (exact up to n = 12, else a bound)."""
    n = P.shape[0]
    Pinv = np.linalg.inv(P)
    if n <= 12:
        signs = np.array([(1.0,) + s for s in product((1.0, -1.0), repeat=n - 1)])
        val = float(np.sqrt(np.max(np.einsum("ki,ij,kj->k", signs, Pinv, signs))))
    else:
        val = float(np.sqrt(np.sum(np.abs(Pinv))))
    return val * (1.0 + 1e-9 * n)


def switching_privacy(system: System, degree_sets, K: np.ndarray, obs: "ObserverGain", *,
                      lyapunov_program=None) -> SwitchingPrivacy:
    """The difference dynamics of every agent on switching graphs, and their joint-spectral-radius bounds.

    Parameters
    ----------
    system : the agents' System.
    degree_sets : (s, N) in-degree table (``SwitchingNetwork.degree_table``), or a SwitchingNetwork.
    K : consensus gain.
    obs : the observer gain (``observer`` "full" or "reduced", ``L``, ``coordinates``), duck-typed.
    lyapunov_program : optional factory of the common-Lyapunov margin LMI,
        :func:`dpdesign.synthesis.lmi.lyapunov_program` (this layer does not import the synthesis
        layer; callers above it pass it in).  It lowers the certified rate (typically by a few
        percent); without it the certificate comes from Stein equations.  Either way the rate
        is re-checked from the matrices.

    Returns
    -------
    SwitchingPrivacy

    Raises
    ------
    DpdesignInputError
        The table is not a finite nonnegative (s, N) array.

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from dpdesign.model.system import as_system
    >>> sys_ = as_system(np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.0], [1.0]]), np.eye(2))
    >>> obs = SimpleNamespace(observer="full", L=0.5 * np.eye(2), coordinates=None)
    >>> priv = switching_privacy(sys_, np.array([[1.0, 2.0], [2.0, 2.0]]), np.array([[0.1, 0.3]]), obs)
    >>> [cl.degrees for cl in priv.classes]
    [(1.0, 2.0), (2.0,)]
    >>> cl = priv.classes[0]
    >>> bool(cl.rate_upper >= cl.rate_lower >= cl.rate_fixed - 1e-12)
    True
    """
    table = getattr(degree_sets, "degree_table", degree_sets)
    try:
        table = np.array(table, dtype=float)
    except (TypeError, ValueError):
        table = None
    if table is None or table.ndim != 2 or table.size == 0 or not np.all(np.isfinite(table)) or np.any(table < 0):
        raise DpdesignInputError(explain("degree_sets", "a finite nonnegative (s, N) in-degree table", repr(degree_sets)[:60],
                                         "Pass SwitchingNetwork.degree_table."))
    N = table.shape[1]
    keys = [tuple(sorted(set(table[:, i].tolist()))) for i in range(N)]
    order = sorted(set(keys), key=lambda k: keys.index(k))
    class_of = np.array([order.index(k) for k in keys], dtype=int)
    classes = []
    for ci, degs in enumerate(order):
        dyn = _dynamics(system, np.asarray(K, float), obs, np.array(degs))
        F = dyn.F
        fixed_rate = float(np.max(np.atleast_1d(spectral_radius(F))))
        lower, upper0 = product_rates(F)
        lower = max(lower, fixed_rate)
        P, lift, rate_P = _lifted_lyapunov(F, lower, lyapunov_program)
        checked = _lyapunov_rate(_products(F, lift), P)
        R = checked[1] if checked is not None else None
        _, upper_P = product_rates(F, R)
        upper = min(rate_P, upper_P, upper0)
        classes.append(SwitchingClass(tuple(int(i) for i in np.flatnonzero(class_of == ci)), degs, dyn, P, lift, rate_P,
                                      min(upper_P, upper0), max(upper, lower), lower, fixed_rate, _c2(P)))
    return SwitchingPrivacy(table, tuple(classes), class_of, bool(classes[0].dyn.released))


# --------------------------------------------------------------------------- the search


class _Problem:
    """The scaled switching problem of one class at one decay g (m = c = 1)."""

    def __init__(self, cl: SwitchingClass, g: float, alpha: float) -> None:
        dyn = cl.dyn
        self.Ft, self.Gt, self.E = dyn.F / g, dyn.G / g, dyn.E[0]
        self.D, self.n, self.q = dyn.F.shape[0], dyn.F.shape[1], dyn.G.shape[2]
        self.r = alpha / g
        self.rt = cl.rate_lyapunov / g
        R = scipy.linalg.cholesky(0.5 * (cl.P + cl.P.T), lower=False)
        # |y|_* = max over products Pi of length l < lift of |R Pi y|_2 / rate^l (rows of Wn stacked)
        self.Wn = np.concatenate([R[None] @ _products(dyn.F, l) / cl.rate_lyapunov**l for l in range(cl.lift)])
        self.scale = cl.c2 / (1.0 - self.rt)
        # U: the free steps enumerated inside the supersolution (D^j signals), products (S, j + 1, n, n)
        seqs = _sequences(self.D, _U_STEPS)
        Phi = np.empty((len(seqs), _U_STEPS + 1, self.n, self.n))
        Phi[:, 0] = np.eye(self.n)
        for t in range(_U_STEPS):
            Phi[:, t + 1] = self.Ft[seqs[:, t]] @ Phi[:, t]
        self.Phi = Phi
        S, M = len(seqs), self.Wn.shape[0]
        # U as two matrix products: the l1 part of the first steps, and the terminal norm (all Pi, all m)
        self._head = Phi[:, :-1].reshape(S * _U_STEPS * self.n, self.n).T.copy()
        self._term = np.einsum("mij,sjk->smik", self.Wn, Phi[:, -1]).reshape(S * M * self.n, self.n).T.copy()
        self._wflat = self.Wn.reshape(M * self.n, self.n).T.copy()
        self._S, self._M = S, M
        self.units = np.concatenate([np.eye(self.q), -np.eye(self.q)])
        # free steps searched after the inputs: until rt^T <= 1/20, at most _FREE_MAX, and D^T <= 2^12
        T = int(np.ceil(np.log(0.05) / np.log(max(self.rt, 1e-300)))) if self.rt > 0 else 0
        self.free = int(max(0, min(_FREE_MAX, T, int(12 / np.log2(max(self.D, 2))))))

    def ubar(self, y: np.ndarray) -> np.ndarray:
        """``c2 |y|_* / (1 - rt)`` for y (b, n): a supersolution (``||y||_1 <= c2 |y|_*``, ``|Ft_d y|_* <= rt |y|_*``)."""
        Y = (y @ self._wflat).reshape(y.shape[0], self._M, self.n)
        return self.scale * np.sqrt(np.einsum("bmi,bmi->bm", Y, Y).max(axis=1))

    def U(self, y: np.ndarray) -> np.ndarray:
        """``T^j[Ubar](y)`` (j = _U_STEPS) for y (b, n): the best of the D^j free continuations, then Ubar (a supersolution)."""
        b = y.shape[0]
        head = np.abs(y @ self._head).reshape(b, self._S, -1) @ np.ones(_U_STEPS * self.n)
        T = (y @ self._term).reshape(b, self._S, self._M, self.n)
        tail = self.scale * np.sqrt(np.einsum("bsmi,bsmi->bsm", T, T).max(axis=2))
        return np.max(head + tail, axis=1)


def _take(queue: list[tuple[np.ndarray, ...]]) -> tuple[np.ndarray, ...]:
    """Up to _BATCH nodes of one depth, best bounds first (the rest stays queued)."""
    parts = [np.concatenate([e[j] for e in queue]) for j in range(len(queue[0]))]
    queue.clear()
    bnd = parts[2]
    if bnd.size > _BATCH:
        order = np.argsort(-bnd)
        now, later = order[:_BATCH], order[_BATCH:]
        queue.append(tuple(x[later] for x in parts))
        parts = [x[now] for x in parts]
    return tuple(parts)


@dataclass(frozen=True)
class _Found:
    """A search's result: ``upper`` (What_k or an open node's bound), ``lower`` and the path that reaches it."""

    upper: float
    lower: float
    nodes: int
    exact: bool
    path: np.ndarray  # per step: degree index * (2q + 1) + input code (2q: no input)


def _search(pb: _Problem, k: int, first: bool, W: np.ndarray, budget: int) -> _Found:
    """What_k (module docstring), and the truncated loss of the best real pair met (with its path)."""
    depth = k + pb.free
    width = 2 * pb.q + 1
    queues: list[list] = [[] for _ in range(depth)]
    queues[0].append((np.zeros((1, pb.n)), np.zeros(1), np.array([np.inf]), np.zeros((1, 0), dtype=np.int64)))
    inc, low, nodes = 0.0, 0.0, 0
    best_path = np.zeros(0, dtype=np.int64)
    r = pb.r
    while True:
        live = [d for d in range(depth) if queues[d]]
        if not live:
            return _Found(inc, low, nodes, True, best_path)
        if nodes >= budget:
            open_bound = max(float(np.max(e[2])) for qd in queues for e in qd)
            return _Found(max(inc, open_bound), low, nodes, False, best_path)
        t = live[-1]
        w, lam, bnd, path = _take(queues[t])
        keep = bnd > inc * (1 + _PRUNE)
        if not np.any(keep):
            continue
        w, lam, path = w[keep], lam[keep], path[keep]
        if t < k:
            units = pb.units[: pb.q] if t == 0 else pb.units  # ell(v) = ell(-v): fix the first sign
            Ev = np.zeros((len(units), pb.n)) if (first and t == 0) else r**t * units @ pb.E.T
            z = w[:, None, :] + Ev[None]  # (b, o, n)
            lam2 = lam[:, None] + np.abs(z).sum(axis=2)
            Gv = r**t * np.einsum("dnq,oq->don", pb.Gt, units)
            w2 = np.einsum("dnm,bom->bdon", pb.Ft, z) + Gv[None]
            lam2 = np.broadcast_to(lam2[:, None, :], w2.shape[:3])
            codes = (np.arange(pb.D)[:, None] * width + np.arange(len(units))[None, :]).reshape(-1)
        else:
            lam2 = np.broadcast_to((lam + np.abs(w).sum(axis=1))[:, None], (w.shape[0], pb.D))
            w2 = np.einsum("dnm,bm->bdn", pb.Ft, w)
            codes = np.arange(pb.D) * width + 2 * pb.q
        w2, lam2 = w2.reshape(-1, pb.n), np.ascontiguousarray(lam2).reshape(-1)
        b = w.shape[0]
        path2 = np.concatenate([np.repeat(path, codes.size, axis=0), np.tile(codes, b)[:, None]], axis=1)
        nodes += lam2.size
        t2 = t + 1
        if t2 >= k:
            top = int(np.argmax(lam2))
            if lam2[top] > low:
                low, best_path = float(lam2[top]), path2[top].copy()
        vals = lam2 + pb.U(w2)
        if t2 == depth:
            inc = max(inc, float(np.max(vals)))
            continue
        bound = vals + (r**t2 * W[k - t2] if t2 < k else 0.0)
        alive = np.flatnonzero(bound > inc * (1 + _PRUNE))
        if alive.size:
            queues[t2].append((w2[alive], lam2[alive], bound[alive], path2[alive]))


@dataclass(frozen=True)
class SwitchingBound:
    """The switching bound of one class at one decay g, at m = c = 1 times ``adjacency.m``.

    Attributes
    ----------
    value : the sound epsilon (every signal, every adjacent pair).
    interior : the bound on an all-interior pair (onsets).
    lower : truncated loss of a real pair found by the search (a lower bound on the sup).
    sizes : input counts k searched exactly; ``best_k`` the one giving ``value``.
    nodes : nodes expanded; ``exact`` False if some search ran out of budget (still sound).
    reason : why the value is inf ("" otherwise).
    signal : the degrees of the pair behind ``lower``, step by step (any continuation keeps its loss
        at least ``lower``); ``dy`` (steps, q) its output difference (vertices ``+-m alpha^s e_j``).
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


def switching_bound(cl: SwitchingClass, g: float, adjacency: Adjacency, *, bound: str = "vertex") -> SwitchingBound:
    """The bound of the module docstring for one class at decay ``g`` (``bound="triangle"``: k = 1 only).

    Returns inf (with ``reason``) unless ``max(rate_lyapunov, alpha) < g < 1``.
    """
    check_bound(bound)
    g = float(g)
    alpha = adjacency.alpha
    if not (np.isfinite(g) and g < 1 and g > alpha and g > cl.rate_lyapunov):
        why = (f"g = {g:.6g} is not above the common-Lyapunov rate {cl.rate_lyapunov:.6g} of degrees {cl.degrees} "
               f"and alpha = {alpha:g}, below 1 (joint spectral radius in [{cl.rate_lower:.6g}, {cl.rate_upper:.6g}])")
        return SwitchingBound(float("inf"), float("inf"), 0.0, (), 0, 0, False, why)
    pb = _Problem(cl, g, alpha)
    r = pb.r
    sizes = (1,) if bound == "triangle" else _SIZES
    kmax = sizes[-1]
    W = np.full(kmax + 1, np.inf)
    W[0] = 0.0
    searched, nodes, exact = [], 0, True
    lower, path = 0.0, np.zeros(0, dtype=np.int64)
    for k in range(1, kmax + 1):
        W[k] = min((W[a] + r**a * W[k - a] for a in searched), default=np.inf)
        if k in sizes:
            found = _search(pb, k, False, W, _NODE_BUDGET)
            W[k], nodes, exact = min(W[k], found.upper), nodes + found.nodes, exact and found.exact
            searched.append(k)
            if not cl.dyn.released and found.lower > lower:  # full order: interior and first pairs coincide (E = 0)
                lower, path = found.lower, found.path
            if not found.exact or r**k < 1e-4:
                break
    released = bool(cl.dyn.released)
    rel = [float(np.sum(r ** np.arange(k))) if released else 0.0 for k in range(kmax + 1)]
    interior, best_k = min(((W[k] + rel[k]) / (1 - r**k), k) for k in searched)
    if released:
        value = float("inf")  # interior pairs are not pairs of the base problem: lower from the first-step searches
        for k in searched:
            found = _search(pb, k, True, W, _NODE_BUDGET)
            nodes, exact = nodes + found.nodes, exact and found.exact
            val = found.upper + rel[k] + r**k * interior
            if val < value:
                value, best_k = val, k
            if found.lower + rel[k] > lower:
                lower, path = found.lower + rel[k], found.path
    else:
        value = interior
    width = 2 * pb.q + 1
    signal = tuple(float(cl.degrees[int(c) // width]) for c in path)
    codes = path % width
    codes = codes[codes < 2 * pb.q]
    dy = np.zeros((codes.size, pb.q))
    dy[np.arange(codes.size), codes % pb.q] = np.where(codes < pb.q, 1.0, -1.0) * adjacency.m * alpha ** np.arange(codes.size)
    m = adjacency.m
    return SwitchingBound(m * float(value), m * float(interior), m * float(lower), tuple(searched), int(best_k), int(nodes), bool(exact),
                          "", signal, dy)


def _fixed_unit(cl: SwitchingClass, g: np.ndarray, adjacency: Adjacency, bound: str) -> np.ndarray:
    """A class whose degree never changes: the fixed accountant itself (c = 1)."""
    norms = ImpulseNorms(cl.dyn)
    rho = norms.radius()[0]
    out = np.full(g.shape, np.inf)
    ok = (g > rho) & (g > adjacency.alpha) & (g < 1)
    if np.any(ok):
        out[ok] = tight_epsilon(norms, np.zeros(int(ok.sum()), int), ExponentialSchedule(np.ones(int(ok.sum())), g[ok]), adjacency, bound=bound)
    return out


#: Recent unit values: (id(class), g, m, alpha, max_onset, bound) -> (class, value); the class is kept so its id stays its own.
_CACHE: dict[tuple, tuple[SwitchingClass, float]] = {}


def _unit(cl: SwitchingClass, g: float, adjacency: Adjacency, bound: str) -> float:
    """Sound epsilon of one class at c = 1, onsets included (cached: the budget solve and the checks repeat g's)."""
    key = (id(cl), float(g), float(adjacency.m), float(adjacency.alpha), adjacency.max_onset, bound)
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is cl:
        return hit[1]
    if len(_CACHE) > 4096:
        _CACHE.clear()
    value = _unit_uncached(cl, g, adjacency, bound)
    _CACHE[key] = (cl, value)
    return value


def _unit_uncached(cl: SwitchingClass, g: float, adjacency: Adjacency, bound: str) -> float:
    if cl.fixed:
        return float(_fixed_unit(cl, np.array([g]), adjacency, bound)[0])
    sb = switching_bound(cl, g, adjacency, bound=bound)
    if adjacency.max_onset and np.isfinite(sb.value):
        # an onset k0 <= K0 shifts an all-interior pair by k0 steps along a shifted signal: g^-k0 V*
        with np.errstate(over="ignore"):
            return max(sb.value, sb.interior * float(np.exp(-adjacency.max_onset * np.log(g))))
    return sb.value


def switching_epsilon(priv: SwitchingPrivacy, c, g, adjacency: Adjacency, *, bound: str = "vertex") -> np.ndarray:
    """Sound epsilon_i for every switching signal among the graphs (the adversary may know the signal).

    Parameters
    ----------
    priv : from :func:`switching_privacy`.
    c, g : (N,) noise amplitudes and decays, ``b_i(k) = c_i g_i^k``.
    adjacency : the neighbouring relation (default envelope ``h = alpha^k``; ``max_onset`` allowed).
    bound : "vertex" (default: branch and bound over degree choices and vertices, module
        docstring) or "triangle" (its one-input case: a common-Lyapunov triangle bound).

    Returns
    -------
    ndarray (N,)
        ``epsilon_i >= sum_k ||beta(k)||_1 / b_i(k)`` for every signal and adjacent pair; inf
        where ``g_i <= max(rate_lyapunov_i, alpha)`` or ``g_i >= 1``
        (:func:`switching_bound` says why).  Agents whose degree is the same in every graph get
        the fixed accountant's value.

    Raises
    ------
    DpdesignInputError
        Bad shapes, an unknown bound, or a general envelope.

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from dpdesign.model.system import as_system
    >>> from dpdesign.privacy import Adjacency
    >>> sys_ = as_system(np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.0], [1.0]]), np.eye(2))
    >>> obs = SimpleNamespace(observer="full", L=0.5 * np.eye(2), coordinates=None)
    >>> priv = switching_privacy(sys_, np.array([[1.0, 2.0], [2.0, 2.0]]), np.array([[0.1, 0.3]]), obs)
    >>> eps = switching_epsilon(priv, np.ones(2), np.full(2, 0.9), Adjacency(1.0, 0.5))
    >>> bool(np.all(np.isfinite(eps)))
    True
    """
    check_bound(bound)
    if adjacency.h is not None:
        raise DpdesignInputError(explain("adjacency.h", "the default envelope alpha^k for switching graphs", "a general envelope",
                                         "Bound the envelope by h_constant alpha^k and scale m by h_constant."))
    c = _vector("c", c, priv.N)
    g = _vector("g", g, priv.N)
    keys, inverse = np.unique(np.column_stack([priv.class_of, g]), axis=0, return_inverse=True)
    unit = np.array([_unit(priv.classes[int(ci)], float(gi), adjacency, bound) for ci, gi in keys])
    return unit[np.asarray(inverse).ravel()] / c


def _vector(name: str, value, N: int) -> np.ndarray:
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (N,)).copy()
    except (TypeError, ValueError):
        raise DpdesignInputError(explain(name, f"{N} positive numbers (one per agent)", repr(value)[:60], f"Pass {name} as an array of length {N}.")) from None
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise DpdesignInputError(explain(name, "finite positive entries", repr(value)[:60], f"Pass positive {name}."))
    return arr


# --------------------------------------------------------------------------- the budget


def switching_decay(priv: SwitchingPrivacy, c, eps_star: float, adjacency: Adjacency, floor, *, bound: str = "vertex",
                    xtol: float = 1e-6) -> np.ndarray:
    """Smallest ``g_i >= max(floor_i, max(rate_lyapunov_i, alpha) + G_MARGIN)`` meeting eps_star for every signal.

    Bisection per (class, c_i) on the switching bound (decreasing in g); the returned g
    always meets the budget (``switching_epsilon(priv, c, g) <= eps_star``), within ``xtol``
    (relative width of the last bracket) of the least such g.

    Parameters
    ----------
    priv : from :func:`switching_privacy`.
    c : (N,) noise amplitudes.
    eps_star : the budget (> 0).
    adjacency : the neighbouring relation.
    floor : (N,) least decays allowed (e.g. the consensus rate).
    bound, xtol : the bound ("vertex" or "triangle") and the bisection's relative tolerance.

    Returns
    -------
    ndarray (N,)

    Raises
    ------
    BudgetInfeasibleError
        Even ``g -> 1`` misses eps_star for some agents: names them, the least c_i, the
        largest m and the least eps_star that would be feasible.
    """
    check_bound(bound)
    if not (np.isfinite(eps_star) and eps_star > 0):
        raise DpdesignInputError(explain("eps_star", "a finite budget > 0", repr(eps_star), "Pass e.g. eps_star=2.0."))
    c = _vector("c", c, priv.N)
    floor = np.broadcast_to(np.asarray(floor, dtype=float), (priv.N,))
    keys, inverse = np.unique(np.column_stack([priv.class_of, c]), axis=0, return_inverse=True)
    inverse = np.asarray(inverse).ravel()
    out_key = np.empty(len(keys))
    at_one = np.empty(len(keys))
    for kk, (ci, ck) in enumerate(keys):
        cl = priv.classes[int(ci)]
        at_one[kk] = _unit(cl, ALMOST_ONE, adjacency, bound) / ck
    unstable = ~np.isfinite(at_one)
    if np.any(unstable):
        cl = priv.classes[int(keys[int(np.argmax(unstable)), 0])]
        raise BudgetInfeasibleError(explain(
            "eps_star", "difference dynamics that contract under every switching signal (a rate below 1)",
            f"agents {list(cl.agents)[:6]} (degrees {cl.degrees}): certified rate {cl.rate_lyapunov:.6g}, joint spectral radius in "
            f"[{cl.rate_lower:.6g}, {cl.rate_upper:.6g}], alpha = {adjacency.alpha:g}",
            "No noise decay g < 1 prices every signal: choose gains whose A - LC - d BK are jointly stable over the degrees "
            "the agent takes, or graphs that give it fewer distinct degrees."))
    bad = at_one > eps_star
    if np.any(bad):
        agents = np.flatnonzero(bad[inverse])
        e1 = at_one[inverse][agents]
        c_min = c[agents] * e1 / eps_star
        raise BudgetInfeasibleError(explain(
            "eps_star", "a budget reachable with noise decay g_i < 1 for every switching signal",
            f"even g_i -> 1 gives epsilon_i above {eps_star:g} for {agents.size} agent(s) (least {float(np.min(e1)):.4g})",
            "Raise c above: " + ", ".join(f"agent {int(i)}: {v:.4g}" for i, v in zip(agents[:6], c_min[:6]))
            + f"; or lower m below {adjacency.m * eps_star / float(np.max(e1)):.4g}; or raise eps_star above {float(np.max(e1)):.4g}."))
    for kk, (ci, ck) in enumerate(keys):
        cl = priv.classes[int(ci)]
        rows = inverse == kk
        lo = max(float(np.min(floor[rows])), max(cl.rate_lyapunov if not cl.fixed else cl.rate_fixed, adjacency.alpha) + G_MARGIN)
        lo = min(lo, ALMOST_ONE)

        def eps(gv: float, which: str = bound) -> float:
            return _unit(cl, gv, adjacency, which) / ck

        if eps(lo) <= eps_star:
            out_key[kk] = lo
            continue
        # the one-input (triangle) bound is cheap and never below the vertex bound: its root brackets ours
        hi, a = ALMOST_ONE, lo
        if eps(ALMOST_ONE, "triangle") <= eps_star:
            for _ in range(60):
                if hi - a <= xtol * hi:
                    break
                mid = 0.5 * (a + hi)
                if eps(mid, "triangle") <= eps_star:
                    hi = mid
                else:
                    a = mid
        if bound == "vertex" and hi > lo:
            from dpdesign.budget.fixed import _illinois

            hi = _illinois(lambda gv: float(np.log(eps(gv) / eps_star)), lo, hi, xtol)
        out_key[kk] = hi
    return np.maximum(out_key[inverse], floor)


# --------------------------------------------------------------------------- how loose


@dataclass(frozen=True)
class ClassLooseness:
    """How loose the switching bound is for one class (one representative agent).

    Attributes
    ----------
    agents, degrees : the class.
    sound : the switching epsilon (sound for every signal).
    fixed_worst : the largest fixed-graph sound epsilon over the class's degrees (the
        fixed vertex bound at each degree: a switching signal may stay on one graph, so the
        true sup is at least the fixed sup, which this bound approaches from above).
    periodic_worst : the largest loss of a real adjacent pair found along periodic signals
        (worst-pair search along each): a lower bound on the true sup.
    periodic_sequence : the degrees (one period) of that worst signal.
    search_lower : the exact loss (:func:`dpdesign.analysis.pairs.pair_loss`) of the best real pair the
        switching bound's own search met, along its signal then holding the last degree
        (0 for classes whose degree never changes).
    ratio : ``sound / max(periodic_worst, search_lower)`` (1 = tight; the exact sup lies between).
    """

    agents: tuple[int, ...]
    degrees: tuple[float, ...]
    sound: float
    fixed_worst: float
    periodic_worst: float
    periodic_sequence: tuple[float, ...]
    search_lower: float
    ratio: float


def periodic_degree_sequences(degrees: tuple[float, ...], max_period: int) -> list[np.ndarray]:
    """Every sequence of the degrees of length ``<= max_period`` whose least period is its length."""
    out = []
    D = len(degrees)
    for p in range(1, max_period + 1):
        for seq in _sequences(D, p):
            if any(p % a == 0 and np.array_equal(seq, np.tile(seq[:a], p // a)) for a in range(1, p)):
                continue
            out.append(np.array(degrees, float)[seq])
    return out


def switching_looseness(design, *, priv: SwitchingPrivacy | None = None, bound: str = "vertex", max_period: int = 3,
                        rng=0, candidates: int = 16, lyapunov_program=None) -> tuple[ClassLooseness, ...]:
    """Per class: the sound switching epsilon, the worst fixed-graph epsilon and the worst periodic pair found.

    Parameters
    ----------
    design : a Design whose ``network`` switches (has ``degree_table``); its K, L, g, c, m, alpha are used.
    priv : its :func:`switching_privacy`; by default the design's own (``design.switching_privacy``,
        what its epsilon was priced with), else computed.
    bound : the switching bound.
    max_period : longest periodic signal tried (all primitive sequences of the class's degrees).
    rng, candidates : the worst-pair search's random starts.
    lyapunov_program : passed to :func:`switching_privacy` when ``priv`` is None.

    Returns
    -------
    tuple of ClassLooseness
    """
    from dpdesign.analysis.pairs.checks import MAX_PERIOD
    from dpdesign.analysis.pairs.losses import pair_loss
    from dpdesign.analysis.pairs.search import search_worst_pair

    if priv is None:
        priv = getattr(design, "switching_privacy", None)
    if priv is None:
        priv = switching_privacy(design.system, design.network.degree_table, design.K, design.observer_gain,
                                 lyapunov_program=lyapunov_program)
    adj = Adjacency(design.m, design.alpha, max_onset=design.max_onset)
    eps = switching_epsilon(priv, design.c, design.g, adj, bound=bound)
    out = []
    for cl in priv.classes:
        rep = cl.agents[0]
        g, c = float(design.g[rep]), float(design.c[rep])
        fixed = float(np.max(_fixed_each(cl, g, adj))) / c
        worst, worst_seq = 0.0, (cl.degrees[0],)
        for seq in periodic_degree_sequences(cl.degrees, max_period):
            found = search_worst_pair(design, rep, rng=rng, candidates=candidates, degrees=seq)
            if found.loss > worst:
                worst, worst_seq = found.loss, tuple(float(x) for x in seq)
        sound = float(eps[rep])
        lower = 0.0
        if not cl.fixed:
            # the real pair behind the search's lower bound, priced exactly along its signal (then held)
            sb = switching_bound(cl, g, adj, bound=bound)
            if sb.dy.shape[0]:
                held = np.array(sb.signal + (sb.signal[-1],) * (MAX_PERIOD - len(sb.signal)))
                lower = float(pair_loss(design, rep, sb.dy, degrees=held))
        best = max(worst, lower)
        out.append(ClassLooseness(cl.agents, cl.degrees, sound, fixed, worst, worst_seq, lower, sound / best if best > 0 else float("inf")))
    return tuple(out)


def _fixed_each(cl: SwitchingClass, g: float, adjacency: Adjacency) -> np.ndarray:
    """The fixed accountant's vertex bound at each of the class's degrees (c = 1)."""
    norms = ImpulseNorms(cl.dyn)
    rho = norms.radius()
    out = np.full(len(cl.degrees), np.inf)
    ok = (g > rho) & (g > adjacency.alpha) & (g < 1)
    if np.any(ok):
        idx = np.flatnonzero(ok)
        out[idx] = tight_epsilon(norms, idx, ExponentialSchedule(np.ones(idx.size), np.full(idx.size, g)), adjacency)
    return out
