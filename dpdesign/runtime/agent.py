"""One agent of the protocol as a state machine with no I/O of its own (sans-I/O, in the style of h11).

A transport drives an :class:`Agent` through each step k:

1. ``theta = agent.broadcast()``: ``theta_i(k) = xhat_i(k) + eta_i(k)`` (eq. (3)), to send to
   its out-neighbours (None once the noise's horizon is reached);
2. ``u = agent.control(heard)``: from the broadcasts it heard from its in-neighbours,
   ``u_i(k) = K (sum_j a_ij theta_j(k) - d_i xhat_i(k))`` (eq. (4)), to apply to its plant;
3. ``agent.advance(y)``: the plant's new measurement ``y_i(k + 1)``; the observer steps
   (eq. (6) or (24)) and the agent moves to step k + 1.

The estimate, control and observer update are those of :mod:`dpdesign.model.protocol`, the
ones :func:`dpdesign.simulate` runs.  A link that delivered nothing in a step is down for that
step: the agent couples over the links it heard, with the degree they sum to (a row of the
Laplacian of the graph that was up), and :meth:`Agent.control` records which in-neighbours
were missing, since privacy and consensus are certified only for the design's graph.

References
----------
Zong et al., eqs. (3), (4), (6), (24), (25).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from dpdesign.core.errors import DpdesignInputError, explain
from dpdesign.core.validation import integer
from dpdesign.design.result import check_design
from dpdesign.model.protocol import control, estimate, observer_step, protocol_matrices
from dpdesign.model.switching import SwitchingNetwork
from dpdesign.runtime.noise import Schedule, SecureNoise, SimulationNoise

__all__ = ["Agent"]


class Agent:
    """The state machine of agent ``i`` of ``design``: observer, control law, noise schedule, in-neighbours.

    Parameters
    ----------
    design : Design
        A design on one fixed graph (undirected or directed).
    i : int
        The agent's index, 0 <= i < N.
    noise : SimulationNoise or SecureNoise
        The noise it adds to its broadcasts (:mod:`dpdesign.runtime.noise`).

    Attributes
    ----------
    i : the agent's index.
    k : the current step.
    in_neighbours : the agents it hears, ascending.
    weights : (len(in_neighbours),) the weights ``a_ij`` of those links.
    degree : its in-degree ``d_i`` in the design's graph.
    horizon : the step from which it broadcasts nothing (None: never stops).
    epsilon_i : its deployed epsilon: the design's plus the grid's charge for secure noise,
        infinite for the replayable simulation noise.
    missing : one ``(k, (j, ...))`` per step in which links from in-neighbours were down.

    Examples
    --------
    >>> import dpdesign as dp
    >>> from dpdesign.examples import example1
    >>> from dpdesign.runtime.noise import SimulationNoise
    >>> ex = example1()
    >>> d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    >>> a = Agent(d, 0, noise=SimulationNoise(entropy=1))
    >>> a.start(y0=[0.5])
    >>> theta = a.broadcast()
    >>> u = a.control({j: theta for j in a.in_neighbours})  # as if every neighbour agreed with it
    >>> a.advance([0.4])
    >>> a.k, u.shape
    (1, (2,))
    """

    def __init__(self, design: Any, i: int, *, noise: SimulationNoise | SecureNoise):
        check_design(design)
        network = design.network
        if isinstance(network, SwitchingNetwork):
            raise DpdesignInputError(explain("design", "a design on one fixed graph", "a switching design",
                                             "Deploy a design of design_gains on one graph; switching fleets are not run by the runtime."))
        N = network.N
        self.i = integer("i", i, minimum=0, maximum=N - 1, fix=f"Pass an agent index in 0..{N - 1}.")
        if not isinstance(noise, (SimulationNoise, SecureNoise)):
            raise DpdesignInputError(explain("noise", "SimulationNoise(entropy) or SecureNoise(steps)", type(noise).__name__,
                                             "Pass noise=SecureNoise(steps) to deploy."))
        self.P = protocol_matrices(design)
        adj = network.adjacency
        lo, hi = int(adj.indptr[self.i]), int(adj.indptr[self.i + 1])
        order = np.argsort(adj.indices[lo:hi], kind="stable")
        self.in_neighbours = tuple(int(j) for j in adj.indices[lo:hi][order])
        self.weights = np.asarray(adj.data[lo:hi], float)[order]
        self.degree = float(network.degrees[self.i])
        n = self.P.A.shape[0]
        schedule = Schedule(self.i, N, n, np.asarray(design.c, float), np.asarray(design.g, float),
                            np.asarray(design.epsilon_i, float), design.noise_start)
        self._sampler = noise.for_agent(schedule)
        self.horizon = self._sampler.horizon
        design_eps = float(design.epsilon_i[self.i])
        self.epsilon_i = design_eps + self._sampler.charge if self._sampler.certified else float("inf")
        self.k = 0
        self.missing: list[tuple[int, tuple[int, ...]]] = []
        self._x1hat = np.zeros(self.P.p)
        self._y: np.ndarray | None = None
        self._theta: np.ndarray | None = None
        self._u: np.ndarray | None = None

    # -- the three events of a step -------------------------------------------------------------

    def start(self, y0: Any) -> None:
        """Begin at step 0 with the measurement ``y_i(0)``; the observer starts at zero (as in simulate)."""
        self._y = self._measurement(y0)
        self.k, self._x1hat = 0, np.zeros(self.P.p)
        self._theta = self._u = None
        self.missing = []

    @property
    def xhat(self) -> np.ndarray:
        """The estimate of the whole state, ``xhat`` or ``[x1hat; y]`` (eq. (25))."""
        self._started()
        return estimate(self.P, self._x1hat, self._y)

    @property
    def broadcasting(self) -> bool:
        """False from the noise's horizon on: the agent sends nothing and applies no coupling."""
        return self.horizon is None or self.k < self.horizon

    def broadcast(self) -> np.ndarray | None:
        """``theta_i(k) = xhat_i(k) + eta_i(k)``: the same array however often asked within a step."""
        self._started()
        if not self.broadcasting:
            return None
        if self._theta is None:
            self._theta = self._sampler.theta(self.k, self.xhat)
        return self._theta.copy()

    def control(self, heard: Mapping[int, Any]) -> np.ndarray:
        """``u_i(k)`` from the broadcasts heard this step, ``{j: theta_j(k)}`` (non-neighbours are ignored).

        Links that delivered nothing are down for this step: the coupling is
        ``sum_{j heard} a_ij (theta_j - xhat_i)``.  Past the horizon the input is zero.
        """
        self._started()
        r = self.P.K.shape[0]
        if not self.broadcasting:
            self._u = np.zeros(r)
            return self._u.copy()
        xhat = self.xhat
        got = [t for t, j in enumerate(self.in_neighbours) if j in heard and heard[j] is not None]
        if len(got) < len(self.in_neighbours):
            self.missing.append((self.k, tuple(j for t, j in enumerate(self.in_neighbours) if t not in set(got))))
        if got:
            thetas = np.stack([np.asarray(heard[self.in_neighbours[t]], float).reshape(xhat.shape) for t in got])
            coupling = self.weights[got] @ thetas
        else:
            coupling = np.zeros_like(xhat)
        degree = self.degree if len(got) == len(self.in_neighbours) else float(np.sum(self.weights[got]))
        coupling = coupling - degree * xhat
        self._u = control(self.P, coupling)
        return self._u.copy()

    def advance(self, y_next: Any) -> None:
        """Take the measurement ``y_i(k + 1)``, step the observer with this step's input, move to k + 1."""
        self._started()
        if self._u is None:
            raise DpdesignInputError(explain("advance", "control(heard) called first in each step", "no input yet this step",
                                             "Call broadcast(), then control(heard), then advance(y) once per step."))
        y_next = self._measurement(y_next)
        self._x1hat = observer_step(self.P, self._x1hat, self._y, y_next, self._u)
        self._y, self.k = y_next, self.k + 1
        self._theta = self._u = None

    # -- helpers --------------------------------------------------------------------------------

    def _started(self) -> None:
        if self._y is None:
            raise DpdesignInputError(explain("agent", "start(y0) called before the first step", "an agent not started",
                                             "Call agent.start(y0) with the first measurement."))

    def _measurement(self, y: Any) -> np.ndarray:
        q = self.P.C.shape[0]
        arr = np.asarray(y, dtype=float).reshape(-1)
        if arr.shape != (q,) or not np.all(np.isfinite(arr)):
            raise DpdesignInputError(explain("y", f"a finite measurement of {q} entries", f"{np.asarray(y).shape}",
                                             f"Pass the plant's output y = C x, {q} numbers."))
        return arr
