"""The rate a design's certificates promise for a run, and which switching runs they cover.

References
----------
Zong et al., Theorem 2 (mean-square rate, full order).
"""

from __future__ import annotations

import numpy as np

from dpdesign.core.errors import DpdesignError
from dpdesign.model.switching import SwitchingNetwork, as_switching_network, is_graph_list, is_one_graph
from dpdesign.synthesis.certificates import lyapunov_radius

__all__ = ["claimed_rate", "default_switching", "switching_contraction", "jordan_chain_radii", "JORDAN_LIMIT"]

#: Largest directed network whose Laplacian's Jordan structure the rate check reads (a dense eigen-decomposition).
JORDAN_LIMIT = 2000


def _covered(design, switching) -> bool:
    """The design's certificate covers the run: its own graph, or any switching among its own graphs."""
    own = design.network
    if switching is None:
        return True
    if not isinstance(own, SwitchingNetwork):
        return False
    pair = isinstance(switching, tuple) and len(switching) == 2 and not is_one_graph(switching[1])
    graphs = switching[0] if pair else switching
    if not pair and not (isinstance(graphs, SwitchingNetwork) or is_graph_list(graphs)):
        return True  # indices into the design's own graphs
    try:
        run = as_switching_network(graphs)
    except DpdesignError:
        return False
    return _among(run, own)


def _among(run, own) -> bool:
    """Every graph of ``run`` is one of ``own``'s (same adjacency): the certificate covers every signal among
    ``own``'s graphs, hence every signal among any of them."""
    def same(a, b) -> bool:
        return a is b or (a.adjacency.shape == b.adjacency.shape and (a.adjacency != b.adjacency).nnz == 0)

    return all(any(same(g, h) for h in own.graphs) for g in run.graphs)


def default_switching(design, switching):
    """verify's default for a switching design: the design's own switching model.

    A design on a :class:`~dpdesign.model.switching.SwitchingNetwork` is run by its own
    signal, its own Markov chain, or (with neither) uniform random switching drawn
    independently per run.  The certificate claims consensus for every signal, so any
    other signal among the same graphs may be passed as ``switching`` (e.g.
    ``SwitchingNetwork(design.network.graphs)`` for uniform random runs).
    """
    if switching is not None or not isinstance(design.network, SwitchingNetwork):
        return switching
    return design.network


def claimed_rate(design, switching=None) -> float:
    """The mean-square rate the design's certificates promise for a run with ``switching`` (nan: none do).

    A fixed graph: ``design.rate`` (Theorem 2 (mean-square rate, full order)).  A switching
    design run among its own graphs: the common Lyapunov certificate's per-step contraction
    ``design.consensus.certified_radius`` in place of the consensus radius (arbitrary
    switching), with the observer's radius and the noise decay.  Graphs the design was not
    certified for: nan.

    Parameters
    ----------
    design : Design
    switching : as for :func:`~dpdesign.analysis.simulation.simulate`.

    Returns
    -------
    float

    Examples
    --------
    >>> import dpdesign as dp
    >>> from dpdesign.examples import example1
    >>> ex = example1()
    >>> d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    >>> claimed_rate(d) == d.rate
    True
    """
    if not _covered(design, switching):
        return float("nan")
    if not isinstance(design.network, SwitchingNetwork):
        return float(design.rate)
    cert = switching_contraction(design)
    if not (np.isfinite(cert) and cert < 1):
        return float("nan")
    parts = design.rate_parts
    return float(max(cert, float(parts["observer"]), float(parts["noise"])))


def switching_contraction(design) -> float:
    """The per-step contraction a switching design's consensus certificate proves, or nan.

    A switching certificate attached to the gain (``design.consensus.switching``, from
    :func:`~dpdesign.synthesis.switched.switching_consensus_gain`) counts when proven.
    Without one, the gain's own n x n Lyapunov matrix P proves switching consensus only
    for undirected graphs and only at the ends of the union of their spectra (one P for
    every Laplacian mode, whatever the graph); that is checked here from the matrices.
    """
    cons = design.consensus
    cert = getattr(cons, "switching", None)
    if cert is not None:
        return float(cert.radius) if cert.proven else float("nan")
    net, P = design.network, getattr(cons, "lyapunov", None)
    if net.directed or P is None:
        return float("nan")
    run = design.protocol
    ends = (min(g.lambda_2 for g in net.graphs), max(g.lambda_N for g in net.graphs))
    rho = lyapunov_radius(run.A, run.B, run.K, np.asarray(P, float), ends)
    return float(rho) if rho < 1 else float("nan")


def _jordan_sizes(lap: np.ndarray) -> list[tuple[complex, int]]:
    """Nonzero eigenvalues of a Laplacian with an upper bound on their largest Jordan block, where it exceeds 1.

    Eigenvalues within ``1e-4 max(1, |lambda|)`` of each other form one cluster (a Jordan block
    of size s is split by rounding into s values about ``eps^(1/s)`` apart); a cluster of
    algebraic multiplicity m whose ``L - lambda I`` has g singular values below
    ``1e-7 max(1, ||L||)`` has no Jordan block longer than ``m - g + 1``.  Overcounting only
    widens the rate check's allowance.
    """
    lam = np.linalg.eigvals(lap)
    scale = max(1.0, float(np.linalg.norm(lap, 2)))
    out, used = [], np.zeros(lam.size, bool)
    for i in np.argsort(-np.abs(lam)):
        if used[i] or abs(lam[i]) <= 1e-9 * scale:
            continue
        near = (~used) & (np.abs(lam - lam[i]) <= 1e-4 * max(1.0, abs(lam[i])))
        used |= near
        m = int(near.sum())
        if m < 2:
            continue
        centre = complex(np.mean(lam[near]))
        sv = np.linalg.svd(lap - centre * np.eye(lap.shape[0]), compute_uv=False)
        geometric = max(1, int(np.sum(sv <= 1e-7 * scale)))
        if m - geometric + 1 > 1:
            out.append((centre, m - geometric + 1))
    return out


def jordan_chain_radii(design) -> list[float]:
    """Radii that a defective directed Laplacian adds to the cascade behind the consensus error.

    A Jordan block of size s of the Laplacian at eigenvalue lambda couples s copies of the
    mode ``A - lambda B K`` in a chain (``(I (x) A - J_s(lambda) (x) B K)``), so its error grows
    like ``k^(s-1) rho(A - lambda B K)^k`` before it decays: the rate fit's transient then
    has s radii ``rho(A - lambda B K)`` more (:func:`~dpdesign.analysis.verification.fit.transient_bias`
    reads them), whatever the asymptotic rate (Zong et al., Theorem 2 (mean-square rate, full
    order), holds as a limit).  Undirected graphs (symmetric L), switching networks, diagonalisable
    Laplacians and networks above ``JORDAN_LIMIT`` agents add none.

    Examples
    --------
    >>> import dpdesign as dp
    >>> from dpdesign.examples import example1
    >>> ex = example1()
    >>> d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    >>> jordan_chain_radii(d)
    []
    """
    net = design.network
    if isinstance(net, SwitchingNetwork) or not net.directed or net.N > JORDAN_LIMIT:
        return []
    run = design.protocol
    G = run.B @ run.K
    radii: list[float] = []
    for lam, size in _jordan_sizes(net.laplacian.toarray()):
        rho = float(np.max(np.abs(np.linalg.eigvals(run.A - lam * G))))
        radii += [rho] * size
    return radii
