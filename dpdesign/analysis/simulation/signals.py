"""Which graph each simulated run uses at each step: the switching signals of a simulation.

A run on a :class:`~dpdesign.model.switching.SwitchingNetwork` follows its signal, its
Markov chain or uniform draws; a user may also give graph indices, shared by every
trial or one sequence per trial.  Drawn sequences come from their own seed, so they do not
depend on the chunking or the executor.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dpdesign.core.errors import DpdesignInputError, GraphError, explain
from dpdesign.model.switching import SwitchingNetwork, as_switching_network, is_graph_list, is_one_graph

__all__ = ["switching_plan", "draw_sequence", "index_dtype"]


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


def _check_graphs(graphs: Any, N: int) -> SwitchingNetwork:
    try:
        sw = as_switching_network(graphs)
    except (DpdesignInputError, GraphError) as exc:
        raise DpdesignInputError(explain("switching", "graphs over the design's agents (a SwitchingNetwork or a list of graphs)",
                                         str(exc)[:200], "Build them with dpdesign.model.switching.as_switching_network([G1, G2, ...]).")) from None
    if sw.N != N:
        raise DpdesignInputError(explain("switching", f"graphs over the design's N = {N} agents", f"graphs of {sw.N} agents",
                                         "Switch among graphs over the same agents as the design."))
    return sw


def switching_plan(design: Any, switching: Any, steps: int, trials: int) -> tuple[SwitchingNetwork | None, np.ndarray | None]:
    """(graphs, indices): the SwitchingNetwork and the given (1 or trials, steps) indices, or None to draw them.

    Without given indices the run uses the graphs' own signal, chain or uniform draws;
    a fixed design with ``switching=None`` gives ``(None, None)``.
    """
    own = design.network if isinstance(design.network, SwitchingNetwork) else None
    N = design.network.N
    if switching is None:
        return own, None
    if isinstance(switching, tuple) and len(switching) == 2 and not is_one_graph(switching[1]):
        sw = _check_graphs(switching[0], N)
        return sw, _index_array(switching[1], steps, trials, sw.count)
    if isinstance(switching, SwitchingNetwork) or is_graph_list(switching):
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


def index_dtype(count: int) -> type:
    """The smallest unsigned integer type holding graph indices 0..count-1 (the sequences are trials x steps)."""
    return np.uint8 if count <= 256 else (np.uint16 if count <= 65536 else np.intp)


def draw_sequence(graphs: SwitchingNetwork, given: np.ndarray | None, steps: int, trials: int, seed: int) -> np.ndarray:
    """(1 or trials, steps) graph indices: given ones, the graphs' cycled signal, or per-trial draws from ``seed``."""
    dtype = index_dtype(graphs.count)
    if given is not None:
        return np.ascontiguousarray(given, dtype=dtype)
    if graphs.signal is not None:  # the same for every trial
        return np.resize(np.asarray(graphs.signal, dtype), steps)[None]
    return np.ascontiguousarray(graphs.sequence(steps, rng=np.random.default_rng(seed), trials=trials), dtype=dtype)
