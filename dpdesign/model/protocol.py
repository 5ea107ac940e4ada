"""The protocol one agent runs: its matrices, its estimate, its control and one observer update.

Agent i measures ``y_i(k) = C x_i(k)``, keeps an observer state, broadcasts
``theta_i = xhat_i + eta_i`` and applies ``u_i = K (sum_j a_ij theta_j - d_i xhat_i)``
(eq. (4)).  The observer is the full-order one of eq. (6),

    xhat(k+1) = A xhat(k) + B u(k) + L (y(k) - C xhat(k)),

with error dynamics ``A - L C``, or the reduced-order one of eq. (24) in the coordinates
``xbar = T x = [x1; y]`` of eq. (22), which estimates only the ``n - q`` unmeasured
coordinates ``x1`` from the measured

    ybar(k) = y(k+1) - A22 y(k) - B2 u(k) = A21 x1(k),
    x1hat(k+1) = A11 x1hat(k) + A12 y(k) + B1 u(k) + Lbar (ybar(k) - A21 x1hat(k)),

with error dynamics ``A11 - Lbar A21`` on the (n - q)-dimensional error ``x1 - x1hat``; its
estimate of the whole state is ``[x1hat; y]`` (eq. (25)).  The exact pair losses, the audit and
the simulator's per-equation loop run this one update, so what is verified is what an agent runs;
the simulator's block-product loop runs its block form, :func:`step_blocks`, tested against it.

Arrays are in row-vector layout (a state is the last axis), with any leading axes
(agents, trials, pairs).

References
----------
Zong et al., eqs. (4), (6), (22), (24), (25).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from dpdesign.model.system import ReducedCoordinates, System

__all__ = ["HoldsProtocol", "ProtocolMatrices", "ProtocolSource", "build_protocol_matrices", "protocol_matrices", "protocol_pair",
           "back_map", "estimate", "control", "observer_step", "matmul_rows", "StepBlocks", "step_blocks", "matmul_rows_into",
           "structural_gain", "NEGLIGIBLE_GAIN"]

# Rows per BLAS call in matmul_rows, per entry of the small matrix.
_BLOCK_ENTRIES = 262_144
# Rows per BLAS call in matmul_rows_into: a few per cent of call overhead, a small padded tail.
_FIXED_ROWS = 2048


@dataclass(frozen=True, eq=False)
class ProtocolMatrices:
    """The matrices the agents run, in the coordinates the protocol uses (``xbar = T x`` for reduced).

    Attributes
    ----------
    A, B, C : the plant, ``(Abar, Bbar, [0 I_q])`` for the reduced observer.
    K : consensus gain (acts on the estimate of the whole state).
    L : observer gain, L (n x q) or Lbar ((n - q) x q).
    F : the observer's error dynamics, ``A - L C`` (n x n) or ``A11 - Lbar A21``
        ((n - q) x (n - q)).
    reduced : True for the reduced-order observer.
    p : dimension of the observer state (n for full order, n - q for reduced).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K: np.ndarray
    L: np.ndarray
    F: np.ndarray
    reduced: bool
    p: int


def _plant(system: System, coords: ReducedCoordinates | None) -> tuple[np.ndarray, np.ndarray]:
    return (system.A, system.B) if coords is None else (coords.Abar, coords.Bbar)


def protocol_pair(system: System, coords: ReducedCoordinates | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, back) in the coordinates the protocol runs in; ``back`` maps them to the plant's x.

    ``coords`` is None for the full-order observer (the plant's own coordinates, ``back = I``),
    else the reduced-order coordinates (``Abar, Bbar`` and ``back = T^-1``).
    """
    A, B = _plant(system, coords)
    return A, B, np.eye(system.n) if coords is None else np.linalg.inv(coords.T)


def back_map(back: np.ndarray | None, n: int) -> np.ndarray:
    """The map from the protocol's coordinates to the plant's: ``back`` as a float array, or I_n when None."""
    return np.eye(n) if back is None else np.asarray(back, dtype=float)


class ProtocolSource(Protocol):
    """What this module reads from a design to build its protocol (a :class:`dpdesign.Design` is one).

    This module sits below the design layer and never imports it; any object with these
    attributes describes a protocol.
    """

    @property
    def system(self) -> System: ...

    @property
    def observer(self) -> str:
        """"full" or "reduced"."""

    @property
    def coordinates(self) -> ReducedCoordinates | None:
        """The reduced-order coordinates ``xbar = T x`` (None for the full-order observer)."""

    @property
    def K(self) -> np.ndarray: ...

    @property
    def L(self) -> np.ndarray:
        """L, or Lbar for the reduced observer."""


@runtime_checkable
class HoldsProtocol(Protocol):
    """A design that holds its protocol matrices, built once (a frozen :class:`dpdesign.Design` does)."""

    @property
    def protocol(self) -> ProtocolMatrices: ...


def protocol_matrices(design: ProtocolSource | HoldsProtocol) -> ProtocolMatrices:
    """The matrices of :class:`ProtocolMatrices` for a design: the ones it holds, else built from it.

    A :class:`dpdesign.Design` holds them (``design.protocol``, built once when the frozen design
    is made), so every reader shares one set; any other :class:`ProtocolSource` gets them built
    by :func:`build_protocol_matrices`.
    """
    if isinstance(design, HoldsProtocol):
        return design.protocol
    return build_protocol_matrices(design)


def build_protocol_matrices(design: ProtocolSource) -> ProtocolMatrices:
    """Build the matrices of :class:`ProtocolMatrices` from what a design says.

    Full order: (A, B, C, K, L) as designed.  Reduced: the plant in ``xbar = T x``, ``C = [0 I]``.
    """
    system, K, L = design.system, np.asarray(design.K, float), np.asarray(design.L, float)
    if design.observer == "full":
        return ProtocolMatrices(system.A, system.B, system.C, K, L, system.A - L @ system.C, False, system.n)
    co = design.coordinates
    A, B = _plant(system, co)
    C = np.hstack([np.zeros((co.q, co.p)), np.eye(co.q)])
    return ProtocolMatrices(A, B, C, K, L, co.A11 - L @ co.A21, True, co.p)


def matmul_rows(a: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``a @ M`` over the last axis, as 2-D products over blocks of rows.

    One product over millions of rows with a 2 x 2 matrix makes OpenBLAS start its threads,
    which on a shared machine spin for their turn: 1.6 s instead of 0.04 s was seen for
    (3e6, 2) @ (2, 2).  Blocks below its threading threshold avoid that; rows are independent,
    so the result is the same.
    """
    rows = a.reshape(-1, a.shape[-1])
    out = np.empty((rows.shape[0], M.shape[1]))
    block = max(1024, _BLOCK_ENTRIES // max(1, M.size))
    for start in range(0, rows.shape[0], block):
        np.matmul(rows[start:start + block], M, out=out[start:start + block])
    return out.reshape(a.shape[:-1] + (M.shape[1],))


def estimate(P: ProtocolMatrices, x1hat: np.ndarray, y: np.ndarray) -> np.ndarray:
    """What an agent broadcasts before noise: ``xhat`` (full) or ``[x1hat; y]`` (reduced, eq. (25))."""
    return np.concatenate([x1hat, y], axis=-1) if P.reduced else x1hat


def control(P: ProtocolMatrices, coupling: np.ndarray) -> np.ndarray:
    """``u = K coupling`` with ``coupling = sum_j a_ij theta_j - d_i xhat_i`` (eq. (4))."""
    return matmul_rows(coupling, P.K.T)


def observer_step(P: ProtocolMatrices, x1hat: np.ndarray, y: np.ndarray, y_next: np.ndarray, u: np.ndarray,
                  Bu: np.ndarray | None = None) -> np.ndarray:
    """One observer update from measured outputs: the observer state at k + 1.

    Parameters
    ----------
    P : the protocol's matrices.
    x1hat : (..., p) observer state at k: ``xhat`` (full order) or ``x1hat`` (reduced order).
    y, y_next : (..., q) measured outputs at k and k + 1 (the full-order update reads only y).
    u : (..., r) the agent's input at k.
    Bu : optional (..., n) ``u B'`` when the caller has formed it already (the simulator
        shares it with the plant); it saves a product and changes nothing else.

    Returns
    -------
    (..., p) array.  Full order (eq. (6)): ``(A - L C) xhat + B u + L y``.  Reduced order
    (eq. (24)): ``A11 x1hat + A12 y + B1 u + Lbar (ybar - A21 x1hat)`` with
    ``ybar = y(k+1) - A22 y(k) - B2 u(k)`` formed from the measurements; both have the error dynamics ``P.F``.
    """
    if Bu is None:
        Bu = matmul_rows(u, P.B.T)
    if not P.reduced:
        out = matmul_rows(x1hat, P.F.T)
        out += Bu
        out += matmul_rows(y, P.L.T)
        return out
    p, At = P.p, P.A.T
    ybar = y_next - matmul_rows(y, At[p:, p:]) - Bu[..., p:]
    innovation = ybar - matmul_rows(x1hat, At[:p, p:])
    return matmul_rows(x1hat, At[:p, :p]) + matmul_rows(y, At[p:, :p]) + Bu[..., :p] + matmul_rows(innovation, P.L.T)


@dataclass(frozen=True, eq=False)
class StepBlocks:
    """The protocol step of one agent as one matrix over its row ``[x | e | s | 0]``.

    When every agent measures its own plant (``y = C x``), the closed loop of one agent is
    linear in its state ``x``, its estimation error ``e = x - xhat`` and what the coupling
    contributes, ``s``: ``s = u`` restricted to the inputs K drives (``r`` of them, when
    fewer than n), else ``s = coupling`` (``r = n``), with ``B u = s Bp``.  In the
    row-vector layout::

        x(k+1) = A x + B u                 = x A' + s Bp
        e(k+1) = F e                       = e F'
        v(k+1) = xhat(k+1) Kp              = x(k+1) Kp - e(k+1) Kp[:p]

    The error recursion is the observer's: full order (eq. (6)) ``xhat(k+1) = A xhat + B u
    + L (y - C xhat)`` gives ``e(k+1) = (A - L C) e``; reduced order (eqs. (24), (25)), with
    ``ybar(k) = A21 x1(k)``, gives ``e1(k+1) = (A11 - Lbar A21) e1`` for ``e1 = x1 - x1hat``,
    while the estimate's y part is the measured output (its error is 0); so ``e`` has ``p``
    columns (``p = n`` or ``n - q``) and ``xhat = x - [e, 0]``.  ``v = xhat Kp`` is what
    the coupling needs: ``s_i = sum_j a_ij theta_j Kp - d_i v_i``.  Row layout: ``x`` in
    columns ``[0, n)``, ``e`` in ``[n, n + p)``, ``s`` (on input) or ``v`` (on output) in
    ``[n + p, n + p + r)``, then zero padding up to ``width``.  One product ``row @ M`` is
    the whole step, and the sparse product with the graph has ``r`` columns per trial.

    Attributes
    ----------
    M : (width, width) the step, ``[x | e | v](k+1) = [x | e | s](k) @ M``.
    Kp : (n, r) the map of a broadcast into the coupling: ``K'`` on the driven inputs, or ``I_n``.
    Bp : (r, n) ``B u = s Bp``.
    read : the coordinates of a broadcast the coupling reads (Kp's nonzero rows; a zero
        row multiplies its coordinate by exactly 0).
    n, p, r, width : state, error and coupling dimensions and the row length.
    """

    M: np.ndarray
    Kp: np.ndarray
    Bp: np.ndarray
    read: np.ndarray
    n: int
    p: int
    r: int
    width: int

    @property
    def x(self) -> slice:
        """Columns of the state x."""
        return slice(0, self.n)

    @property
    def e(self) -> slice:
        """Columns of the estimation error e."""
        return slice(self.n, self.n + self.p)

    @property
    def s(self) -> slice:
        """Columns of s (input rows) and of ``v = xhat Kp`` (output rows)."""
        return slice(self.n + self.p, self.n + self.p + self.r)


def _coupling_maps(P: ProtocolMatrices) -> tuple[np.ndarray, np.ndarray]:
    """(Kp, Bp) with ``B K c = (c Kp) Bp`` for a coupling row c: K' on K's nonzero rows when fewer than n, else (I, K'B').

    An input whose row of K is zero is exactly zero (``0 * c = 0``), so dropping it changes no bit.
    """
    n = P.A.shape[0]
    K = structural_gain(P.K)
    # K = 0 keeps one (zero) input, so the coupling has a column
    driven = np.flatnonzero(np.any(K != 0, axis=1)) if np.any(K != 0) else np.arange(1)
    if driven.size < n:
        return np.ascontiguousarray(K[driven].T), np.ascontiguousarray(P.B[:, driven].T)
    return np.eye(n), K.T @ P.B.T


#: Entries of a gain at most this fraction of its largest are structural zeros for the block-product loop.
NEGLIGIBLE_GAIN = float(np.finfo(float).eps)


def structural_gain(K: np.ndarray) -> np.ndarray:
    """K with the entries at most ``NEGLIGIBLE_GAIN max|K|`` set to zero: the structure the simulator exploits.

    A designed gain carries rounding residue (entries of 1e-20 beside 0.2 from the solver's
    arithmetic) where the design is structurally zero.  Such an entry changes ``u = K x`` by at
    most ``eps max|K| ||x||_1``, the size of the rounding of that product itself, so dropping it
    keeps the simulation equal to the per-equation loop to rounding, while the coupling reads
    fewer coordinates and inputs.

    Examples
    --------
    >>> structural_gain(np.array([[0.2, -1e-20], [0.0, 0.05]])).tolist()
    [[0.2, 0.0], [0.0, 0.05]]
    """
    K = np.asarray(K, dtype=float)
    top = float(np.max(np.abs(K))) if K.size else 0.0
    return np.where(np.abs(K) <= NEGLIGIBLE_GAIN * top, 0.0, K)


def step_blocks(P: ProtocolMatrices, width: int | None = None) -> StepBlocks:
    """The :class:`StepBlocks` of the protocol ``P``; ``width`` pads the row (default and minimum: ``n + p + r``)."""
    n, p = P.A.shape[0], P.p
    Kp, Bp = _coupling_maps(P)
    r = Kp.shape[1]
    need = n + p + r
    width = need if width is None else max(int(width), need)
    xs, es, ss = slice(0, n), slice(n, n + p), slice(n + p, need)
    M = np.zeros((width, width))
    M[xs, xs], M[xs, ss] = P.A.T, P.A.T @ Kp
    M[es, es], M[es, ss] = P.F.T, -P.F.T @ Kp[:p]
    M[ss, xs], M[ss, ss] = Bp, Bp @ Kp
    return StepBlocks(M, Kp, Bp, np.flatnonzero(np.any(Kp != 0, axis=1)), n, p, r, width)


def matmul_rows_into(a: np.ndarray, M: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``a @ M`` into ``out`` (2-D, C-ordered), every BLAS call on the same number of rows.

    Blocks stay below OpenBLAS's threading threshold (see :func:`matmul_rows`), and the last
    partial block is padded with zero rows to a full one: each row is then computed by the
    same kernel whatever its position, so the result of a row does not depend on how many
    rows (agents times trials of a chunk) surround it.  Its number of rows (2048, fewer for
    a matrix of more than 128 entries) depends only on ``M``'s size.
    """
    block = min(_FIXED_ROWS, max(64, (_BLOCK_ENTRIES // max(1, M.size)) // 64 * 64))
    rows = a.shape[0]
    full = rows - rows % block
    for start in range(0, full, block):
        np.matmul(a[start:start + block], M, out=out[start:start + block])
    if full < rows:
        pad = np.zeros((block, a.shape[1]))
        pad[: rows - full] = a[full:]
        out[full:] = (pad @ M)[: rows - full]
    return out
