"""Review fixes of the switching entry points: each test failed before its fix."""

import re

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp

from dpdesign.core.errors import GraphError
from dpdesign.model.switching import as_switching_network


def _digraph(nodes, edges):
    G = nx.DiGraph()
    G.add_nodes_from(nodes)
    G.add_edges_from(edges)
    return G


def test_graphs_matched_by_label_not_node_order():
    # the same digraph listed with its nodes in two orders is one graph: identical Laplacians
    edges = [("a", "b"), ("b", "c"), ("c", "a"), ("a", "c")]
    sw = as_switching_network([_digraph("abc", edges), _digraph("cba", edges)])
    L0, L1 = (g.laplacian.toarray() for g in sw.graphs)
    np.testing.assert_array_equal(L0, L1)
    # brute force: agent i is the i-th node of the first graph; its in-degree counts its predecessors
    np.testing.assert_array_equal(sw.degree_table[1], [1.0, 1.0, 2.0])


def test_graphs_with_different_labels_refused():
    with pytest.raises(GraphError, match="same node labels"):
        as_switching_network([_digraph("abc", [("a", "b"), ("b", "c"), ("c", "a")]),
                              nx.cycle_graph(3, create_using=nx.DiGraph)])


def test_integer_labels_in_another_order_are_aligned():
    P = nx.path_graph(4)
    Q = nx.Graph()
    Q.add_nodes_from([3, 1, 0, 2])
    Q.add_edges_from(P.edges)
    sw = as_switching_network([P, Q])
    np.testing.assert_array_equal(sw.graphs[0].laplacian.toarray(), sw.graphs[1].laplacian.toarray())


A2 = np.array([[1.0, 0.1], [0.0, 1.0]])
B2 = np.array([[0.0], [1.0]])


def test_method_paper_on_switching_names_the_method():
    from dpdesign import design_gains
    from dpdesign.core.errors import DpdesignInputError

    # method="paper" implied accountant="paper"; the refusal blamed the accountant the user never passed
    with pytest.raises(DpdesignInputError, match=r"^method: "):
        design_gains(A2, B2, np.eye(2), [nx.path_graph(4), nx.cycle_graph(4)], 5.0, method="paper")


@pytest.mark.parametrize("P", [-np.eye(2), np.array([[1.0, 2.0], [0.0, 1.0]])])
def test_analyze_switching_refuses_a_bad_lyapunov_like_one_graph(P):
    from dpdesign import analyze
    from dpdesign.core.errors import DpdesignInputError

    kw = dict(K=[[0.1, 0.3]], L=0.5 * np.eye(2), g=0.95, c=1.0, lyapunov=P)
    with pytest.raises(DpdesignInputError, match="lyapunov") as fixed:
        analyze(A2, B2, np.eye(2), nx.path_graph(4), **kw)
    with pytest.raises(DpdesignInputError, match="lyapunov") as switched:
        analyze(A2, B2, np.eye(2), [nx.path_graph(4), nx.cycle_graph(4)], **kw)
    assert str(switched.value) == str(fixed.value)


@pytest.fixture(scope="module")
def switched_design():
    from dpdesign import design_gains

    return design_gains(A2, B2, np.eye(2), [nx.path_graph(4), nx.cycle_graph(4)], 5.0, K=[[0.1, 0.3]], L=0.5 * np.eye(2))


def test_simulate_accepts_a_list_of_graphs_like_design_gains(switched_design):
    from dpdesign import simulate
    from dpdesign.model.switching import as_switching_network

    graphs = [nx.cycle_graph(4), nx.path_graph(4)]
    listed = simulate(switched_design, steps=6, trials=2, rng=3, switching=graphs)
    wrapped = simulate(switched_design, steps=6, trials=2, rng=3, switching=as_switching_network(graphs))
    np.testing.assert_array_equal(listed.switching, wrapped.switching)
    np.testing.assert_array_equal(listed.x, wrapped.x)


def test_simulate_refuses_one_graph_as_indices(switched_design):
    from dpdesign import simulate
    from dpdesign.core.errors import DpdesignInputError

    # nx.path_graph(2) iterates over 0, 1: it was silently run as the index sequence [0, 1]
    with pytest.raises(DpdesignInputError, match="found one graph"):
        simulate(switched_design, steps=2, trials=1, switching=nx.path_graph(2))
    with pytest.raises(DpdesignInputError, match="found one graph"):
        simulate(switched_design, steps=4, trials=2, switching=nx.to_scipy_sparse_array(nx.path_graph(4)))


@pytest.mark.slow
def test_fixed_degree_agents_need_only_their_own_rate():
    from dpdesign import analyze
    from dpdesign.privacy.switching_rates import switching_privacy
    from dpdesign.synthesis import observer_gain
    from dpdesign.model.system import as_system

    graphs = [nx.path_graph(4), nx.cycle_graph(4)]  # agents 1, 2 have degree 2 in both graphs
    K, L = np.array([[0.1, 0.3]]), 0.2 * np.eye(2)
    system = as_system(A2, B2, np.eye(2))
    priv = switching_privacy(system, np.array([[1.0, 2, 2, 1], [2, 2, 2, 2]]), K, observer_gain(system, L=L))
    fixed = priv.classes[priv.class_of[1]]
    assert fixed.fixed and fixed.rate_fixed < fixed.rate_lyapunov
    # independent: the fixed agents' rate is rho(A - LC - 2 BK)
    assert fixed.rate_fixed == pytest.approx(max(abs(np.linalg.eigvals(A2 - L - 2 * B2 @ K))))
    g_mid = 0.5 * (fixed.rate_fixed + fixed.rate_lyapunov)
    d = analyze(A2, B2, np.eye(2), graphs, K=K, L=L, g=[0.99, g_mid, g_mid, 0.99], c=1.0)
    # their epsilon is finite (the fixed accountant), so no condition may fail: it was refused
    assert np.all(np.isfinite(d.epsilon_i))
    assert d.certified, [c.name for c in d.conditions if not c.holds]


def test_claimed_rate_only_for_the_designs_own_graphs(switched_design):
    from dpdesign.model.switching import as_switching_network
    from dpdesign.analysis.verification import claimed_rate

    own = claimed_rate(switched_design)
    assert np.isfinite(own)
    # graphs the certificate never saw: no claim (a list of them was read as indices into the design's graphs)
    other = [nx.star_graph(3), nx.complete_graph(4)]
    assert np.isnan(claimed_rate(switched_design, other))
    assert np.isnan(claimed_rate(switched_design, (other, np.zeros(5, int))))
    # the same graphs rebuilt, or a subset of them, are covered: every signal among them is a signal among the design's
    assert claimed_rate(switched_design, [nx.cycle_graph(4), nx.path_graph(4)]) == own
    assert claimed_rate(switched_design, as_switching_network([nx.cycle_graph(4)], signal=[0])) == own
    assert claimed_rate(switched_design, ([nx.path_graph(4)], np.zeros(5, int))) == own


@pytest.mark.slow
def test_riccati_skips_a_gamma_whose_riccati_equation_overflows():
    from dpdesign.synthesis import switching_consensus_gain
    from dpdesign.synthesis.certificates import lyapunov_radius

    # union of spectra [2, 6.8e3]: gamma in (0, 5.9e-4]; P_gamma overflowed at the smallest gamma of the grid and
    # the whole Riccati design was refused ("Rescale the model"), though larger gammas of the grid work
    heavy = nx.from_numpy_array(2e3 * nx.to_numpy_array(nx.path_graph(4)))
    sw = [heavy, nx.cycle_graph(4)]
    gain = switching_consensus_gain(A2, B2, sw, method="riccati")
    assert gain.proven
    # independent check of the common certificate at the union's ends (convex in lambda)
    lam = np.concatenate([np.linalg.eigvalsh(nx.laplacian_matrix(G).toarray())[1:] for G in sw])
    assert lyapunov_radius(A2, B2, gain.K, gain.lyapunov, (lam.min(), lam.max())) < 1


@pytest.mark.slow
def test_riccati_on_a_too_wide_union_says_so():
    from dpdesign.core.errors import NotConsensusableError
    from dpdesign.synthesis import switching_consensus_gain

    # lambda_N / lambda_2 of the union = 3.4e8 / 2: the refusal names the ratio, not the model's scale
    heavy = nx.from_numpy_array(1e8 * nx.to_numpy_array(nx.path_graph(4)))
    with pytest.raises(NotConsensusableError, match="ratio") as info:
        switching_consensus_gain(A2, B2, [heavy, nx.cycle_graph(4)], method="riccati")
    assert "Rescale the model" not in str(info.value)


def test_an_unreachable_budget_says_what_would_reach_it():
    from dpdesign import design_gains
    from dpdesign.core.errors import BudgetInfeasibleError
    from dpdesign.privacy import Neighbouring
    from dpdesign.privacy.switching import switching_epsilon
    from dpdesign.privacy.switching_rates import switching_privacy
    from dpdesign.synthesis import observer_gain
    from dpdesign.model.system import as_system

    graphs = [nx.path_graph(4), nx.cycle_graph(4)]
    K, L = np.array([[0.1, 0.3]]), 0.5 * np.eye(2)
    # consensus is proven, the budget is not reachable: the refusal was "found none", without numbers
    with pytest.raises(BudgetInfeasibleError, match=r"Raise c to at least") as info:
        design_gains(A2, B2, np.eye(2), graphs, 1e-6, K=K, L=L)
    # the least eps_star it names is the switching epsilon at g -> 1 (independently recomputed here)
    system = as_system(A2, B2, np.eye(2))
    priv = switching_privacy(system, np.array([[1.0, 2, 2, 1], [2, 2, 2, 2]]), K, observer_gain(system, L=L))
    at_one = switching_epsilon(priv, np.ones(4), np.full(4, 1 - 1e-9), Neighbouring(1.0, 0.5))
    named = float(re.search(r"raise eps_star above ([0-9.e+-]+?)\.?\s", str(info.value)).group(1))
    assert named == pytest.approx(float(np.max(at_one)), rel=1e-3)


@pytest.mark.parametrize("kwargs, name", [(dict(steps=-1), "steps"), (dict(steps=2.5), "steps"), (dict(steps=3, trials=-2), "trials"),
                                          (dict(steps=3, rng="x"), "rng")])
def test_sequence_refuses_bad_arguments_by_name(kwargs, name):
    from dpdesign.core.errors import DpdesignInputError

    sw = as_switching_network([nx.path_graph(4), nx.cycle_graph(4)], transition=[[0.5, 0.5], [0.5, 0.5]])
    with pytest.raises(DpdesignInputError, match=f"^{name}: "):
        sw.sequence(**kwargs)


def test_sequence_follows_its_transition_matrix_and_seed():
    """Markov draws against the chain itself: empirical transition frequencies and the initial
    distribution within 5 standard errors of P and p0, and the same draws from a seed or its Generator."""
    P = np.array([[0.9, 0.1], [0.2, 0.8]])
    sw = as_switching_network([nx.path_graph(4), nx.cycle_graph(4)], transition=P)
    seq = sw.sequence(400, rng=7, trials=50)
    assert seq.shape == (50, 400) and sw.sequence(0).shape == (0,)
    np.testing.assert_array_equal(seq, sw.sequence(400, rng=np.random.default_rng(7), trials=50))
    here, there = seq[:, :-1].ravel(), seq[:, 1:].ravel()
    for a in range(2):
        visits = int(np.sum(here == a))
        share = float(np.mean(there[here == a] == 1))
        assert abs(share - P[a, 1]) <= 5 * np.sqrt(P[a, 0] * P[a, 1] / visits), (a, share)
    first = float(np.mean(seq[:, 0] == 1))  # uniform initial distribution by default
    assert abs(first - 0.5) <= 5 * np.sqrt(0.25 / 50)
    # long-run share of graph 1: the stationary distribution (2/3, 1/3) of P
    assert abs(float(np.mean(seq[:, 200:] == 1)) - 1 / 3) < 0.05


def test_audit_of_a_switching_design_says_it_needs_one_graph(switched_design):
    from dpdesign.analysis.audit import audit
    from dpdesign.core.errors import DpdesignInputError

    # it named an argument audit does not have ("Pass degrees= or sequence=")
    with pytest.raises(DpdesignInputError, match="^design: .*switching graphs.*verify") as info:
        audit(switched_design, trials=200, steps=10, rng=0)
    assert "degrees=" not in str(info.value)


def test_unproven_switching_consensus_has_an_infinite_rate_not_nan():
    from dpdesign import analyze

    d = analyze(A2, B2, np.eye(2), [nx.path_graph(4), nx.cycle_graph(4)], K=[[10.0, 30.0]], L=0.5 * np.eye(2), g=0.95, c=1.0)
    # K = [10, 30] is unstable on each graph alone (independent: the largest |eig| at lambda_N = 4)
    assert max(abs(np.linalg.eigvals(A2 - 4 * B2 @ np.array([[10.0, 30.0]])))) > 1
    assert not d.certified and not d.consensus.switching.proven
    assert d.rate == np.inf and d.rate_parts["consensus"] == np.inf


@pytest.mark.slow
def test_load_design_reproduces_a_switching_designs_epsilon():
    d = dp.design_gains(A2, B2, np.eye(2), [nx.path_graph(4), nx.cycle_graph(4)], 5.0, method="riccati")
    again = dp.load_design(d.to_dict())
    # analyze priced the gains with the Stein certificate only (3.2630 where the design claimed 3.2551); with
    # method="lmi" on a directed set it came back above eps_star and refused
    assert again.certified, again.failing
    np.testing.assert_allclose(again.epsilon_i, d.epsilon_i, rtol=1e-12)


def _switched_pair_loss(K, L, degrees, c, g, m=1.0, alpha=0.5, signs=None):
    """Loss of one adjacent pair along a degree sequence, by direct simulation (full order, C = I).

    beta(k+1) = (A - L C - d(k) B K) beta(k) + L dy(k), dy(k) = m alpha^k e_j (times ``signs``),
    loss = sum_k ||beta(k)||_1 / (c g^k), the worst output j: a lower bound on any sound epsilon.
    """
    A, B, C = A2, B2, np.eye(2)
    worst = 0.0
    for j in range(2):
        beta, loss = np.zeros(2), 0.0
        for k, d in enumerate(degrees):
            loss += np.abs(beta).sum() / (c * g**k)
            dy = np.zeros(2)
            dy[j] = m * alpha**k * (1.0 if signs is None else signs[k])
            beta = (A - L @ C - d * B @ K) @ beta + L @ dy
        worst = max(worst, loss)
    return worst


def test_analyze_switching_epsilon_bounds_every_simulated_pair_and_no_single_accounting_beats_it():
    """Agent 0 has degree 1, 2, 3 on the path, cycle and star: pairs simulated along fixed,
    periodic and random degree sequences never beat its epsilon, and the claim is never above
    the Stein-only accounting (adding the LMI certificate can only tighten a sound bound)."""
    from dpdesign import analyze
    from dpdesign.privacy import Neighbouring
    from dpdesign.privacy.switching import switching_epsilon
    from dpdesign.privacy.switching_rates import switching_privacy
    from dpdesign.synthesis import observer_gain
    from dpdesign.model.system import as_system

    graphs = [nx.path_graph(4), nx.cycle_graph(4), nx.star_graph(3)]
    K, L, g = np.array([[0.1, 0.3]]), 0.5 * np.eye(2), 0.97
    d = analyze(A2, B2, np.eye(2), graphs, K=K, L=L, g=g, c=1.0)
    assert [int(np.asarray(G.degree(0))) for G in graphs] == [1, 2, 3]
    steps = 600  # (alpha / g)^k and the contraction make the tail negligible
    gen = np.random.default_rng(3)
    sequences = [np.full(steps, deg) for deg in (1, 2, 3)]
    sequences += [np.resize(pattern, steps) for pattern in ([1, 3], [3, 1], [1, 2, 3], [3, 3, 1])]
    sequences += [gen.choice([1, 2, 3], steps) for _ in range(5)]
    losses = [_switched_pair_loss(K, L, seq, 1.0, g) for seq in sequences]
    losses += [_switched_pair_loss(K, L, sequences[2], 1.0, g, signs=gen.choice([-1.0, 1.0], steps)) for _ in range(3)]
    assert max(losses) <= d.epsilon_i[0] * (1 + 1e-9), (max(losses), d.epsilon_i[0])
    assert max(losses) >= 0.2 * d.epsilon_i[0]  # the claim is not vacuous on this example
    system = as_system(A2, B2, np.eye(2))
    stein = switching_epsilon(switching_privacy(system, d.network.degree_table, K, observer_gain(system, L=L)),
                              np.ones(4), np.full(4, g), Neighbouring(1.0, 0.5))
    assert np.all(d.epsilon_i <= stein * (1 + 1e-12))


def test_consensus_gain_takes_a_networkx_graph_and_checks_its_method():
    from dpdesign.core.errors import DpdesignInputError
    from dpdesign.model.network import as_network
    from dpdesign.synthesis import consensus_gain, given_consensus_gain

    G = nx.path_graph(4)
    # like switching_consensus_gain, which takes anything as_switching_network does (an AttributeError before)
    net = as_network(G)
    raw, wrapped = consensus_gain(A2, B2, G, method="riccati"), consensus_gain(A2, B2, net, method="riccati")
    np.testing.assert_array_equal(raw.K, wrapped.K)
    assert given_consensus_gain(A2, B2, raw.K, G).radius == wrapped.radius
    # an unknown method ran "auto" silently
    with pytest.raises(DpdesignInputError, match="^method: "):
        consensus_gain(A2, B2, net, method="Riccati")


def test_switching_conditions_cite_the_observer_they_use():
    d = dp.design_gains(A2, B2, np.array([[1.0, 0.0]]), [nx.path_graph(4), nx.cycle_graph(4)], 5.0, observer="reduced",
                     method="riccati")
    cited = " ".join(c.theorem for c in d.conditions)
    assert "full order" not in cited.replace("Theorem 1 (consensus, full order)", ""), cited
    assert "Theorem 9 (private consensus, reduced order)" in cited and "switching accountant" in cited


@pytest.mark.slow
def test_free_c_meets_the_budget_exactly_after_pricing():
    from dpdesign import analyze, design_gains

    graphs = [nx.path_graph(4), nx.cycle_graph(4), nx.star_graph(3)]
    d = design_gains(A2, B2, np.eye(2), graphs, 4.0, c=None, method="riccati")
    # c = None picks the least c_i: every epsilon_i is the budget (epsilon is exactly 1/c)
    np.testing.assert_allclose(d.epsilon_i, 4.0, rtol=1e-9)
    again = analyze(A2, B2, np.eye(2), graphs, K=d.K, L=d.L, g=d.g, c=d.c, eps_star=4.0)
    assert again.certified
    np.testing.assert_allclose(again.epsilon_i, d.epsilon_i, rtol=1e-12)
