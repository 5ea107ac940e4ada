"""Simulation on switching topologies, against a naive loop over steps and agents with the same noise."""

from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.examples import example1
from dpdesign.analysis.simulation import simulate
from dpdesign.model.switching import as_switching_network
from dpdesign.synthesis.certificates import lyapunov_radius
from dpdesign.synthesis.consensus import lmi_consensus_gain


@pytest.fixture(scope="module")
def design():
    ex = example1()
    return dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)


def _graphs(N: int = 10):
    # three connected graphs over the same agents with different neighbours and degrees
    return [nx.petersen_graph(), nx.complete_graph(N), nx.circulant_graph(N, [1, 2])]


@pytest.fixture(scope="module")
def sw():
    return as_switching_network(_graphs())


def naive_run(design, adjacencies, sequence, x0, eta):
    """The full-order protocol agent by agent and step by step: x (steps + 1, N, trials, n).

    ``sequence[t, k]`` is trial t's graph at step k; ``eta[k, j, t]`` agent j's noise.
    """
    A, B, C, K, L = (np.asarray(M, float) for M in (design.system.A, design.system.B, design.system.C, design.K, design.L))
    steps, N, trials, n = eta.shape
    out = np.zeros((steps + 1, N, trials, n))
    for t in range(trials):
        x = [x0[i].copy() for i in range(N)]
        xh = [np.zeros(n) for _ in range(N)]
        out[0, :, t] = x
        for k in range(steps):
            adj = adjacencies[sequence[t, k]]
            theta = [xh[j] + eta[k, j, t] for j in range(N)]
            u = []
            for i in range(N):
                heard = sum(adj[i, j] * theta[j] for j in range(N))
                u.append(K @ (heard - adj[i].sum() * xh[i]))
            xh = [A @ xh[i] + B @ u[i] + L @ (C @ x[i] - C @ xh[i]) for i in range(N)]
            x = [A @ x[i] + B @ u[i] for i in range(N)]
            out[k + 1, :, t] = x
    return out


def _dense(graphs):
    return [np.asarray(net.adjacency.toarray()) for net in graphs.graphs]


def _check_against_naive(design, sim, graphs):
    eta = sim.theta - sim.xhat[:-1]
    ref = naive_run(design, _dense(graphs), np.asarray(sim.switching), sim.x[0, :, 0], eta)
    scale = np.max(np.abs(ref), axis=(1, 2, 3), keepdims=True)
    assert np.allclose(sim.x, ref, rtol=0, atol=1e-9 * scale.max())


def test_a_given_sequence_for_all_trials_matches_the_naive_loop(design, sw):
    steps = 12
    seq = np.array([0, 1, 2, 2, 1, 0, 0, 2, 1, 1, 0, 2])
    sim = simulate(design, steps=steps, trials=3, rng=5, switching=(sw, seq))
    assert sim.switching.shape == (3, steps) and np.array_equal(sim.switching, np.tile(seq, (3, 1)))
    _check_against_naive(design, sim, sw)


def test_per_trial_sequences_match_the_naive_loop(design, sw, rng):
    steps, trials = 10, 4
    seq = rng.integers(0, 3, size=(trials, steps))
    sim = simulate(design, steps=steps, trials=trials, rng=6, switching=(sw, seq))
    assert np.array_equal(sim.switching, seq)
    _check_against_naive(design, sim, sw)
    # same noise and sequences, chunked and on threads: bit-identical
    with ThreadPoolExecutor(2) as pool:
        other = simulate(design, steps=steps, trials=trials, rng=6, switching=(sw, seq), executor=pool, chunks=3)
    assert np.array_equal(other.x, sim.x)


def test_a_markov_chain_matches_the_naive_loop(design):
    P = np.array([[0.8, 0.1, 0.1], [0.2, 0.5, 0.3], [0.3, 0.3, 0.4]])
    chain = as_switching_network(_graphs(), transition=P)
    sim = simulate(design, steps=10, trials=4, rng=7, switching=chain)
    _check_against_naive(design, sim, chain)


def test_markov_switching_has_the_transition_frequencies():
    P = np.array([[0.7, 0.2, 0.1], [0.25, 0.5, 0.25], [0.05, 0.15, 0.8]])
    p0 = np.array([0.2, 0.3, 0.5])
    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    chain = as_switching_network(_graphs(), transition=P, initial=p0)
    sim = simulate(replace(d, network=chain), steps=100, trials=2000, rng=8, record="stats")
    seq = np.asarray(sim.switching)
    counts = np.zeros((3, 3))
    np.add.at(counts, (seq[:, :-1].ravel(), seq[:, 1:].ravel()), 1)
    rows = counts.sum(axis=1, keepdims=True)
    freq = counts / rows
    se = np.sqrt(P * (1 - P) / rows)
    assert np.all(np.abs(freq - P) <= 5 * se), (freq, P)
    first = np.bincount(seq[:, 0], minlength=3) / seq.shape[0]
    assert np.all(np.abs(first - p0) <= 5 * np.sqrt(p0 * (1 - p0) / seq.shape[0]))


def test_a_switching_design_switches_by_default_and_reproducibly(design, sw):
    sdesign = replace(design, network=sw)
    a = simulate(sdesign, steps=30, trials=9, rng=3, record="stats")
    b = simulate(sdesign, steps=30, trials=9, rng=3, record="stats", chunks=4)
    c = simulate(sdesign, steps=30, trials=9, rng=4, record="stats")
    assert a.switching.shape == (9, 30) and a.graphs is sw
    assert np.array_equal(a.switching, b.switching) and np.array_equal(a.consensus_trials, b.consensus_trials)
    assert not np.array_equal(a.switching, c.switching)
    assert len({tuple(row) for row in np.asarray(a.switching)}) == 9  # each trial its own uniform sequence
    counts = np.bincount(np.asarray(a.switching).ravel(), minlength=3)
    assert np.all(np.abs(counts / counts.sum() - 1 / 3) < 0.1)
    # indices into the design's own graphs
    seq = np.zeros(30, int)
    fixed = simulate(sdesign, steps=30, trials=9, rng=3, record="stats", switching=seq)
    plain = simulate(design, steps=30, trials=9, rng=3, record="stats")
    assert np.allclose(fixed.consensus_trials, plain.consensus_trials, rtol=1e-9, atol=1e-300)


def test_a_given_signal_is_cycled_for_every_trial(design):
    sig = as_switching_network(_graphs(), signal=[2, 0, 1, 1])
    sim = simulate(design, steps=10, trials=3, rng=1, record="stats", switching=sig)
    assert np.array_equal(sim.switching, np.tile([2, 0, 1, 1, 2, 0, 1, 1, 2, 0], (3, 1)))


def test_one_graph_switching_is_the_fixed_run(design):
    # the switching path with a single graph must reproduce the fixed-graph path bit for bit
    one = as_switching_network([design.network])
    a = simulate(design, steps=15, trials=6, rng=2)
    b = simulate(design, steps=15, trials=6, rng=2, switching=one)
    assert a.switching is None and np.array_equal(a.x, b.x) and np.array_equal(a.theta, b.theta)


@pytest.mark.parametrize("bad, match", [
    (np.zeros(8, int), "graph indices without graphs"),
    ("graphs", "found str"),
    ((None, np.zeros(8, int)), "graphs over the design's agents"),
    ((_graphs(), np.zeros(7, int)), r"shape \(8,\) or \(3, 8\)"),
    ((_graphs(), np.full(8, 3)), "indices in 0..2"),
    ((_graphs(), np.zeros(8)), "integer graph indices"),
    ((_graphs(), -np.ones(8, int)), "indices in 0..2"),
])
def test_bad_switching_is_named(design, bad, match):
    with pytest.raises(dp.DpdesignInputError, match=match) as info:
        simulate(design, steps=8, trials=3, switching=bad)
    assert str(info.value).startswith("switching")


def test_switching_over_other_agents_is_refused(design):
    with pytest.raises(dp.DpdesignInputError, match="N = 10 agents"):
        simulate(design, steps=8, trials=3, switching=as_switching_network([nx.path_graph(4), nx.cycle_graph(4)]))


def _switching_design():
    """Example 1's plant with an LMI gain certified on the hull of every graph's spectrum."""
    ex = example1()
    graphs = [nx.petersen_graph(), nx.circulant_graph(10, [1, 2]), nx.circulant_graph(10, [1, 3])]
    sw = as_switching_network(graphs)
    lo = min(net.lambda_2 for net in sw.graphs)
    hi = max(net.lambda_N for net in sw.graphs)
    hull = replace(sw.graphs[0], lambda_2=lo, lambda_N=hi, eigenvalues=None)
    gain = lmi_consensus_gain(ex.A, ex.B, hull)
    # the certificate, checked from its matrices: one P for A - lambda BK on [lo, hi] (convex in
    # lambda), hence V = sum over modes of the disagreement decreases on every undirected graph
    rho_c = lyapunov_radius(ex.A, ex.B, gain.K, gain.lyapunov, (lo, hi))
    assert rho_c < 1
    d = dp.analyze(ex.A, ex.B, ex.C, graphs[0], K=gain.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    # the certificate the design carries: the LMI gain's, on the hull of all graphs' spectra
    assert gain.certified_radius == pytest.approx(rho_c, rel=1e-9)
    return replace(d, network=sw, c=np.zeros(10), consensus=gain), gain.lyapunov, rho_c


def test_noise_free_consensus_under_thousands_of_random_switches():
    d, P, rho_c = _switching_design()
    trials, steps = 2000, 300
    sim = simulate(d, steps=steps, trials=trials, rng=11, record="stats")
    seq = np.asarray(sim.switching)
    assert len({tuple(row[:40]) for row in seq}) == trials  # every trial its own sequence
    cons = sim.consensus_trials
    assert np.all(np.isfinite(cons))
    # once the observer error is negligible the disagreement contracts at the certified rate in
    # the P-norm; in the Euclidean norm up to the condition number of P
    k0 = 150
    cond = np.linalg.cond(P)
    bound = cond * rho_c ** (2 * (steps - k0)) * cons[k0]
    assert np.all(cons[-1] <= 1.01 * bound + 1e-300)
    assert np.all(cons[-1] < 1e-12 * cons[0])


# --------------------------------------------------------------------------- verify under switching


def test_verify_a_switching_design_against_its_certificate():
    from dpdesign.analysis.verification import claimed_rate
    from dpdesign.analysis.verification.checks import consensus_check

    d, P, rho_c = _switching_design()
    ex = example1()
    noisy = replace(d, c=np.asarray(ex.c, float))
    claim = claimed_rate(noisy)
    assert claim == pytest.approx(max(noisy.consensus.certified_radius, noisy.rate_parts["observer"], noisy.rate_parts["noise"]))
    cons, sim = consensus_check(noisy, 200, 300, np.random.default_rng(1), None, 1e-3, False, {})
    assert sim.switching.shape == (300, 200) and cons.theoretical_rate == claim
    assert cons.holds and cons.rate_holds and cons.empirical_rate <= claim + 1e-3, cons
    assert "uniform random" in cons.rate_note
    # a claim below what the runs show is caught: certificate contraction and decays far too small
    fake = SimpleNamespace(proven=True, radius=0.3)  # a switching certificate claiming far too much
    false = replace(noisy, consensus=replace(noisy.consensus, switching=fake),
                    rate_parts={"consensus": 0.3, "observer": 0.3, "noise": 0.3})
    false_obs = claimed_rate(false)
    bad, _ = consensus_check(false, 200, 300, np.random.default_rng(1), None, 1e-3, False, {})
    assert bad.theoretical_rate == false_obs and not bad.rate_holds and not bad.holds


def test_verify_a_fixed_design_under_foreign_switching_measures_without_claiming(design, sw):
    from dpdesign.analysis.verification import claimed_rate, verify

    assert np.isnan(claimed_rate(design, sw))
    report = verify(design, trials=60, steps=80, rng=2, audit_trials=0, search_agents=1, switching=sw)
    c = report.consensus
    assert np.isnan(c.theoretical_rate) and c.rate_holds and "no certificate covers this switching" in c.rate_note
    assert report.simulation.switching.shape == (60, 80)
    assert "nan" in report.report()
    with pytest.raises(dp.DpdesignInputError, match="switching"):
        verify(design, trials=10, steps=10, rng=2, audit_trials=0, switching=np.zeros(10, int))


def test_trajectory_figure_adds_the_switching_strip(design, sw):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dpdesign import plots

    sim = simulate(design, steps=20, trials=3, rng=1, switching=sw)
    fig, ax = plt.subplots()
    try:
        plots.plot_trajectories(sim, ax=ax, trial=2)
        data = [ln for ln in ax.get_lines() if ln.get_label() == "agent 3"][0]
        assert np.array_equal(data.get_ydata(), sim.x[:, 3, 2, 0])
        strip = ax.switching_strip.get_lines()[0]
        assert np.array_equal(strip.get_ydata(), sim.switching[2])
        assert "switching among 3 graphs" in " ".join(t.get_text() for t in ax.texts)
    finally:
        plt.close(fig)
    fixed = simulate(design, steps=5, trials=1, rng=1)
    fig, ax = plt.subplots()
    try:
        plots.plot_trajectories(fixed, ax=ax)
        assert not hasattr(ax, "switching_strip")
    finally:
        plt.close(fig)
    with pytest.raises(dp.DpdesignInputError, match="record='all'"):
        plots.plot_trajectories(simulate(design, steps=5, trials=1, rng=1, record="stats"))
    with pytest.raises(dp.DpdesignInputError, match="trial"):
        plots.plot_trajectories(fixed, trial=4)


def test_claimed_rate_needs_a_proof_for_the_switching():
    from dpdesign.analysis.verification import claimed_rate

    d, P, rho_c = _switching_design()
    assert claimed_rate(d) == pytest.approx(max(rho_c, d.rate_parts["observer"], d.rate_parts["noise"]))
    # an unproven switching certificate claims nothing
    unproven = replace(d, consensus=replace(d.consensus, switching=SimpleNamespace(proven=False, radius=0.5)))
    assert np.isnan(claimed_rate(unproven))
    # Example 1's own gain and P are certified on the Petersen graph only; with K_10 (lambda = 10) in the set
    # the P check at the union's ends fails, so no rate is claimed
    ex = example1()
    own = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    wide = replace(own, network=as_switching_network([ex.graph, nx.complete_graph(10)]))
    assert np.isnan(claimed_rate(wide))
    # directed graphs: an n x n P proves nothing under switching
    chain = nx.DiGraph([(i, i + 1) for i in range(9)])
    directed = replace(d, network=as_switching_network([ex.graph, chain]))
    assert np.isnan(claimed_rate(directed))


def test_a_synthesised_switching_design_on_digraphs_agrees_under_random_switching():
    from dpdesign.synthesis.switched import switching_consensus_gain
    from dpdesign.analysis.verification import claimed_rate

    ex = example1()
    chord = nx.DiGraph(nx.complete_graph(6))
    chord.remove_edges_from([(3, 0), (4, 1)])  # two links heard one way only: a directed graph
    sw = as_switching_network([nx.circulant_graph(6, [1, 2]), chord])
    assert sw.directed
    try:
        gain = switching_consensus_gain(ex.A, ex.B, sw, method="riccati")
    except dp.NotConsensusableError as exc:
        pytest.skip(f"no switching gain for this set: {exc}")
    if not gain.proven:
        pytest.skip("the switching certificate was not proven for this set")
    base = dp.analyze(ex.A, ex.B, ex.C, nx.complete_graph(6), K=ex.K, L=ex.L, g=0.93, c=1.2, m=ex.m, alpha=ex.alpha)
    d = replace(base, K=gain.K, consensus=gain, network=sw, c=np.zeros(6))
    claim = claimed_rate(d)
    assert claim == pytest.approx(max(gain.switching.radius, d.rate_parts["observer"], d.rate_parts["noise"]))
    sim = simulate(d, steps=300, trials=500, rng=12, record="stats")
    cons = sim.consensus_trials
    assert np.all(np.isfinite(cons)) and np.all(cons[-1] < 1e-8 * cons[0])


def test_statistics_mode_under_switching_keeps_the_disagreement(design, sw):
    """record="stats" subtracts a common trajectory each step: valid on every graph, so under any switching."""
    full = simulate(design, steps=40, trials=6, rng=9, switching=sw)
    stats = simulate(design, steps=40, trials=6, rng=9, switching=sw, record="stats")
    assert np.array_equal(full.switching, stats.switching)
    dev = np.sum((full.x - full.x.mean(axis=1, keepdims=True)) ** 2, axis=(1, 3))
    assert np.allclose(stats.consensus_trials, dev, rtol=1e-7, atol=1e-12)
    assert np.allclose(stats.observer_trials, full.observer_trials, rtol=1e-7, atol=1e-12)


def test_verify_end_to_end_on_a_switching_design_catches_a_fixed_graph_privacy_claim():
    """Consensus and accuracy hold under uniform switching; the epsilon analysed on graph 0 alone is beaten."""
    d, _, _ = _switching_design()
    noisy = replace(d, c=np.asarray(example1().c, float))
    report = dp.verify(noisy, trials=60, steps=100, rng=0, audit_trials=0, search_agents=1)
    assert report.simulation.switching.shape == (60, 100)
    assert report.consensus.holds and report.accuracy is not None and report.accuracy.trials >= 50 and report.accuracy.holds
    # the claim was computed for the Petersen graph (degree 3); K_10 gives the agents degree 9
    assert not report.privacy.holds and not report.holds
    assert "switched among 3 graphs" in report.report()


def test_consensus_figures_of_an_uncertified_switching_run_draw_no_rate(design, sw):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dpdesign import plots
    from dpdesign.analysis.verification import verify

    report = verify(design, trials=30, steps=60, rng=3, audit_trials=0, search_agents=1, switching=sw)
    for draw in (plots.plot_consensus_errors, plots.plot_rate_fit):
        fig, ax = plt.subplots()
        try:
            draw(report, ax=ax)
            for line in ax.get_lines():
                assert np.all(np.isfinite(np.asarray(line.get_ydata(), float))), line.get_label()
            text = " ".join([t.get_text() for t in ax.get_legend().get_texts()] + [t.get_text() for t in ax.texts])
            assert "no certified rate" in text
        finally:
            plt.close(fig)


def test_grouped_sparse_products_equal_one_run_per_trial():
    """N = 80 (sparse products): grouping the trials by graph equals running each trial's sequence alone."""
    ex = example1()
    graphs = [nx.random_regular_graph(6, 80, seed=1), nx.random_regular_graph(8, 80, seed=2), nx.circulant_graph(80, [1, 2, 5])]
    sw = as_switching_network(graphs)
    base = dp.analyze(ex.A, ex.B, ex.C, graphs[0], K=ex.K, L=ex.L, g=0.93, c=1.2, m=ex.m, alpha=ex.alpha)
    d = replace(base, c=np.zeros(80))
    seq = np.random.default_rng(4).integers(0, 3, size=(5, 15))
    x0 = np.random.default_rng(5).standard_normal((80, 2))
    together = simulate(d, steps=15, trials=5, rng=0, x0=x0, switching=(sw, seq))
    for t in range(5):
        alone = simulate(d, steps=15, trials=1, rng=0, x0=x0, switching=(sw, seq[t]))
        assert np.allclose(together.x[:, :, t], alone.x[:, :, 0], rtol=1e-12, atol=1e-12)


def test_verify_runs_a_switching_design_under_its_own_model_by_default():
    """A signalled design is verified along its signal, a Markov-switching one along its chain."""
    from dpdesign.analysis.verification import claimed_rate
    from dpdesign.analysis.verification.claims import default_switching
    from dpdesign.model.switching import SwitchingNetwork

    d, _, _ = _switching_design()
    noisy_c = np.asarray(example1().c, float)
    signalled = replace(d, network=as_switching_network(list(d.network.graphs), signal=[0, 1, 2]), c=noisy_c)
    assert default_switching(signalled, None) is signalled.network
    assert claimed_rate(signalled, signalled.network) == claimed_rate(signalled) and np.isfinite(claimed_rate(signalled))
    report = dp.verify(signalled, trials=40, steps=250, rng=1, audit_trials=0, search_agents=1)
    seq = np.asarray(report.simulation.switching)
    assert np.array_equal(seq, np.tile(np.resize([0, 1, 2], 250), (40, 1)))  # every run follows the signal, cycled
    assert report.consensus.holds and "given signal" in report.consensus.rate_note
    # a chain that never leaves graph 1 once there: the runs are its paths (from a uniform start, then absorbed)
    stay = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    chained = replace(d, network=as_switching_network(list(d.network.graphs), transition=stay), c=noisy_c)
    report = dp.verify(chained, trials=40, steps=250, rng=1, audit_trials=0, search_agents=1)
    seq = np.asarray(report.simulation.switching)
    assert np.all(seq[:, 1:] == 1) and "Markov chain" in report.consensus.rate_note
    # uniform random signals stay available by passing the graphs alone
    uniform = dp.verify(signalled, trials=40, steps=250, rng=1, audit_trials=0, search_agents=1,
                        switching=SwitchingNetwork(signalled.network.graphs))
    assert len({tuple(row) for row in np.asarray(uniform.simulation.switching)}) == 40 and uniform.consensus.holds
