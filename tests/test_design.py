import json
import re

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.budget.decay import G_MARGIN
from dpdesign.examples import example1, example2
from dpdesign.analysis.pairs import worst_pair


def test_example2_close_to_paper():
    ex = example2()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha,
                   observer="reduced", T=ex.T, accountant="paper")
    # paper: epsilon = 4.4 with g_i ~ U[0.9, 0.95], c_i ~ U[0.5, 0.54]; the spread of those draws is 4.1..4.7
    assert 4.0 < d.epsilon < 4.8
    assert d.certified


def test_example1_both_accountants():
    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    # l_i = |0.7 - 0.18 d| + 0.45 = 0.61 for degree 3; Corollary 5 (closed-form epsilon, full order) by hand for agent 0:
    l = 0.61
    by_hand = ex.m * ex.g * 0.95 / (ex.c * (ex.g - l) * (ex.g - ex.alpha))
    assert np.allclose(d.epsilon_i_paper, by_hand)
    assert np.all(d.epsilon_i_tight < d.epsilon_i_paper)
    assert d.certified


def test_budget_is_spent():
    """g_i is the smallest decay that meets the budget: a slightly faster decay, analysed afresh, overspends it."""
    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 3.0, c=ex.c, m=ex.m, alpha=ex.alpha, method="riccati")
    assert d.epsilon <= 3.0 * (1 + 1e-12)
    floor = max(d.rate_parts["consensus"], d.rate_parts["observer"])
    free = ~np.isclose(d.g, floor)
    assert np.any(free)
    faster = np.where(free, d.g * (1 - 1e-6), d.g)
    again = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=d.K, L=d.L, g=faster, c=ex.c, m=ex.m, alpha=ex.alpha)
    assert np.all(again.epsilon_i[free] > 3.0)


def test_paper_method_solves_cdp1_quadratic():
    """Theorem 5 (design for a privacy budget, full order)'s g_i puts Corollary 5 (closed-form epsilon, full order)'s closed form, evaluated here by hand from K and L, exactly on the budget."""
    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha, method="paper")
    assert d.accountant == "paper"
    M = ex.A - d.L @ ex.C - 3.0 * ex.B @ d.K  # Petersen graph: every degree is 3
    l, L_norm = np.abs(M).sum(axis=0).max(), np.abs(d.L).sum(axis=0).max()
    by_hand = ex.m * d.g * L_norm / (1.2 * (d.g - l) * (d.g - ex.alpha))
    assert np.allclose(by_hand, 5.0, rtol=1e-9)


def test_c_none_meets_budget_at_fastest_rate():
    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 2.0, c=None, m=ex.m, alpha=ex.alpha)
    assert np.allclose(d.epsilon_i, 2.0)
    # g sits at the fastest decay the gains allow: their rate, or just above rho(M_i) and alpha
    floor = max(d.rate_parts["consensus"], d.rate_parts["observer"])
    domain = next(c for c in d.conditions if c.name.startswith("sound accountant domain"))
    assert np.all(np.isclose(d.g, floor) | np.isclose(domain.value, -G_MARGIN))


@pytest.mark.parametrize("method", ["auto", "riccati"])
def test_infeasible_budget_names_a_c_that_works(method):
    ex = example1()
    with pytest.raises(dp.BudgetInfeasibleError, match="Raise c above") as info:
        dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 0.01, c=1.0, m=ex.m, alpha=ex.alpha, method=method)
    found = re.findall(r"(?:Raise c above:? |agent \d+: )([0-9.]+(?:e[+-]?\d+)?)", str(info.value))
    c_needed = max(float(x) for x in found)
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 0.01, c=1.01 * c_needed, m=ex.m, alpha=ex.alpha, method=method)
    assert d.certified


def _cdppp_counterexample():
    A = np.array([[0.3, 0.1], [0.8, 1.05]])
    return A, np.array([[0.0], [1.0]]), np.array([[0.0, 1.0]])


def test_paper_reduced_formula_too_small_is_refused():
    """A system where Corollary 10 (closed-form epsilon, reduced order) (Lbar terms dropped) is beaten by an adjacent pair: design_gains refuses it."""
    A, B, C = _cdppp_counterexample()
    with pytest.raises(dp.UnsoundClaimError, match="claims 5, the sound accountant gives 6.655") as info:
        dp.design_gains(A, B, C, nx.petersen_graph(), 5.0, observer="reduced", T=np.eye(2), L=[[0.3]], c=1.0, method="paper")
    refused = info.value.design
    assert not refused.certified and any(name.startswith("no adjacent pair") for name in refused.failing)
    # the pair search (independent of the accountants) beats the claim, and the sound value covers it
    loss, _ = worst_pair(refused, 0, rng=0)
    assert refused.epsilon_i_paper[0] < loss <= refused.epsilon_i_tight[0] * (1 + 1e-9)


def test_paper_method_with_sound_accountant_is_honoured():
    A, B, C = _cdppp_counterexample()
    d = dp.design_gains(A, B, C, nx.petersen_graph(), 5.0, observer="reduced", T=np.eye(2), L=[[0.3]], c=1.0, method="paper",
                        accountant="tight")
    assert d.accountant == "sound" and d.certified and d.epsilon <= 5.0 * (1 + 1e-9)
    loss, _ = worst_pair(d, 0, rng=0)
    assert loss <= d.epsilon_i[0] * (1 + 1e-9)


def test_to_dict_round_trip():
    ex = example2()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 6.0, observer="reduced", T=ex.T, c=ex.c, m=ex.m, alpha=ex.alpha)
    data = json.loads(json.dumps(d.to_dict()))
    again = dp.load_design(data).to_dict()
    assert again == data
    assert "epsilon" in d.report()


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        ({"eps_star": -1}, dp.DpdesignInputError, "eps_star"),
        ({"m": 0}, dp.DpdesignInputError, "m:"),
        ({"alpha": 1.0}, dp.DpdesignInputError, "alpha"),
        ({"c": [1.0, 2.0]}, dp.DpdesignInputError, "10 numbers"),
        ({"c": -1.0}, dp.DpdesignInputError, "c:"),
        ({"observer": "half"}, dp.DpdesignInputError, "observer"),
        ({"method": "magic"}, dp.DpdesignInputError, "method"),
        ({"accountant": "loose"}, dp.DpdesignInputError, "accountant"),
    ],
)
def test_bad_design_arguments(kwargs, exc, match):
    ex = example1()
    args = {"eps_star": 5.0}
    args.update(kwargs)
    eps = args.pop("eps_star")
    with pytest.raises(exc, match=match):
        dp.design_gains(ex.A, ex.B, ex.C, ex.graph, eps, **args)


def test_unknown_keyword_is_type_error():
    ex = example1()
    with pytest.raises(TypeError):
        dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, gamma=0.3)


# --------------------------------------------------------------------------- regressions: nothing wrong comes back silently


def test_design_arrays_are_read_only():
    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha)
    for name in ("K", "L", "g", "c", "epsilon_i", "epsilon_i_tight", "epsilon_i_paper"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(d, name)[...] = 0.1
    with pytest.raises(TypeError):
        d.rate_parts["noise"] = 0.1
    for name in ("A", "B", "C"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(d.system, name)[0, 0] = 9.0


@pytest.mark.parametrize("method", ["paper", "riccati", "lmi"])
def test_paper_accountant_with_c_none_is_finite_or_refused(method, rng):
    """Random systems: c=None under the paper's accountant returned c = nan, epsilon = nan (30 of 30) before.

    Now each random draw is refused (InfeasibleDesignError) or certified with finite numbers;
    and on Example 1, where the paper's hypotheses hold, the least c is returned: the paper's
    epsilon is linear in 1/c, so every agent meets the budget with equality.
    """
    from dpdesign.bench import random_case

    def check(d):
        assert d.certified and np.all(np.isfinite(d.c)) and np.all(d.c > 0)
        np.testing.assert_allclose(d.epsilon_i, 5.0, rtol=1e-9)
        # the sound accountant must not exceed the claim (the rule that makes a paper claim acceptable)
        assert np.all(d.epsilon_i_tight <= d.epsilon_i * (1 + 1e-9))

    for _ in range(6):
        A, B, C, G = random_case(rng)
        try:
            d = dp.design_gains(A, B, C, G, 5.0, c=None, method=method, accountant="paper")
        except dp.InfeasibleDesignError:
            continue
        check(d)
    ex = example1()
    check(dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=None, m=ex.m, alpha=ex.alpha, method=method, accountant="paper"))


def test_explicit_accountant_is_honoured():
    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha, method="paper", accountant="sound")
    assert d.accountant == "sound" and np.allclose(d.epsilon_i, d.epsilon_i_tight)
    # "tight", the sound accountant's earlier name, is an alias: the same design, reported as "sound"
    alias = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha, method="paper", accountant="tight")
    assert alias.accountant == "sound" and np.array_equal(alias.epsilon_i, d.epsilon_i) and np.array_equal(alias.g, d.g)
    assert dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha, method="paper").accountant == "paper"
    assert dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha, method="riccati").accountant == "sound"


@pytest.mark.parametrize("given", [{"K": np.diag([0.05, -0.02])}, {"L": [[0.03]]}])
def test_reduced_gains_need_their_transform(given):
    ex = example2()
    with pytest.raises(dp.DpdesignInputError, match=r"^T: .*Example 2 uses T"):
        dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 6.0, observer="reduced", c=ex.c, m=ex.m, alpha=ex.alpha, **given)
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 6.0, observer="reduced", T=ex.T, c=ex.c, m=ex.m, alpha=ex.alpha, **given)
    assert d.certified and np.allclose(d.T, ex.T)
    with pytest.raises(dp.DpdesignInputError, match="^T: "):
        dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, observer="reduced")


def test_transform_with_full_observer_is_refused():
    ex = example1()
    with pytest.raises(dp.DpdesignInputError, match="^T: expected None for the full-order observer"):
        dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, T=np.eye(2))


def test_huge_onset_is_inf_and_uncertified():
    """analyze(max_onset=10**9) reported certified=True with epsilon inf; the loss of a late onset grows like g^-k0."""
    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha, max_onset=10**9)
    assert d.epsilon == np.inf and not d.certified
    assert any(name.startswith("claimed epsilon finite") for name in d.failing)
    assert "certified: NO" in d.report()


@pytest.mark.parametrize("kwargs, match", [
    ({"eps_star": "5"}, "^eps_star: expected a positive finite number; found '5'"),
    ({"eps_star": True}, "^eps_star"),
    ({"c": np.ones((2, 5))}, r"^c: .*shape \(2, 5\)"),
    ({"m": 1 + 2j}, "^m: "),
    ({"max_onset": True}, "^max_onset"),
    ({"accountant": "tight ", "method": "paper"}, "^accountant"),
])
def test_bad_values_are_refused_at_the_door(kwargs, match):
    ex = example1()
    args = {"eps_star": 5.0, **kwargs}
    with pytest.raises(dp.DpdesignInputError, match=match):
        dp.design_gains(ex.A, ex.B, ex.C, ex.graph, args.pop("eps_star"), **args)


def test_complex_and_missing_matrices_are_named():
    ex = example1()
    with pytest.raises(dp.DpdesignInputError, match="^A: .*complex"):
        dp.design_gains(np.array(ex.A) + 1e-3j, ex.B, ex.C, ex.graph, 5.0)
    with pytest.raises(dp.DpdesignInputError, match="^A: expected a numeric matrix; found None"):
        dp.design_gains(None, ex.B, ex.C, ex.graph, 5.0)
    with pytest.raises(dp.DpdesignInputError, match="^B: expected entries of modulus at most"):
        dp.design_gains(ex.A, 1e200 * np.eye(2), ex.C, ex.graph, 5.0)


def test_python_control_call_style():
    import control

    ex = example1()
    sys_ = control.ss(ex.A, ex.B, ex.C, 0, dt=True)
    a = dp.design_gains(sys_, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha)
    b = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha)
    assert np.allclose(a.K, b.K) and np.allclose(a.g, b.g)
    keyword = dp.design_gains(sys_, graph=ex.graph, eps_star=5.0, c=1.2, m=ex.m, alpha=ex.alpha)
    assert np.allclose(keyword.g, b.g)
    given = dp.analyze(sys_, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    assert np.isclose(given.epsilon, dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m,
                                                alpha=ex.alpha).epsilon)


def test_report_has_no_negative_zero():
    ex = example2()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 6.0, observer="reduced", T=ex.T, c=ex.c, m=ex.m, alpha=ex.alpha)
    assert not re.search(r"-0\.(?!\d*[1-9])", d.report())


@pytest.mark.parametrize("edit, match", [
    (lambda r: r.pop("K"), "missing \\['K'\\]"),
    (lambda r: r.__setitem__("edges", [[0, 1.5, 1.0]]), "data\\['edges'\\]"),
    (lambda r: r.__setitem__("edges", [[0, 10, 1.0]]), "data\\['edges'\\]"),
    (lambda r: r.__setitem__("edges", [[0, 1, 1.0], [0, 1, 1.0]]), "each edge once"),
    (lambda r: r.__setitem__("agents", "10"), "data\\['agents'\\]"),
    (lambda r: r.__setitem__("method", "bogus"), "data\\[.method.\\]: expected one of"),
    (lambda r: r.__setitem__("observer", "partial"), "data\\[.observer.\\]: expected one of"),
    (lambda r: r.__setitem__("g", "fast"), "^g: "),
])
def test_load_design_validates(edit, match):
    ex = example1()
    record = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha).to_dict()
    edit(record)
    with pytest.raises(dp.DpdesignInputError, match=match):
        dp.load_design(record)
    with pytest.raises(dp.DpdesignInputError, match="^data: "):
        dp.load_design([1, 2])


# --------------------------------------------------------------------------- citations follow the observer

def _cited(text: str) -> set[tuple[str, int]]:
    return {(kind, int(n)) for kind, n in re.findall(r"\b(Theorem|Corollary) (\d+)\b", text)}


def _order_of(kind: str, number: int) -> str:
    """The paper's own table says which observer a numbered result is about."""
    from dpdesign.core.citations import result
    name = result(kind, number).name
    return "reduced" if name.endswith("reduced order") else ("full" if name.endswith("full order") else "neither")


@pytest.mark.parametrize("observer", ["full", "reduced"])
@pytest.mark.parametrize("accountant", ["tight", "paper"])
def test_report_cites_only_its_own_observer(observer, accountant):
    """A reduced-order design cites Theorems 6, 7, 9 and Corollaries 6, 10; a full-order one 1, 2, 4 and 1, 5."""
    ex = example2() if observer == "reduced" else example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha,
                   observer=observer, T=ex.T, accountant=accountant)
    cited = _cited(d.report()) | _cited(" ".join(c.theorem for c in d.conditions))
    assert cited, "the report cites no result"
    assert {_order_of(*item) for item in cited} == {observer}, sorted(cited)
    expected = {("Theorem", 1), ("Theorem", 2), ("Theorem", 4), ("Corollary", 1), ("Corollary", 5)}
    if observer == "reduced":
        expected = {(kind, n + 5) for kind, n in expected}
    assert cited == expected


def test_plot_rate_citation_follows_the_observer():
    import matplotlib
    matplotlib.use("Agg")
    from dpdesign.plots import _rate_theorem
    ex = example2()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha,
                   observer="reduced", T=ex.T)
    assert _rate_theorem(d) == "Theorem 7"
    assert _rate_theorem(None) == "Theorem 2"


# --------------------------------------------------------------------------- agent names

NAMES = ["alice", "bob", "carol", "dave", "eve"]


def _named(graph: nx.Graph) -> nx.Graph:
    return nx.relabel_nodes(graph, dict(enumerate(NAMES)))


def test_named_agents_are_reported_recorded_and_restored():
    """Agents keep their networkx names through the report, the JSON record and load_design."""
    ex = example1()
    G = _named(nx.cycle_graph(5))
    d = dp.design_gains(ex.A, ex.B, ex.C, G, 5.0, c=0.5, m=ex.m, alpha=ex.alpha)
    assert d.network.labels == tuple(NAMES)
    table = d.report().split("eps paper")[1].split("\n\n")[0]
    rows = [line.split()[0] for line in table.strip().splitlines()]
    assert rows == NAMES
    record = json.loads(json.dumps(d.to_dict()))
    assert record["labels"] == NAMES
    back = dp.load_design(record)
    assert back.network.labels == tuple(NAMES) and back.epsilon == d.epsilon
    assert [line.split()[0] for line in back.report().split("eps paper")[1].split("\n\n")[0].strip().splitlines()] == NAMES


def test_matrix_input_names_agents_by_position_and_old_records_load():
    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, nx.to_numpy_array(ex.graph), K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    assert d.network.labels == tuple(range(10))
    record = d.to_dict()
    del record["labels"]  # a record written before names were kept
    assert dp.load_design(record).network.labels == tuple(range(10))


def test_tuple_names_survive_json():
    ex = example1()
    G = nx.grid_2d_graph(2, 3)
    d = dp.design_gains(ex.A, ex.B, ex.C, G, 5.0, c=0.5, m=ex.m, alpha=ex.alpha)
    back = dp.load_design(json.loads(json.dumps(d.to_dict())))
    assert back.network.labels == tuple(G) == d.network.labels


def test_switching_names_agree_across_graphs():
    from dpdesign.core.errors import GraphError
    from dpdesign.model.switching import as_switching_network
    a, b = _named(nx.cycle_graph(5)), _named(nx.path_graph(5))
    sw = as_switching_network([a, nx.to_numpy_array(nx.star_graph(4)), b])
    assert sw.labels == tuple(NAMES) and all(g.labels == tuple(NAMES) for g in sw.graphs)
    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, [a, b], 8.0, c=0.5, m=ex.m, alpha=ex.alpha)
    back = dp.load_design(json.loads(json.dumps(d.to_dict())))
    assert back.network.labels == tuple(NAMES) and all(g.labels == tuple(NAMES) for g in back.network.graphs)
    other = nx.relabel_nodes(nx.path_graph(5), dict(enumerate("vwxyz")))
    with pytest.raises(GraphError, match="node labels|agent names"):
        as_switching_network([a, other])
    from dpdesign.model.network.graph import as_network
    with pytest.raises(GraphError, match="agent names"):
        as_switching_network([as_network(a), as_network(other)])
