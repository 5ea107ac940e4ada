"""LMI programs behind the critical value, the LMI consensus gain and the observer search (Clarabel).

The programs are small (n <= a few dozen, a handful of blocks) and are re-solved
hundreds of times per design with new numbers in the same structure, so they are
assembled here directly in Clarabel's conic form: each affine matrix expression is a
constant plus one coefficient matrix per scalar unknown (:class:`_Affine`), stacked with
numpy.  A modelling layer (cvxpy) took as long as the solver itself on these sizes
and compiled every program again.

Clarabel is called only through :func:`solve_conic`, which turns every solver failure,
including the ``pyo3_runtime.PanicException`` that derives from ``BaseException``,
into :class:`~dpdesign.core.errors.SolverFailedError`, and tells it apart from a program
Clarabel proves infeasible.  All margin programs are written as "maximise a margin
t" with bounded variables, which Clarabel solves reliably where a zero-objective
feasibility problem does not.

References
----------
Boyd, El Ghaoui, Feron, Balakrishnan, *Linear Matrix Inequalities in System and
Control Theory*, SIAM 1994; Goulart and Chen, *Clarabel: An interior-point solver for
conic programs with quadratic objectives*, 2024 (the PSD-triangle cone convention).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from dpdesign.core.errors import SolverFailedError, explain

__all__ = ["solve_conic", "MarginProgram", "critical_gamma_program", "consensus_program", "lyapunov_program", "stein_program",
           "PrivacyObserverProgram", "MARGIN_TOL"]

#: A margin program is feasible when its optimal margin exceeds this value.
MARGIN_TOL = 1e-7
#: Bound on the entries of free matrix variables (keeps the programs compact).
VARIABLE_BOUND = 1e4

_FIX = "Rescale A and B, or use method='paper' (Riccati) which needs no LMI solver."
_SOLVED = ("Solved", "AlmostSolved")
_INFEASIBLE = ("PrimalInfeasible", "AlmostPrimalInfeasible")
_INACCURATE = ("NumericalError", "InsufficientProgress", "MaxIterations")


# --------------------------------------------------------------------------- affine matrix expressions


@dataclass(frozen=True, eq=False)
class _Affine:
    """``const + sum_i x_i coef[i]``: an affine matrix function of the unknown vector x."""

    const: np.ndarray  # (a, b)
    coef: np.ndarray  # (nv, a, b)

    __array_ufunc__ = None  # ndarray @ _Affine must call __rmatmul__

    @property
    def T(self) -> "_Affine":
        return _Affine(self.const.T, np.swapaxes(self.coef, 1, 2))

    def __add__(self, other: "_Affine | np.ndarray") -> "_Affine":
        if isinstance(other, _Affine):
            return _Affine(self.const + other.const, self.coef + other.coef)
        return _Affine(self.const + other, self.coef)

    def __sub__(self, other: "_Affine | np.ndarray") -> "_Affine":
        if isinstance(other, _Affine):
            return _Affine(self.const - other.const, self.coef - other.coef)
        return _Affine(self.const - other, self.coef)

    def __mul__(self, scalar: float) -> "_Affine":
        return _Affine(self.const * scalar, self.coef * scalar)

    __rmul__ = __mul__

    def __matmul__(self, M: np.ndarray) -> "_Affine":
        return _Affine(self.const @ M, self.coef @ M)

    def __rmatmul__(self, M: np.ndarray) -> "_Affine":
        return _Affine(M @ self.const, M @ self.coef)


def _bmat(rows: list[list[_Affine]]) -> _Affine:
    const = np.block([[blk.const for blk in row] for row in rows])
    coef = np.concatenate([np.concatenate([blk.coef for blk in row], axis=2) for row in rows], axis=1)
    return _Affine(const, coef)


class _Unknowns:
    """Lays out scalar unknowns: symmetric matrices (upper triangle, row by row) and general matrices."""

    def __init__(self) -> None:
        self._parts: list[tuple[str, bool, tuple[int, int], int, int]] = []
        self.size = 0

    def add(self, name: str, a: int, b: int | None = None) -> int:
        """A symmetric a x a unknown (b None) or a general a x b one; returns its handle."""
        count = a * (a + 1) // 2 if b is None else a * b
        self._parts.append((name, b is None, (a, a if b is None else b), self.size, count))
        self.size += count
        return len(self._parts) - 1

    def start(self, k: int) -> int:
        return self._parts[k][3]

    def expr(self, k: int) -> _Affine:
        """The unknown as an affine expression over the whole vector."""
        _, symmetric, (a, b), start, count = self._parts[k]
        coef = np.zeros((self.size, a, b))
        idx = start + np.arange(count)
        if symmetric:
            iu, ju = np.triu_indices(a)
            coef[idx, iu, ju] = 1.0
            coef[idx, ju, iu] = 1.0
        else:
            rows, cols = np.unravel_index(np.arange(count), (a, b))
            coef[idx, rows, cols] = 1.0
        return _Affine(np.zeros((a, b)), coef)

    def value(self, k: int, x: np.ndarray) -> np.ndarray:
        _, symmetric, (a, b), start, count = self._parts[k]
        seg = x[start : start + count]
        if symmetric:
            M = np.zeros((a, a))
            M[np.triu_indices(a)] = seg
            return M + np.triu(M, 1).T
        return seg.reshape(a, b).copy()

    def values(self, x: np.ndarray) -> dict[str, np.ndarray]:
        return {part[0]: self.value(k, x) for k, part in enumerate(self._parts)}


def _svec(M: _Affine) -> tuple[np.ndarray, np.ndarray]:
    """Clarabel's PSD-triangle vector of a symmetric affine matrix: upper triangle by columns, off-diagonals x sqrt 2."""
    k = M.const.shape[0]
    rows, cols = np.triu_indices(k)
    order = np.lexsort((rows, cols))  # by column, then row
    rows, cols = rows[order], cols[order]
    scale = np.where(rows == cols, 1.0, np.sqrt(2.0))
    sym_const = 0.5 * (M.const + M.const.T)
    sym_coef = 0.5 * (M.coef + np.swapaxes(M.coef, 1, 2))
    return scale * sym_const[rows, cols], scale[None] * sym_coef[:, rows, cols]


@dataclass(frozen=True, eq=False)
class _Conic:
    """``min c'x`` subject to ``G x <= h`` and ``M_j(x) >= 0`` (PSD) for affine M_j."""

    c: np.ndarray
    G: np.ndarray
    h: np.ndarray
    psd: tuple[_Affine, ...]


def solve_conic(program: _Conic, *, what: str) -> tuple[str, np.ndarray | None]:
    """Solve with Clarabel: ("optimal", x), ("inaccurate", x) or ("infeasible", None).

    "inaccurate" is a finite point where Clarabel stopped short of its tolerances
    (NumericalError, InsufficientProgress, MaxIterations): usable as a candidate that is
    certified from its matrices afterwards, never as a proof of anything.

    Raises
    ------
    SolverFailedError
        Clarabel raised or panicked, or stopped without a finite point and without
        proving the program infeasible.
    """
    import clarabel  # on the first solve, not at import: a user who never solves an LMI does not load it

    b_parts, A_parts, cones = [program.h], [program.G], [clarabel.NonnegativeConeT(program.h.size)]
    for M in program.psd:
        const, coef = _svec(M)
        # s = b - A x = svec(M(x)) in the PSD cone.
        b_parts.append(const)
        A_parts.append(-coef.T)
        cones.append(clarabel.PSDTriangleConeT(M.const.shape[0]))
    A = sp.csc_matrix(np.vstack(A_parts))
    b = np.concatenate(b_parts)
    nv = program.c.size
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    try:
        solver = clarabel.DefaultSolver(sp.csc_matrix((nv, nv)), program.c, A, b, cones, settings)
        solution = solver.solve()
        status = str(solution.status).split(".")[-1]
        x = np.array(solution.x, dtype=float)
    except BaseException as exc:  # noqa: BLE001 - Clarabel panics (pyo3_runtime.PanicException) derive from BaseException
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise SolverFailedError(
            explain(what, "Clarabel to solve the LMI", f"{type(exc).__name__}: {str(exc)[:200]}", _FIX)
        ) from None
    if status in _INFEASIBLE:
        return "infeasible", None
    finite = x.size == nv and bool(np.all(np.isfinite(x)))
    if status in _SOLVED and finite:
        return "optimal", x
    if status in _INACCURATE and finite:
        return "inaccurate", x
    raise SolverFailedError(explain(what, "an optimal LMI solution", f"Clarabel status {status}", _FIX))


def _bounded(unknowns: _Unknowns, k: int) -> tuple[np.ndarray, np.ndarray]:
    """``|entries of unknown k| <= VARIABLE_BOUND`` as rows of G x <= h."""
    count, start = unknowns._parts[k][4], unknowns.start(k)
    G = np.zeros((2 * count, unknowns.size))
    idx = np.arange(count)
    G[idx, start + idx] = 1.0
    G[count + idx, start + idx] = -1.0
    return G, np.full(2 * count, VARIABLE_BOUND)


def _margin_rows(unknowns: _Unknowns, kt: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Objective ``max t`` and the row ``t <= 1`` of a margin program."""
    c = np.zeros(unknowns.size)
    c[unknowns.start(kt)] = -1.0
    G = np.zeros((1, unknowns.size))
    G[0, unknowns.start(kt)] = 1.0
    return c, G, np.ones(1)


def _eye(nv: int, k: int, scale: float = 1.0) -> _Affine:
    return _Affine(scale * np.eye(k), np.zeros((nv, k, k)))


def _zeros(nv: int, a: int, b: int) -> _Affine:
    return _Affine(np.zeros((a, b)), np.zeros((nv, a, b)))


def _times_eye(t: _Affine, k: int) -> _Affine:
    """``t I_k`` for a scalar unknown t."""
    return _Affine(t.const[0, 0] * np.eye(k), t.coef[:, :1, :1] * np.eye(k)[None])


# --------------------------------------------------------------------------- margin programs


class MarginProgram:
    """A margin LMI in one swept scalar (a bisection variable): ``max t`` at each value.

    Parameters
    ----------
    build : maps the swept value to the conic program (unknown t is the margin).
    unknowns : the layout of the unknowns, to read their values.
    margin_index : which unknown is t.
    """

    def __init__(self, build: Callable[[float], _Conic], unknowns: _Unknowns, margin_index: int):
        self._build, self._unknowns, self._t = build, unknowns, margin_index
        self.solution: dict[str, np.ndarray] = {}

    def margin(self, value: float, *, what: str) -> float:
        """Optimal margin at ``value``; the unknowns' values are kept in ``solution``.

        Raises
        ------
        SolverFailedError
            Clarabel failed, or stopped inaccurately with a margin that decides nothing.
        """
        status, x = solve_conic(self._build(value), what=what)
        if status == "infeasible":  # t is free below: a margin program is always feasible
            raise SolverFailedError(explain(what, "a feasible margin program", "Clarabel reports it infeasible", _FIX))
        t = float(self._unknowns.value(self._t, x)[0, 0])
        if status == "inaccurate" and t <= MARGIN_TOL:
            # A positive margin is checked afterwards from the matrices; a non-positive one proves nothing.
            raise SolverFailedError(explain(what, "an accurate margin", f"an inaccurate solve with margin {t:.3g}", _FIX))
        self.solution = self._unknowns.values(x)
        return t


def critical_gamma_program(A: np.ndarray, B: np.ndarray) -> MarginProgram:
    """Sinopoli et al. 2004, Theorem 5, in control (dual) form: ``A -> A'``, ``C -> B'``.

    Feasible with margin > 0 iff ``gamma`` exceeds the critical value of the modified
    Riccati equation.  The swept value is ``gamma``.
    """
    n, r = B.shape
    At, Ct = np.asarray(A, dtype=float).T, np.asarray(B, dtype=float).T
    u = _Unknowns()
    kY, kZ, kt = u.add("Y", n), u.add("Z", n, r), u.add("t", 1, 1)
    Y, Z, t = u.expr(kY), u.expr(kZ), u.expr(kt)
    nv = u.size
    Gz, hz = _bounded(u, kZ)
    c, Gt, ht = _margin_rows(u, kt)
    G, h = np.vstack([Gz, Gt]), np.concatenate([hz, ht])
    zero, cap, tI = _zeros(nv, n, n), _eye(nv, n) - Y, _times_eye(t, 3 * n)

    def build(gamma: float) -> _Conic:
        sg, sc = np.sqrt(gamma), np.sqrt(max(0.0, 1.0 - gamma))
        top = Y @ (sg * At) + Z @ (sg * Ct)
        right = Y @ (sc * At)
        M = _bmat([[Y, top, right], [top.T, Y, zero], [right.T, zero, Y]]) - tI
        return _Conic(c, G, h, (M, cap))

    return MarginProgram(build, u, kt)


def _hermitian_block(diag: _Affine, off_re: _Affine, off_im: _Affine | None) -> _Affine:
    """The real symmetric matrix whose positivity is that of ``[[D, O], [O^*, D]]`` (D real symmetric).

    With ``O = O_re + i O_im`` the Hermitian matrix is ``H = X + iY``,
    ``X = [[D, O_re], [O_re', D]]``, ``Y = [[0, O_im], [-O_im', 0]]``, and for every
    complex vector ``v = a + ib``, ``v^* H v = [a; b]' [[X, -Y], [Y, X]] [a; b]``
    (Y is antisymmetric), so ``H > 0`` iff the real ``[[X, -Y], [Y, X]] > 0`` (twice the
    size, same smallest eigenvalue: its spectrum is H's, each eigenvalue twice).  Real
    data (``off_im`` None) keep the ``2n`` block of today.
    """
    X = _bmat([[diag, off_re], [off_re.T, diag]])
    if off_im is None:
        return X
    nv, n = diag.coef.shape[0], diag.const.shape[0]
    zero = _zeros(nv, n, n)
    Y = _bmat([[zero, off_im], [off_im.T * -1.0, zero]])
    return _bmat([[X, Y * -1.0], [Y, X]])


def _margin_blocks(diag: _Affine, offs: list[tuple[_Affine, _Affine | None]], t: _Affine, n: int) -> tuple[_Affine, ...]:
    """``[[D, O], [O^*, D]] - t I`` for each off-diagonal ``O = re + i im`` (real ``2n`` or embedded ``4n`` blocks)."""
    return tuple(_hermitian_block(diag, re, im) - _times_eye(t, (2 if im is None else 4) * n) for re, im in offs)


def _is_complex(mu: complex) -> bool:
    return bool(np.imag(mu) != 0)


def consensus_program(A: np.ndarray, B: np.ndarray, lambdas: np.ndarray,
                      extra: tuple[tuple[np.ndarray, np.ndarray], ...] = ()) -> MarginProgram:
    """Common Lyapunov LMI for ``A - lambda B K`` at the given (real or complex) Laplacian eigenvalues.

    With ``Q = P^-1`` and ``W = K Q``,
    ``[[rho Q, A Q - lambda B W], [*, rho Q]] > 0`` (Hermitian) is affine in lambda, so
    holding at the vertices of a convex set (``lambda_2`` and ``lambda_N``, or a
    polygon's vertices for a directed graph) certifies
    ``(A - lambda BK)^* P (A - lambda BK) < rho^2 P`` on the whole set.  A complex
    lambda enters through the equivalent real block ``[[X, -Y], [Y, X]] > 0`` (X, Y the
    real and imaginary parts, see :func:`_hermitian_block`); for real data the
    conjugate point gives the conjugate block, so only vertices with ``Im >= 0`` are
    needed.  Real points keep their ``2n`` block.  The swept value is the target radius ``rho``.

    ``extra`` adds families ``(F0, mus)``: ``rho(F0 - mu B K) < rho`` for mu in mus with
    the same Q.  The privacy-aware design uses ``F0 = A - L C`` and the extreme degrees,
    which makes the estimate-difference dynamics ``A - LC - d BK`` stable for a fixed L.
    """
    n, r = B.shape
    B = np.asarray(B, dtype=float)
    u = _Unknowns()
    kQ, kW, kt = u.add("Q", n), u.add("W", r, n), u.add("t", 1, 1)
    Q, W, t = u.expr(kQ), u.expr(kW), u.expr(kt)
    nv = u.size
    Gw, hw = _bounded(u, kW)
    c, Gt, ht = _margin_rows(u, kt)
    G, h = np.vstack([Gw, Gt]), np.concatenate([hw, ht])
    offs = [(np.asarray(F0, dtype=float) @ Q - (float(np.real(mu)) * B) @ W,
             (-float(np.imag(mu)) * B) @ W if _is_complex(mu) else None)
            for F0, mus in ((A, lambdas), *extra) for mu in np.asarray(mus).ravel()]
    fixed = (_eye(nv, n) - Q, Q - _times_eye(t, n))

    def build(rho: float) -> _Conic:
        return _Conic(c, G, h, fixed + _margin_blocks(rho * Q, offs, t, n))

    return MarginProgram(build, u, kt)


def lyapunov_program(closed_loops: tuple[np.ndarray, ...]) -> MarginProgram:
    """Common Lyapunov matrix of fixed (real or complex) matrices: ``[[rho P, P F], [F^* P, rho P]] > 0`` for each F.

    Feasible with margin > 0 iff ``F^* P F < rho^2 P`` for one real ``0 < P <= I`` and
    every F; with ``F = A - lambda B K`` at lambda_2 and lambda_N (or a directed
    graph's region vertices, complex) this certifies a given K on the whole interval or
    polygon (the inequality is convex in lambda).  A complex F enters through the
    equivalent real ``4n`` block (:func:`_hermitian_block`).  The swept value is ``rho``.
    """
    n = closed_loops[0].shape[0]
    u = _Unknowns()
    kP, kt = u.add("P", n), u.add("t", 1, 1)
    P, t = u.expr(kP), u.expr(kt)
    nv = u.size
    c, G, h = _margin_rows(u, kt)
    offs = []
    for F in closed_loops:
        F = np.asarray(F)
        complex_ = np.iscomplexobj(F) and bool(np.any(F.imag != 0))
        offs.append((P @ np.ascontiguousarray(F.real, dtype=float), P @ np.ascontiguousarray(F.imag, dtype=float) if complex_ else None))
    fixed = (_eye(nv, n) - P, P - _times_eye(t, n))

    def build(rho: float) -> _Conic:
        return _Conic(c, G, h, fixed + _margin_blocks(rho * P, offs, t, n))

    return MarginProgram(build, u, kt)


def stein_program(matrices: tuple[np.ndarray, ...]) -> MarginProgram:
    """Common Lyapunov matrix of fixed real matrices in Stein form: ``rho^2 P - M' P M > 0`` for each M.

    For fixed M the Stein inequality is already linear in P, so each block has the order
    m of M instead of the ``2m`` of :func:`lyapunov_program` (whose block form is needed
    only when the gain is an unknown): about 16 times less work per interior-point step
    for the network-level certificates of switching topologies.  Feasible with margin
    > 0 iff ``M' P M < rho^2 P`` for one ``0 < P <= I`` and every M.  The swept value is ``rho``.
    """
    m = matrices[0].shape[0]
    u = _Unknowns()
    kP, kt = u.add("P", m), u.add("t", 1, 1)
    P, t = u.expr(kP), u.expr(kt)
    nv = u.size
    c, G, h = _margin_rows(u, kt)
    grams = [np.asarray(M, dtype=float).T @ P @ np.asarray(M, dtype=float) for M in matrices]
    fixed, tI = (_eye(nv, m) - P, P - _times_eye(t, m)), _times_eye(t, m)

    def build(rho: float) -> _Conic:
        return _Conic(c, G, h, fixed + tuple((rho * rho) * P - gram - tI for gram in grams))

    return MarginProgram(build, u, kt)


class PrivacyObserverProgram:
    """Observer gain for the privacy-aware design: one LMI in ``(P, W = P L)`` per target rate.

    The estimate-difference dynamics of an agent of degree d are
    ``F(d) = (A0 - d A1) - L (C0 - d C1)`` (full order: ``A0 = A``, ``A1 = BK``,
    ``C0 = C``, ``C1 = 0``; reduced order: ``A0 = A11``, ``A1 = B1 K1``, ``C0 = A21``,
    ``C1 = B2 K1``), and ``F(0)`` is the observer error matrix.  With a common P,

    * ``[[P - I, (P F(d) / r)'], [P F(d) / r, P]] >= 0`` at ``d_min`` and ``d_max``
      gives ``rho(F(d)) < r`` on the whole degree interval and
      ``sum_t ||(F(d)/r)^t L||_F^2 <= trace(L' P L)`` (an observability-Gramian bound);
    * ``[[r P, (P F(0))'], [P F(0), r P]] > 0`` gives ``rho(F(0)) < r``;
    * ``[[Z, W'], [W, P]] >= 0`` gives ``Z >= L' P L``.

    Every block is affine in ``(P, W, Z)`` and in d, so the program is convex; it
    minimises ``trace Z``, a smooth surrogate of the impulse-response sum that the
    sound accountant charges (``||M^t L||_1 <= sqrt(n) ||M^t L||_F``).  The result is
    only a candidate: the design is re-certified from its matrices.
    """

    def __init__(self, A0: np.ndarray, A1: np.ndarray, C0: np.ndarray, C1: np.ndarray, degrees: tuple[float, float]):
        n, q = A0.shape[0], C0.shape[0]
        A0, A1 = np.asarray(A0, dtype=float), np.asarray(A1, dtype=float)
        C0, C1 = np.asarray(C0, dtype=float), np.asarray(C1, dtype=float)
        u = _Unknowns()
        self._u = u
        self._kP, self._kW, kZ = u.add("P", n), u.add("W", n, q), u.add("Z", q)
        P, W, Z = u.expr(self._kP), u.expr(self._kW), u.expr(kZ)
        nv = u.size
        G, h = _bounded(u, self._kW)
        c = np.zeros(nv)
        iu, ju = np.triu_indices(q)
        c[u.start(kZ) + np.flatnonzero(iu == ju)] = 1.0  # trace Z
        ends = sorted(set(float(d) for d in degrees))
        # Each end's block is (P F(d) - W G(d)) / r: keep the unscaled off-diagonal, scale per rate.
        offs = [P @ (A0 - d * A1) - W @ (C0 - d * C1) for d in ends]
        eye = _eye(nv, n)
        err = P @ A0 - W @ C0
        gram = _bmat([[Z, W.T], [W, P]])
        cap = _eye(nv, n, VARIABLE_BOUND) - P

        def build(rate: float) -> _Conic:
            blocks = [_bmat([[P - eye, (1.0 / rate) * off.T], [(1.0 / rate) * off, P]]) for off in offs]
            blocks.append(_bmat([[rate * P, err.T], [err, rate * P]]) - _eye(nv, 2 * n, MARGIN_TOL))
            return _Conic(c, G, h, (cap, *blocks, gram))

        self._build = build

    def gain(self, rate: float) -> np.ndarray | None:
        """The surrogate-optimal L for target rate ``rate``, or None when Clarabel proves the LMI infeasible there.

        Raises
        ------
        SolverFailedError
            Clarabel failed (an error, a panic, a status that is neither solved nor
            infeasible, or a singular P): not a proof of infeasibility.
        """
        status, x = solve_conic(self._build(rate), what="privacy-aware observer LMI")
        if status == "infeasible":
            return None
        P, W = self._u.value(self._kP, x), self._u.value(self._kW, x)
        try:
            L = np.linalg.solve(P, W)
        except np.linalg.LinAlgError:
            raise SolverFailedError(explain("privacy-aware observer LMI", "a nonsingular P", "a singular P", _FIX)) from None
        if not np.all(np.isfinite(L)):
            raise SolverFailedError(explain("privacy-aware observer LMI", "a finite L = P^-1 W", "non-finite entries", _FIX))
        return L
