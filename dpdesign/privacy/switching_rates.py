"""The rates of a gain pair's difference dynamics on switching graphs, and their common Lyapunov certificate.

Under arbitrary switching an agent's estimate difference evolves by ``F(d)`` at the in-degree d
of the graph active at each step, so only the set of degrees the agent takes matters
(:class:`SwitchingClass`).  This module bounds the joint spectral radius of those F(d)
(:func:`product_rates`) and certifies a common Lyapunov norm for them: ``P > 0`` with
``Pi' P Pi <= rho^(2p) P`` for every product Pi of p of the F(d) (from Stein equations, or the
LMI of :func:`~dpdesign.synthesis.lmi.lyapunov_program` applied to the products when the caller
passes it), its rate re-checked from the matrices as ``(max_Pi ||R Pi R^-1||_2)^(1/p)`` with
``P = R'R``.  The norm ``|y|_* = max_{l < p, Pi of length l} |Pi y|_P / rho^l`` then contracts
under every F(d) by rho; the switching accountant (:mod:`dpdesign.privacy.switching`) prices
every signal with it.

References
----------
Zong et al., Theorems 3 (differential privacy, full order) and 8 (differential privacy, reduced order);
Jungers, *The Joint Spectral Radius*, Springer 2009 (common quadratic Lyapunov functions and product bounds).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import product

import numpy as np
import scipy.linalg

from dpdesign.core.errors import DpdesignInputError, SolverFailedError, explain
from dpdesign.core.linalg import spectral_radius
from dpdesign.core.roots import bracketed_root
from dpdesign.model.system import System
from dpdesign.privacy.dynamics import DifferenceDynamics, ObserverLike, full_order_dynamics, reduced_order_dynamics

__all__ = ["SwitchingClass", "SwitchingPrivacy", "switching_privacy", "product_rates", "degree_products", "degree_sequences"]

#: Longest products enumerated for the rate bounds (and at most _MAX_PRODUCTS of them per length).
_RATE_LENGTH = 8
_MAX_PRODUCTS = 4096
#: Lower-bound products: lengths up to this (all sequences).
_LOWER_LENGTH = 4
#: Relative slack on the re-checked Lyapunov rate (rounding in the check itself).
_RATE_SLACK = 1e-9
#: Bisection steps and relative width of the LMI rate, and the margin an LMI solve must exceed (that of dpdesign.synthesis.lmi).
_LMI_STEPS = 16
_LMI_XTOL = 1e-7
_MARGIN_TOL = 1e-7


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


def _dynamics(system: System, K: np.ndarray, obs: ObserverLike, degrees: np.ndarray) -> DifferenceDynamics:
    if obs.observer == "full":
        return full_order_dynamics(system.A, system.B, system.C, K, obs.L, degrees)
    return reduced_order_dynamics(obs.coordinates, K, obs.L, degrees)


def degree_sequences(D: int, p: int) -> np.ndarray:
    """Every sequence of p degree indices out of D (D^p rows, the last index fastest)."""
    if p == 0:
        return np.zeros((1, 0), dtype=int)
    return np.array(list(product(range(D), repeat=p)), dtype=int).reshape(-1, p)


def degree_products(F: np.ndarray, p: int) -> np.ndarray:
    """All products ``F[s_p-1] (...) F[s_0]`` of length p (s over D^p), shape (D^p, n, n)."""
    seqs = degree_sequences(F.shape[0], p)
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
        prods = degree_products(F, p)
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
    # LAPACK's triangular inverse directly: scipy's solve_triangular spends ~20 ms on an
    # ill-conditioned 6 x 6 factor (scipy 1.17), and the LMI bisection re-checks hundreds of them
    Rinv, info = scipy.linalg.lapack.dtrtri(R, lower=0)
    if info != 0 or not np.all(np.isfinite(Rinv)):
        return None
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
    kept = [best]

    def infeasible(rate: float) -> float:
        """-1 where the LMI is feasible at ``rate`` (its P re-checked and kept if better), +1 where not."""
        try:
            t = program.margin(rate, what="common Lyapunov matrix of the switching difference dynamics")
        except SolverFailedError:
            t = -1.0
        if t <= _MARGIN_TOL:
            return 1.0
        checked = _lyapunov_rate(F, program.solution["P"])
        if checked is not None and checked[0] < kept[0][1]:
            kept[0] = (program.solution["P"], checked[0])
        return -1.0

    # P = I is feasible at any rate above max_d ||F_d||_2: the bracket's top
    lo, hi = lower, min(max(upper, lower), float(np.max(np.linalg.norm(F, 2, axis=(1, 2))))) * 1.001 + 1e-12
    bracketed_root(infeasible, lo, hi, xtol=_LMI_XTOL, method="bisect", steps=_LMI_STEPS)
    return kept[0]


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
        prods = degree_products(F, p)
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


def switching_privacy(system: System, degree_table, K: np.ndarray, obs: ObserverLike, *,
                      lyapunov_program=None) -> SwitchingPrivacy:
    """The difference dynamics of every agent on switching graphs, and their joint-spectral-radius bounds.

    Parameters
    ----------
    system : the agents' System.
    degree_table : (s, N) in-degree table (``SwitchingNetwork.degree_table``), or a SwitchingNetwork.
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
    table = getattr(degree_table, "degree_table", degree_table)
    try:
        table = np.array(table, dtype=float)
    except (TypeError, ValueError):
        table = None
    if table is None or table.ndim != 2 or table.size == 0 or not np.all(np.isfinite(table)) or np.any(table < 0):
        raise DpdesignInputError(explain("degree_table", "a finite nonnegative (s, N) in-degree table", repr(degree_table)[:60],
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
        checked = _lyapunov_rate(degree_products(F, lift), P)
        R = checked[1] if checked is not None else None
        _, upper_P = product_rates(F, R)
        upper = min(rate_P, upper_P, upper0)
        classes.append(SwitchingClass(agents=tuple(int(i) for i in np.flatnonzero(class_of == ci)), degrees=degs, dyn=dyn, P=P,
                                      lift=lift, rate_lyapunov=rate_P, rate_products=min(upper_P, upper0),
                                      rate_upper=max(upper, lower), rate_lower=lower, rate_fixed=fixed_rate, c2=_c2(P)))
    return SwitchingPrivacy(table, tuple(classes), class_of, bool(classes[0].dyn.released))

