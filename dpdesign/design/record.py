"""Design records: :func:`load_design` turns a :meth:`Design.to_dict` record back into a Design.

A record holds the inputs and the gains, not the verdicts: loading it re-runs
:func:`dpdesign.analyze`, so every condition is certified again by today's code, and a record
that was edited to claim more than its gains give is refused or comes back uncertified.
"""

from __future__ import annotations
from dataclasses import replace
from typing import Any, Mapping
import numpy as np
from dpdesign.design.api import ACCOUNTANTS, METHODS, NOISES, OBSERVERS, RECORD_METHODS, analyze
from dpdesign.design.result import Design
from dpdesign.core.errors import DpdesignInputError, GraphError, explain
from dpdesign.model.network.graph import as_network
from dpdesign.model.switching import as_switching_network



#: Keys a :meth:`Design.to_dict` record must carry.
_RECORD_KEYS = ("A", "B", "C", "agents", "edges", "K", "L", "T", "g", "c", "m", "alpha", "observer", "accountant", "method")


def _record(data: Any) -> dict:
    if not isinstance(data, Mapping):
        raise DpdesignInputError(explain("data", "a dict from Design.to_dict()", type(data).__name__, "Pass json.load(...) of a saved design."))
    missing = [k for k in _RECORD_KEYS if k not in data]
    if missing:
        raise DpdesignInputError(explain("data", f"the keys {list(_RECORD_KEYS)}", f"missing {missing}",
                                         "Pass the unchanged output of Design.to_dict()."))
    agents = data["agents"]
    if isinstance(agents, bool) or not isinstance(agents, (int, np.integer)) or agents < 2:
        raise DpdesignInputError(explain("data['agents']", "an integer >= 2", repr(agents)[:40], "Pass the unchanged output of Design.to_dict()."))
    for key, options in (("observer", OBSERVERS), ("accountant", ACCOUNTANTS), ("method", METHODS + RECORD_METHODS)):
        if not isinstance(data[key], str) or data[key] not in options:
            raise DpdesignInputError(explain(f"data[{key!r}]", "one of " + ", ".join(map(repr, options)), repr(data[key])[:40],
                                             "Pass the unchanged output of Design.to_dict()."))
    noise = data.get("noise", "laplace")
    if not isinstance(noise, str) or noise not in NOISES:
        raise DpdesignInputError(explain("data['noise']", "one of " + ", ".join(map(repr, NOISES)), repr(noise)[:40],
                                         "Pass the unchanged output of Design.to_dict()."))
    notes = data.get("notes", ())
    if not isinstance(notes, (list, tuple)) or not all(isinstance(n, str) for n in notes):
        raise DpdesignInputError(explain("data['notes']", "a list of strings", repr(notes)[:40], "Pass the unchanged output of Design.to_dict()."))
    return dict(data)


def _labels(labels: Any, N: int) -> tuple:
    """The agents' names of a record (lists back to tuples, as networkx node names were); 0..N-1 when absent."""
    if labels is None:
        return tuple(range(N))
    if not isinstance(labels, (list, tuple)) or len(labels) != N:
        raise DpdesignInputError(explain("data['labels']", f"a list of {N} agent names", repr(labels)[:60],
                                         "Pass the unchanged output of Design.to_dict()."))

    def name(x: Any) -> Any:
        return tuple(name(y) for y in x) if isinstance(x, list) else x

    out = tuple(name(x) for x in labels)
    try:
        distinct = len(set(out)) == N
    except TypeError:  # a dict or another unhashable value
        distinct = False
    if not distinct:
        raise DpdesignInputError(explain("data['labels']", f"{N} distinct agent names", repr(labels)[:60],
                                         "Pass the unchanged output of Design.to_dict()."))
    return out


def _graph_from_record(data: Mapping[str, Any], N: int, where: str = "data") -> Any:
    """The sparse adjacency a :func:`_graph_record` describes (validated)."""
    import scipy.sparse as sp

    if not isinstance(data, Mapping) or "edges" not in data:
        raise DpdesignInputError(explain(where, "a dict with 'edges'", repr(data)[:60], "Pass the unchanged output of Design.to_dict()."))
    directed = data.get("directed", False)
    if not isinstance(directed, bool):
        raise DpdesignInputError(explain(f"{where}['directed']", "true or false", repr(directed)[:40], "Pass the unchanged output of Design.to_dict()."))
    e = _edge_list(data["edges"], N, directed=directed, where=f"{where}['edges']")
    rows, cols, w = e[:, 0].astype(int), e[:, 1].astype(int), e[:, 2]
    if not directed:
        rows, cols, w = np.r_[rows, cols], np.r_[cols, rows], np.r_[w, w]
    return sp.coo_array((w, (rows, cols)), shape=(N, N))


def _edge_list(edges: Any, N: int, *, directed: bool = False, where: str = "data['edges']") -> np.ndarray:
    """Validate ``[[i, j, w], ...]`` (integers below N, i < j undirected or i != j directed, w > 0 finite, no repeats)."""
    fix = "Pass the unchanged output of Design.to_dict()."
    try:
        e = np.array(edges, dtype=float).reshape(-1, 3)
    except (TypeError, ValueError):
        raise DpdesignInputError(explain(where, "a list of [i, j, weight] triples", repr(edges)[:60], fix)) from None
    ij = e[:, :2]
    order = (e[:, 0] == e[:, 1]) if directed else (e[:, 0] >= e[:, 1])
    if e.size == 0 or not np.all(np.isfinite(e)) or np.any(ij != np.round(ij)) or np.any(ij < 0) or np.any(ij >= N) \
            or np.any(order) or np.any(e[:, 2] <= 0):
        form = f"0 <= i, j < {N}, i != j" if directed else f"0 <= i < j < {N}"
        raise DpdesignInputError(explain(where, f"triples [i, j, w] with integers {form} and w > 0",
                                         f"{len(e)} rows, not all of that form", fix))
    if len(np.unique(ij, axis=0)) != len(ij):
        raise DpdesignInputError(explain(where, "each edge once", "repeated edges", fix))
    if len(e) < N - 1:
        # a connected graph (or a directed spanning tree) on N agents has at least N - 1 edges (this also bounds what N may allocate)
        raise DpdesignInputError(explain("data['agents']", f"at most {len(e) + 1} agents for {len(e)} edges (a connected graph)",
                                         f"agents = {N}", fix))
    return e


def load_design(data: Mapping[str, Any]) -> Design:
    """Rebuild a Design from :meth:`Design.to_dict` output by re-running :func:`~dpdesign.analyze` on its gains.

    Parameters
    ----------
    data : mapping
        The record, e.g. ``json.load(f)`` of a saved ``design.to_dict()``.

    Returns
    -------
    Design
        Certified again from its gains; ``method`` and ``notes`` are taken from the record.

    Raises
    ------
    DpdesignInputError
        A missing key, a wrong type, an unknown method, or an edge list that does not
        describe a graph on ``agents`` nodes.

    Examples
    --------
    >>> import dpdesign as dp
    >>> from dpdesign.examples import example1
    >>> ex = example1()
    >>> d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=ex.c, m=ex.m, alpha=ex.alpha)
    >>> dp.load_design(d.to_dict()).epsilon == d.epsilon
    True
    """
    data = _record(data)
    N = data["agents"]
    labels = _labels(data.get("labels"), N)
    topology = _graph_from_record(data, N)
    if data.get("switching") is None:
        topology = replace(as_network(topology), labels=labels)
    else:
        sw = data["switching"]
        if not isinstance(sw, Mapping) or not isinstance(sw.get("graphs"), (list, tuple)) or not sw["graphs"]:
            raise DpdesignInputError(explain("data['switching']", "a dict with a non-empty 'graphs' list", repr(sw)[:60],
                                             "Pass the unchanged output of Design.to_dict()."))
        graphs = []
        for l, g in enumerate(sw["graphs"]):
            try:
                graphs.append(replace(as_network(_graph_from_record(g, N, f"data['switching']['graphs'][{l}]")), labels=labels))
            except GraphError as exc:
                raise GraphError(f"graph {l} of the switching set: {exc}") from None
        topology = as_switching_network(graphs, signal=sw.get("signal"), transition=sw.get("transition"), initial=sw.get("initial"))
    d = analyze(data["A"], data["B"], data["C"], topology, K=data["K"], L=data["L"], T=data["T"], g=data["g"], c=data["c"],
                m=data["m"], alpha=data["alpha"], observer=data["observer"], accountant=data["accountant"],
                max_onset=data.get("max_onset"), eps_star=data.get("eps_star"), lyapunov=data.get("lyapunov"),
                noise=data.get("noise", "laplace"), delta=data.get("delta"), runs=data.get("runs", 1),
                # a record from before the schedule shapes ran the paper's schedule (noise from k = 0)
                neighbouring=data.get("neighbouring", "output"), schedule=data.get("schedule", "paper"))
    return replace(d, method=data["method"], notes=tuple(data.get("notes", ())))
