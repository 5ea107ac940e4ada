"""Closed-loop Monte Carlo simulation of a Design, with its own code path.

The simulator reads only the gains, the schedule and the graph from a Design and runs
the protocol as an agent would: plant, observer from measured outputs (full order
eq. (6), or reduced order eq. (24) with ``ybar(k) = y(k+1) - A22 y(k) - B2 u(k)``),
broadcasts ``theta_i = xhat_i + eta_i`` and the control ``u_i = K sum_j a_ij (theta_j -
xhat_i)``.  Arrays are laid out (agents, trials, dim) so one sparse product with the
adjacency couples all agents of all trials; there is no Python loop over agents or
trials in the time loop.  Directed graphs need nothing else: row i of the adjacency
lists agent i's in-neighbours, so ``A_G @ theta`` is what each agent hears.

Switching topologies.  When a graph ``G_sigma(k)`` of a
:class:`~dpdesign.model.switching.SwitchingNetwork` is active at step k, agent i applies
``u_i = K (sum_j a_ij(sigma(k)) theta_j - d_i(sigma(k)) xhat_i)``.  Each trial may follow
its own sequence: per step the trials are sorted by active graph and each graph's
product runs once on its contiguous block (a loop over the s graphs, none over trials
or agents).  The sequences are drawn before the trials are split into chunks, from
their own seed taken from ``rng`` after the noise's, so they do not depend on the
chunking or the executor either; :attr:`Simulation.switching` records them.

Memory.  The noise is drawn step by step, so ``record="stats"`` needs memory for a few
(N, trials, n) arrays plus the (steps + 1, trials) statistics, whatever the horizon.
When that working set would exceed ``max_memory`` the trials are split into chunks run
one after the other (or on an executor), and the per-trial statistics are joined.

Randomness.  All Laplace variates come from one PCG64 stream seeded from ``rng``; the
variate of (step k, trial t, agent i, coordinate d) sits at position
``((k * trials + t) * N + i) * n + d`` of that stream.  A chunk of trials jumps to its
positions (``PCG64.advance``), so the result is bit-identical whatever the chunking and
the executor.  Each variate uses exactly one uniform double (a symmetric inverse-CDF
transform, never rejected), which is what makes the positions exact.  This layout
replaced one stream per agent (drawn all at once, (steps, N, trials, n) in memory):
for the same ``rng`` the noise, hence every trajectory, differs from dpdesign 0.1.0's.

References
----------
Zong et al., eqs. (1), (3), (4), (6), (24), (26).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.sparse as sp

from dpdesign.model.switching import is_graph_list, is_one_graph
from dpdesign.core.errors import DpdesignInputError, explain
from dpdesign.core.parallel import as_executor, run_tasks
from dpdesign.core.validation import as_rng, choice

__all__ = [
    "Simulation",
    "simulate",
    "protocol_matrices",
    "ProtocolMatrices",
    "agent_noise",
    "estimate",
    "observer_step",
    "DEFAULT_MAX_MEMORY",
    "memory_needed",
]

#: Default working-set budget of :func:`simulate`, in bytes (2 GiB).
DEFAULT_MAX_MEMORY = 2 * 1024**3

# (N, trials, n)-sized float arrays alive at once in one time step (states, estimates,
# broadcasts, noise, control, products and temporaries), counted generously.
_ARRAYS_PER_STEP = 16
# Serial runs split trials so one (N, trials, n) array holds about this many floats (1 MiB).
_CACHE_FLOATS = 131_072
# Below this many agents a dense product with the adjacency beats the sparse one.
_DENSE_AGENTS = 64
# 0.5 - 2^-54: shifts the uniforms j 2^-53 onto the symmetric grid (j + 1/2) 2^-53 - 1/2.
_HALF_MINUS = 0.5 - 2.0**-54


@dataclass(frozen=True, eq=False)
class ProtocolMatrices:
    """The matrices the agents run, in the coordinates the protocol uses (xbar for reduced)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K: np.ndarray
    L: np.ndarray
    reduced: bool
    p: int  # estimated dimension (n for full order, n - q for reduced)


def protocol_matrices(design) -> ProtocolMatrices:
    """Full order: (A, B, C, K, L) as designed.  Reduced: the plant in ``xbar = T x``, C = [0 I]."""
    sys_ = design.system
    if design.observer == "full":
        return ProtocolMatrices(sys_.A, sys_.B, sys_.C, design.K, design.L, False, sys_.n)
    co = design.coordinates
    Cbar = np.hstack([np.zeros((co.q, co.p)), np.eye(co.q)])
    return ProtocolMatrices(co.Abar, co.Bbar, Cbar, design.K, design.L, True, co.p)


@dataclass(frozen=True, eq=False)
class Simulation:
    """Result of :func:`simulate`.

    Attributes
    ----------
    x : (steps + 1, N, trials, n) plant states (in xbar = T x for the reduced observer),
        or None when ``record="stats"``; only the agents in ``agents`` when given.
    xhat : (steps + 1, N, trials, n) estimates ``[x1hat; y]`` / ``xhat``, or None.
    theta : (steps, N, trials, n) broadcasts, or None.
    consensus_ms : (steps + 1,) mean over trials of ``sum_i ||x_i - mean_j x_j||^2``.
    observer_ms : (steps + 1,) mean over trials of ``sum_i ||x_i - xhat_i||^2``.
    consensus_final : (trials,) ``sum_i ||x_i - mean x||^2`` at the last step, per run.
    consensus_trials : (steps + 1, trials) the same quantity at every step.
    observer_trials : (steps + 1, trials) ``sum_i ||x_i - xhat_i||^2`` per run.
    chunks : number of trial chunks the run was split into.
    switching : (trials, steps) read-only graph indices ``sigma(k)`` of each run (step k
        used graph ``switching[t, k]``), or None for a fixed graph.
    graphs : the graphs ``switching`` indexes (a SwitchingNetwork), or None.

    The consensus statistic measures the deviation from the plain network mean
    ``(1/N) sum_j x_j`` on every graph, directed and switching ones included: it is zero
    exactly at agreement, whatever value the agents agree on.
    """

    x: np.ndarray | None
    xhat: np.ndarray | None
    theta: np.ndarray | None
    consensus_ms: np.ndarray
    observer_ms: np.ndarray
    consensus_final: np.ndarray
    consensus_trials: np.ndarray
    observer_trials: np.ndarray | None = None
    chunks: int = 1
    switching: np.ndarray | None = None
    graphs: Any = None


# Rows per BLAS call in _mm, per entry of the small matrix.
_BLOCK_ENTRIES = 262_144


def _mm(a: np.ndarray, M: np.ndarray) -> np.ndarray:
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


def observer_step(P: ProtocolMatrices, x1hat: np.ndarray, y: np.ndarray, y_next: np.ndarray, u: np.ndarray) -> np.ndarray:
    """One observer update from measured outputs (row-vector layout, any leading axes).

    Full order (eq. (6)): ``xhat+ = A xhat + B u + L (y - C xhat)``.  Reduced order
    (eq. (24)): ``x1hat+ = A11 x1hat + A12 y + B1 u + Lbar (ybar - A21 x1hat)`` with
    ``ybar = y(k+1) - A22 y(k) - B2 u(k)`` formed from the measurements.
    """
    At, Bt, Lt = P.A.T, P.B.T, P.L.T
    if not P.reduced:
        return _mm(x1hat, At) + _mm(u, Bt) + _mm(y - _mm(x1hat, P.C.T), Lt)
    p = P.p
    ybar = y_next - _mm(y, At[p:, p:]) - _mm(u, Bt[:, p:])
    return _mm(x1hat, At[:p, :p]) + _mm(y, At[p:, :p]) + _mm(u, Bt[:, :p]) + _mm(ybar - _mm(x1hat, At[:p, p:]), Lt)


def _remove_agreement(P: ProtocolMatrices, x: np.ndarray, y: np.ndarray, x1hat: np.ndarray, Ct: np.ndarray):
    """Subtract the network average of the states (and the matching observer states).

    "Every agent at xbar(k) with an exact estimate and no noise" solves the closed loop
    (its inputs are zero), so by superposition subtracting it leaves every disagreement
    and every estimation error unchanged.  It keeps them above the rounding level: with
    an unstable A the average grows like rho(A)^k and, unremoved, the disagreement became
    a difference of numbers that large (seen: a floor rising from 1e-20 at k = 65 with
    rho(A) = 1.2, and from 5e-6 at k = 270 with rho(A) = 1.09).
    """
    mean = x.mean(axis=0, keepdims=True)
    # x1hat estimates xbar1 (reduced order) or x (full order): its exact value is the mean's first p entries
    return x - mean, y - _mm(mean, Ct), x1hat - mean[..., : P.p]


# --------------------------------------------------------------------------- noise stream


def _laplace_in_place(u: np.ndarray) -> np.ndarray:
    """Standard Laplace variates from uniforms ``u = j 2^-53`` (one each, never rejected).

    ``w = u - 1/2 + 2^-54`` takes the values ``(j + 1/2) 2^-53 - 1/2``, symmetric about 0 and
    never 0 or +-1/2, so ``sign(w) * -log(1 - 2|w|)`` is finite; every step is exact
    except the logarithm.
    """
    u -= _HALF_MINUS
    mag = np.abs(u)
    mag *= -2.0
    np.log1p(mag, out=mag)
    return np.copysign(mag, u, out=mag)


class _NoiseStream:
    """The Laplace variates of trials [t0, t1) of a run, one step at a time."""

    def __init__(self, entropy: int, N: int, n: int, trials: int, t0: int, t1: int):
        self._bits = np.random.PCG64(np.random.SeedSequence(entropy))
        self._gen = np.random.Generator(self._bits)
        self._shape = (t1 - t0, N, n)
        self._skip = (trials - (t1 - t0)) * N * n
        if t0:
            self._bits.advance(t0 * N * n)

    def next(self) -> np.ndarray:
        """Standard Laplace variates of the next step, laid out (N, t1 - t0, n) (C order)."""
        Tc, N, n = self._shape
        drawn = _laplace_in_place(self._gen.random(self._shape))
        if self._skip:
            self._bits.advance(self._skip)
        # Transposing (trials, agents) with each agent's n coordinates as one opaque item is
        # an order of magnitude faster than numpy's strided float transpose for small n.
        items = drawn.view(np.dtype((np.void, 8 * n))).reshape(Tc, N)
        return np.ascontiguousarray(items.T).view(np.float64).reshape(N, Tc, n)


def agent_noise(design, steps: int, trials: int, rng) -> np.ndarray:
    """The Laplace noise (steps, N, trials, n) that :func:`simulate` adds, ``b_i(k) = c_i g_i^k``.

    ``rng`` contributes one draw of entropy, as in :func:`simulate` after the initial
    states; the whole array is in memory, so this is for small runs and tests.
    """
    gen = as_rng(rng)
    N, n = design.network.N, protocol_matrices(design).A.shape[0]
    stream = _NoiseStream(int(gen.integers(2**63)), N, n, trials, 0, trials)
    out = np.empty((steps, N, trials, n))
    for k in range(steps):
        out[k] = stream.next() * (design.c * design.g**k)[:, None, None]
    return out


# --------------------------------------------------------------------------- one chunk of trials


@dataclass(frozen=True, eq=False)
class _Chunk:
    """Everything one chunk of trials needs (picklable, for process and cluster executors)."""

    P: ProtocolMatrices
    adjacency: Any
    degrees: np.ndarray
    c: np.ndarray
    g: np.ndarray
    x0: np.ndarray
    entropy: int
    trials: int
    t0: int
    t1: int
    steps: int
    keep: bool
    agents: np.ndarray | None
    outputs: np.ndarray | None
    output_offset: Callable | None
    recentre: bool
    # Switching: one adjacency per graph, the (s, N) degree table and the chunk's (Tc, steps)
    # graph indices ((1, steps) when every trial follows the same sequence).
    adjacencies: tuple | None = None
    degree_table: np.ndarray | None = None
    sequence: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class _Partial:
    t0: int
    t1: int
    cons: np.ndarray
    obs: np.ndarray
    xs: np.ndarray | None
    hs: np.ndarray | None
    ths: np.ndarray | None


def _per_trial_squares(a: np.ndarray) -> np.ndarray:
    """``sum_{i, d} a[i, t, d]^2`` for each trial t (summed over agents first: a fast inner loop)."""
    flat = a.reshape(a.shape[0], -1)
    return np.einsum("ij,ij->j", flat, flat).reshape(a.shape[1], a.shape[2]).sum(axis=1)


def _run_chunk(job: _Chunk, tick: Callable[[], None] | None = None) -> _Partial:
    """Simulate trials [t0, t1): per-trial statistics and, if kept, the recorded arrays."""
    P, N, Tc, steps = job.P, job.x0.shape[0], job.t1 - job.t0, job.steps
    n = P.A.shape[0]
    adj, deg = job.adjacency, job.degrees[:, None, None]
    At, Bt, Ct, Kt, Lt = P.A.T, P.B.T, P.C.T, P.K.T, P.L.T
    ALCt = (P.A - P.L @ P.C).T
    noise = _NoiseStream(job.entropy, N, n, job.trials, job.t0, job.t1)
    sel = slice(None) if job.agents is None else job.agents
    Na = N if job.agents is None else len(job.agents)
    xs = np.empty((steps + 1, Na, Tc, n)) if job.keep else None
    hs = np.empty((steps + 1, Na, Tc, n)) if job.keep else None
    ths = np.empty((steps, Na, Tc, n)) if job.keep else None
    cons = np.empty((steps + 1, Tc))
    obs = np.empty((steps + 1, Tc))

    def measured(xk: np.ndarray, k: int) -> np.ndarray:
        if job.outputs is None:
            y = _mm(xk, Ct)
        else:
            y = np.broadcast_to(job.outputs[k][:, None, :], (N, Tc, Ct.shape[1]))
        return y if job.output_offset is None else y + np.asarray(job.output_offset(k), float)[:, None, :]

    x = np.empty((N, Tc, n))
    x[:] = job.x0[:, None, :]
    x1hat = np.zeros((N, Tc, P.p))
    y = measured(x, 0)
    for k in range(steps + 1):
        xhat = estimate(P, x1hat, y)
        # once recentred, x is its own deviation from the network mean (up to rounding)
        dev = x if job.recentre and k else x - x.mean(axis=0, keepdims=True)
        cons[k] = _per_trial_squares(dev)
        obs[k] = _per_trial_squares(x - xhat)
        if job.keep:
            xs[k], hs[k] = x[sel], xhat[sel]
        if tick is not None:
            tick()
        if k == steps:
            break
        theta = noise.next()
        theta *= (job.c * job.g**k)[:, None, None]
        theta += xhat
        if job.keep:
            ths[k] = theta[sel]
        if job.sequence is None:
            heard = (adj @ theta.reshape(N, -1)).reshape(N, Tc, n) - deg * xhat
        else:
            heard = _switched_coupling(job, k, theta, xhat)
        u = _mm(heard, Kt)
        uB = _mm(u, Bt)
        x_next = _mm(x, At)
        x_next += uB
        y_next = measured(x_next, k + 1)
        if P.reduced:
            x1hat = observer_step(P, x1hat, y, y_next, u)
        else:  # eq. (6): xhat+ = (A - LC) xhat + B u + L y, sharing B u with the plant
            x1hat = _mm(x1hat, ALCt)
            x1hat += uB
            x1hat += _mm(y, Lt)
        x, y = x_next, y_next
        if job.recentre:
            x, y, x1hat = _remove_agreement(P, x, y, x1hat, Ct)
    return _Partial(job.t0, job.t1, cons, obs, xs, hs, ths)


def _switched_coupling(job: _Chunk, k: int, theta: np.ndarray, xhat: np.ndarray) -> np.ndarray:
    """``sum_j a_ij(sigma_t(k)) theta_j - d_i(sigma_t(k)) xhat_i`` for every agent i and trial t.

    Trials are sorted by their active graph once, so each graph multiplies one contiguous
    block; the degrees come from the table by one gather.
    """
    N, Tc, n = theta.shape
    col = job.sequence[:, k]
    if col.size == 1:  # every trial on the same graph
        l = int(col[0])
        out = (job.adjacencies[l] @ theta.reshape(N, -1)).reshape(N, Tc, n)
        out -= job.degree_table[l][:, None, None] * xhat
        return out
    order = np.argsort(col, kind="stable")
    bounds = np.concatenate([[0], np.cumsum(np.bincount(col, minlength=len(job.adjacencies)))])
    sorted_theta = theta[:, order]
    heard = np.empty_like(sorted_theta)
    for l, adj in enumerate(job.adjacencies):
        a, b = int(bounds[l]), int(bounds[l + 1])
        if b > a:
            heard[:, a:b] = (adj @ sorted_theta[:, a:b].reshape(N, -1)).reshape(N, b - a, n)
    out = np.empty_like(heard)
    out[:, order] = heard
    out -= job.degree_table[col].T[:, :, None] * xhat
    return out


# --------------------------------------------------------------------------- checks at the door


def _count(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise DpdesignInputError(explain(name, f"an integer >= {minimum}", repr(value)[:60], f"Pass {name} as a whole number >= {minimum}."))
    return int(value)


def _finite_array(name: str, value: Any, shape: tuple[int, ...], meaning: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise DpdesignInputError(explain(name, f"a numeric array of shape {shape} ({meaning})", type(value).__name__,
                                         f"Pass {name} as a numpy array of shape {shape}.")) from None
    if arr.shape != shape:
        raise DpdesignInputError(explain(name, f"shape {shape} ({meaning})", f"shape {arr.shape}", f"Pass {name} with shape {shape}."))
    if not np.all(np.isfinite(arr)):
        raise DpdesignInputError(explain(name, "finite entries", "NaN or inf", f"Replace the NaN/inf entries of {name}."))
    arr.setflags(write=False)
    return arr


def _check_design(design: Any) -> None:
    from dpdesign.design.result import Design

    if not isinstance(design, Design):
        raise DpdesignInputError(explain("design", "a dpdesign.Design (from design_gains or analyze)", type(design).__name__,
                                         "Build one with dpdesign.design_gains(A, B, C, graph, eps_star) or dpdesign.analyze(...)."))


def _gib(nbytes: float) -> str:
    return f"{nbytes / 1024**3:.3g} GiB"


def _physical_memory() -> float:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # not a POSIX system: no check
        return float("inf")


def memory_needed(N: int, n: int, trials: int, steps: int, *, record: str = "stats", agents: int | None = None) -> tuple[float, float]:
    """Bytes of (working set per trial, kept results) for a run of :func:`simulate`.

    The working set is ``_ARRAYS_PER_STEP`` arrays of (N, n) floats per trial; the kept
    results are the two (steps + 1, trials) statistics and, for ``record="all"``, the
    three (steps + 1, agents, trials, n) arrays.
    """
    per_trial = 8.0 * _ARRAYS_PER_STEP * N * n
    kept = 8.0 * 2 * (steps + 1) * trials
    if record == "all":
        kept += 8.0 * 3 * (steps + 1) * (N if agents is None else agents) * trials * n
    return per_trial, kept


def _plan_chunks(per_trial: float, kept: float, trials: int, max_memory: float, chunks: int | None, pool: Any) -> int:
    """Number of trial chunks: as few as the budget allows, at least a few per worker on an executor."""
    if kept > _physical_memory():
        raise DpdesignInputError(explain(
            "steps, trials", f"results that fit in this machine's {_gib(_physical_memory())} of memory",
            f"{_gib(kept)} needed for the kept statistics and arrays",
            "Use record='stats', fewer steps or trials, or record a few agents with agents=[...]."))
    fit = int(max_memory // per_trial)
    if fit < 1:
        raise DpdesignInputError(explain("max_memory", f"at least {_gib(per_trial)} (one trial's working set)",
                                         f"{_gib(max_memory)}", f"Pass max_memory >= {int(np.ceil(per_trial))} bytes."))
    needed = -(-trials // fit)
    if chunks is None and pool is not None:
        chunks = 2 * int(getattr(pool, "_max_workers", 0) or 4)
    elif chunks is None:  # serial: arrays of about _CACHE_FLOATS stay in cache (a third faster at 10^4 agents)
        chunks = -(-trials // max(1, _CACHE_FLOATS // (per_trial / (8.0 * _ARRAYS_PER_STEP))))
    return int(min(trials, max(needed, chunks)))


def _is_switching(obj: Any) -> bool:
    from dpdesign.model.switching import SwitchingNetwork

    return isinstance(obj, SwitchingNetwork)


def _index_array(value: Any, steps: int, trials: int, count: int) -> np.ndarray:
    """Graph indices of shape (steps,) or (trials, steps) in 0..count-1, as (1 or trials, steps)."""
    arr = np.asarray(value)
    fix = f"Pass one graph index in 0..{count - 1} per step: shape ({steps},) or ({trials}, {steps})."
    if arr.dtype.kind not in "iu" or arr.shape not in ((steps,), (trials, steps)):
        raise DpdesignInputError(explain("switching", f"integer graph indices of shape ({steps},) or ({trials}, {steps})",
                                         f"dtype {arr.dtype}, shape {arr.shape}", fix))
    if arr.size and (arr.min() < 0 or arr.max() >= count):
        raise DpdesignInputError(explain("switching", f"graph indices in 0..{count - 1} ({count} graphs)",
                                         f"indices from {arr.min()} to {arr.max()}", fix))
    return arr.reshape(-1, steps)


def _check_graphs(graphs: Any, N: int) -> Any:
    from dpdesign.core.errors import GraphError
    from dpdesign.model.switching import as_switching_network

    try:
        sw = as_switching_network(graphs)
    except (DpdesignInputError, GraphError) as exc:
        raise DpdesignInputError(explain("switching", "graphs over the design's agents (a SwitchingNetwork or a list of graphs)",
                                         str(exc)[:200], "Build them with dpdesign.model.switching.as_switching_network([G1, G2, ...]).")) from None
    if sw.N != N:
        raise DpdesignInputError(explain("switching", f"graphs over the design's N = {N} agents", f"graphs of {sw.N} agents",
                                         "Switch among graphs over the same agents as the design."))
    return sw


def _switching_plan(design: Any, switching: Any, steps: int, trials: int) -> tuple[Any, np.ndarray | None]:
    """(graphs, indices): the SwitchingNetwork and the given (1 or trials, steps) indices, or None to draw them.

    Without given indices the run uses the graphs' own signal, chain or uniform draws;
    a fixed design with ``switching=None`` gives ``(None, None)``.
    """
    own = design.network if _is_switching(design.network) else None
    N = design.network.N
    if switching is None:
        return own, None
    if isinstance(switching, tuple) and len(switching) == 2 and not is_one_graph(switching[1]):
        sw = _check_graphs(switching[0], N)
        return sw, _index_array(switching[1], steps, trials, sw.count)
    if _is_switching(switching) or is_graph_list(switching):
        return _check_graphs(switching, N), None
    if is_one_graph(switching):
        # one graph is not indices (a networkx graph iterates over its integer nodes)
        raise DpdesignInputError(explain("switching", "None, graph indices, a SwitchingNetwork or a list of graphs, or (graphs, indices)",
                                         f"one graph ({type(switching).__name__})",
                                         "Pass switching=[G1, G2, ...] to switch among graphs; a fixed graph needs its own design."))
    if own is None:
        try:
            indices = np.asarray(switching).dtype.kind in "iu"
        except (TypeError, ValueError):
            indices = False
        found = "graph indices without graphs (the design has one fixed graph)" if indices else type(switching).__name__
        raise DpdesignInputError(explain("switching", "None, a SwitchingNetwork over the design's agents, or (graphs, indices)",
                                         found, "Pass switching=as_switching_network([G1, G2], signal=[...]) or "
                                                "switching=(graphs, indices) with indices of shape (steps,) or (trials, steps)."))
    return own, _index_array(switching, steps, trials, own.count)


def _adjacency_for_products(adj: Any, N: int) -> Any:
    return adj.toarray() if N <= _DENSE_AGENTS else sp.csr_array(adj)


# --------------------------------------------------------------------------- simulate


def simulate(design, *, steps: int = 100, trials: int = 100, rng=None, x0: np.ndarray | None = None,
             record: str = "all", output_offset: Callable | None = None, outputs: np.ndarray | None = None,
             progress: bool = False, max_memory: float = DEFAULT_MAX_MEMORY, executor: Any = None,
             chunks: int | None = None, agents: Sequence[int] | None = None, switching: Any = None) -> Simulation:
    """Simulate the closed loop of ``design``, on a fixed, directed or switching graph.

    Parameters
    ----------
    design : Design
        From :func:`~dpdesign.design_gains` or :func:`~dpdesign.analyze`.
    steps, trials : int
        Horizon (>= 1) and number of Monte Carlo runs (>= 1).
    rng : None, int, SeedSequence or Generator
        Reproducible noise and initial states.
    x0 : (N, n) array, optional
        Initial states (xbar coordinates for reduced); default N(0, I), the same in every
        run.  The observers start at zero (``xhat(0) = 0``, ``x1hat(0) = 0``).
    record : {"all", "stats"}
        "all" returns the arrays; "stats" keeps only running statistics (memory
        independent of ``steps``) and, when the plant closes the loop, removes the
        agreement trajectory each step, which changes no statistic in exact arithmetic
        and keeps them above the rounding level for unstable A.
    output_offset : callable ``k -> (N, q)``, optional
        Added to the *measured* outputs (runs in process; not sent to an executor's workers
        unless it pickles).
    outputs : (steps + 1, N, q) array, optional
        Exogenous output trajectory: the mechanism (observers, controllers, noise) runs on
        these data instead of the plant's outputs, which is the setting of the privacy
        definition (y is the database).
    progress : bool
        Show a tqdm bar over the time steps (serial runs).
    max_memory : float
        Working-set budget in bytes (default 2 GiB); trials are split into chunks that fit.
    executor : None, concurrent.futures.Executor or dask.distributed.Client
        Runs the chunks; default serial in process.  The result does not depend on it.
    chunks : int, optional
        Number of trial chunks (at least the budget's); default: serially, chunks whose
        (N, trials, n) arrays hold about 1 MiB (cache-sized), on an executor 2 per worker.
        The result does not depend on it.
    agents : sequence of int, optional
        With ``record="all"``, record only these agents (the statistics still cover all).
    switching : None, SwitchingNetwork, int array or (graphs, int array), optional
        The graph active at each step.  None: the design's own graph; a design whose
        ``network`` is a SwitchingNetwork switches by its signal, its Markov chain or
        uniformly at random (independently per trial).  A SwitchingNetwork (or a list of
        graphs) over the design's N agents: switch among its graphs the same way.  Integer indices of shape
        (steps,) (every trial) or (trials, steps) (one sequence per trial): into the
        design's own graphs (switching designs only).  ``(graphs, indices)``: indices into
        the given graphs (a SwitchingNetwork or a list of graphs), for any design.  Drawn
        sequences are reproducible from ``rng`` and independent of chunks and executors.

    Returns
    -------
    Simulation

    Raises
    ------
    DpdesignInputError
        A bad argument (a switching set over other agents, indices out of range or of the
        wrong shape, indices without graphs for a fixed design), or results that cannot fit
        in memory (the message gives the size).

    Examples
    --------
    >>> import dpdesign as dp
    >>> from dpdesign.examples import example1
    >>> ex = example1()
    >>> d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    >>> s = simulate(d, steps=50, trials=20, rng=0, record="stats")
    >>> bool(s.consensus_ms[-1] < s.consensus_ms[0])
    True
    >>> import networkx as nx
    >>> from dpdesign.model.switching import as_switching_network
    >>> sw = as_switching_network([ex.graph, nx.complete_graph(10)])
    >>> s = simulate(d, steps=5, trials=3, rng=0, record="stats", switching=sw)
    >>> s.switching.shape
    (3, 5)
    """
    _check_design(design)
    steps, trials = _count("steps", steps, 1), _count("trials", trials, 1)
    record = choice("record", record, ("all", "stats"))
    gen = as_rng(rng)
    if not (isinstance(max_memory, (int, float, np.integer, np.floating)) and not isinstance(max_memory, bool)
            and np.isfinite(max_memory) and max_memory > 0):
        raise DpdesignInputError(explain("max_memory", "a positive number of bytes", repr(max_memory)[:60], "Pass e.g. max_memory=2 * 1024**3."))
    if chunks is not None:
        chunks = _count("chunks", chunks, 1)
    if output_offset is not None and not callable(output_offset):
        raise DpdesignInputError(explain("output_offset", "None or a callable k -> (N, q) array", type(output_offset).__name__,
                                         "Pass a function of the step, e.g. lambda k: offsets[k]."))
    pool = as_executor(executor)
    P = protocol_matrices(design)
    N, n, q = design.network.N, P.A.shape[0], P.C.shape[0]
    if x0 is not None:
        x0 = _finite_array("x0", x0, (N, n), "one initial state per agent")
    if outputs is not None:
        outputs = _finite_array("outputs", outputs, (steps + 1, N, q), "one output per step and agent")
    if agents is not None:
        idx = np.asarray(agents)
        if idx.ndim != 1 or idx.size == 0 or idx.dtype.kind not in "iu" or idx.min() < 0 or idx.max() >= N:
            raise DpdesignInputError(explain("agents", f"a non-empty list of agent indices in 0..{N - 1}", repr(agents)[:60],
                                             "Pass e.g. agents=[0] to record agent 0 only."))
        agents = idx.astype(np.intp)
    graphs, given = _switching_plan(design, switching, steps, trials)
    per_trial, kept = memory_needed(N, n, trials, steps, record=record, agents=None if agents is None else len(agents))
    if graphs is not None:
        kept += float(trials * steps * np.dtype(_index_dtype(graphs.count)).itemsize)  # the recorded sequences
    n_chunks = _plan_chunks(per_trial, kept, trials, float(max_memory), chunks, pool)

    start = gen.standard_normal((N, n)) if x0 is None else x0
    entropy = int(gen.integers(2**63))
    sequence = None
    if graphs is not None:
        # drawn after the noise's entropy, so fixed-graph runs keep their streams
        seed = int(gen.integers(2**63))
        sequence = _sequence(graphs, given, steps, trials, seed)
        adjacencies = tuple(_adjacency_for_products(net.adjacency, N) for net in graphs.graphs)
        table = np.asarray(graphs.degree_table, float)
        adj, degrees = adjacencies[0], table[0]
    else:
        adjacencies = table = None
        adj, degrees = _adjacency_for_products(design.network.adjacency, N), np.asarray(design.network.degrees, float)
    # With only statistics kept and the plant closing the loop, the agreement trajectory can be
    # removed each step (see _remove_agreement); exogenous outputs pin the absolute states.
    keep = record == "all"
    recentre = not keep and outputs is None and output_offset is None
    bounds = np.linspace(0, trials, n_chunks + 1).round().astype(int)
    jobs = [_Chunk(P, adj, degrees, np.asarray(design.c, float), np.asarray(design.g, float),
                   start, entropy, trials, int(a), int(b), steps, keep, agents, outputs, output_offset, recentre,
                   adjacencies, table, None if sequence is None else (sequence if sequence.shape[0] == 1 else sequence[a:b]))
            for a, b in zip(bounds[:-1], bounds[1:])]
    parts = _run_jobs(jobs, pool, progress, steps)
    sim = _assemble(parts, steps, trials, keep, n_chunks)
    if sequence is None:
        return sim
    # a read-only view: a shared sequence stays one row in memory
    return replace(sim, switching=np.broadcast_to(sequence, (trials, steps)), graphs=graphs)


def _index_dtype(count: int) -> type:
    """The smallest unsigned integer type holding graph indices 0..count-1 (the sequences are trials x steps)."""
    return np.uint8 if count <= 256 else (np.uint16 if count <= 65536 else np.intp)


def _sequence(graphs: Any, given: np.ndarray | None, steps: int, trials: int, seed: int) -> np.ndarray:
    """(1 or trials, steps) graph indices: given ones, the graphs' cycled signal, or per-trial draws from ``seed``."""
    dtype = _index_dtype(graphs.count)
    if given is not None:
        return np.ascontiguousarray(given, dtype=dtype)
    if graphs.signal is not None:  # the same for every trial
        return np.resize(np.asarray(graphs.signal, dtype), steps)[None]
    return np.ascontiguousarray(graphs.sequence(steps, rng=np.random.default_rng(seed), trials=trials), dtype=dtype)


def _run_jobs(jobs: list[_Chunk], pool: Any, progress: bool, steps: int) -> list[_Partial]:
    if pool is not None:
        return run_tasks(_run_chunk, [(job,) for job in jobs], pool)
    if not progress:
        return [_run_chunk(job) for job in jobs]
    from tqdm.auto import tqdm

    with tqdm(total=len(jobs) * (steps + 1), desc="simulate", unit="step", leave=False) as bar:
        return [_run_chunk(job, bar.update) for job in jobs]


def _assemble(parts: list[_Partial], steps: int, trials: int, keep: bool, n_chunks: int) -> Simulation:
    """Join the chunks' per-trial results; every mean is taken here, over all trials at once."""
    cons = np.empty((steps + 1, trials))
    obs = np.empty((steps + 1, trials))
    first = parts[0]
    xs = np.empty(first.xs.shape[:2] + (trials,) + first.xs.shape[3:]) if keep else None
    hs = np.empty(first.hs.shape[:2] + (trials,) + first.hs.shape[3:]) if keep else None
    ths = np.empty(first.ths.shape[:2] + (trials,) + first.ths.shape[3:]) if keep else None
    for part in parts:
        cons[:, part.t0:part.t1], obs[:, part.t0:part.t1] = part.cons, part.obs
        if keep:
            xs[:, :, part.t0:part.t1], hs[:, :, part.t0:part.t1], ths[:, :, part.t0:part.t1] = part.xs, part.hs, part.ths
    return Simulation(xs, hs, ths, cons.mean(axis=1), obs.mean(axis=1), cons[-1].copy(), cons, obs, n_chunks)
