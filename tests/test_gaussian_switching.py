"""Gaussian noise on switching graphs: the accountant against a brute-force adversary, the design, its record and refusals.

The adversary does not read the accountant: it runs agent i's observer and control from
:mod:`dpdesign.model.protocol` on the difference of two adjacent output streams (every
received broadcast fixed, so only the agent's own estimate moves; the protocol is linear,
so the difference run is the difference of the two runs), along degree sequences drawn
from the switching set, over every vertex sequence of the l1 balls, and prices each pair
by ``mu^2 = sum_k ||beta(k)||_2^2 / (c g^k)^2``.
"""

import itertools
import re
from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import dpdesign as dp
from dpdesign.core.errors import BudgetInfeasibleError, DpdesignInputError
from dpdesign.examples import example1, example2
from dpdesign.model.protocol import control, estimate, observer_step, protocol_matrices
from dpdesign.model.switching import as_switching_network
from dpdesign.privacy import Neighbouring, switching_privacy
from dpdesign.privacy.gaussian import gaussian_delta, gaussian_epsilon, gaussian_mu
from dpdesign.privacy.gaussian_switching import (
    gaussian_switching_bound,
    gaussian_switching_mu,
)

from .strategies import state_matrices

DELTA = 1e-6
#: The least found / claimed mu measured on the cases below (0.969 to 1.000 was seen); the bound is not vacuous.
RATIO_FLOOR = 0.9

A2 = np.array([[1.0, 0.1], [0.0, 1.0]])
B2 = np.array([[0.0], [1.0]])


def _star8():
    """star(8) with its centre at agent 3 (relabelled: the centre is not an end of the path)."""
    return nx.relabel_nodes(nx.star_graph(7), {i: (i + 3) % 8 for i in range(8)})


def _petersen_plus():
    P = nx.petersen_graph()
    P.add_edges_from([(0, 2), (1, 3)])
    return P


def _case(name):
    """(system, observer-like, switching network, g, m, alpha) of a named case."""
    if name == "double integrator, cycle/star/path(8)":
        system = dp.as_system(A2, B2, np.eye(2))
        obs = SimpleNamespace(observer="full", L=0.5 * np.eye(2), coordinates=None, K=np.array([[0.05, 0.1]]))
        return system, obs, as_switching_network([nx.cycle_graph(8), _star8(), nx.path_graph(8)]), 0.9, 1.0, 0.5
    if name == "Example 1, Petersen / Petersen + 2 edges":
        ex = example1()
        system = dp.as_system(ex.A, ex.B, ex.C)
        obs = SimpleNamespace(observer="full", L=ex.L, coordinates=None, K=ex.K)
        return system, obs, as_switching_network([nx.petersen_graph(), _petersen_plus()]), 0.92, ex.m, ex.alpha
    if name == "directed cycle(6) / cycle + chords":
        system = dp.as_system(A2, B2, np.eye(2))
        obs = SimpleNamespace(observer="full", L=0.5 * np.eye(2), coordinates=None, K=np.array([[0.05, 0.1]]))
        ring = nx.cycle_graph(6, create_using=nx.DiGraph)
        chords = ring.copy()
        chords.add_edges_from([(0, 3), (1, 4), (4, 0)])  # in-degrees 2 at agents 0, 3, 4
        return system, obs, as_switching_network([ring, chords]), 0.9, 1.0, 0.5
    ex = example2()  # reduced order: the measured output is released
    system = dp.as_system(ex.A, ex.B, ex.C)
    obs = SimpleNamespace(observer="reduced", L=ex.L, coordinates=system.reduced(ex.T), K=ex.K)
    return system, obs, as_switching_network([ex.graph, nx.star_graph(9)]), 0.93, ex.m, ex.alpha


CASES = ["double integrator, cycle/star/path(8)", "Example 1, Petersen / Petersen + 2 edges", "Example 2 (reduced), K10-matching / star(10)",
         "directed cycle(6) / cycle + chords"]


def adversary_mu(system, obs, switching, agent, g, c, m, alpha, *, inputs=4, prefix=7, steps=120, onset=0):
    """The largest mu over degree sequences (graph sequences of ``prefix`` steps, then held or repeated) x vertex sequences.

    ``onset`` k0 delays the pair: ``dy(k0 + s) = +-m alpha^s e_j`` (the envelope ``m alpha^(k - k0)``).
    """
    P = protocol_matrices(SimpleNamespace(system=system, observer=obs.observer, coordinates=obs.coordinates, K=obs.K, L=obs.L))
    table = switching.degree_table[:, agent]
    graph_seqs = np.array(list(itertools.product(range(switching.count), repeat=prefix)))
    held = np.concatenate([graph_seqs, np.repeat(graph_seqs[:, -1:], steps - prefix, axis=1)], axis=1)
    cycled = np.tile(graph_seqs, (1, -(-steps // prefix)))[:, :steps]
    degrees = np.unique(table[np.concatenate([held, cycled])], axis=0)  # (S, steps): only the agent's degree matters
    q = system.q
    units = np.concatenate([np.eye(q), -np.eye(q)])
    choice = np.array(list(itertools.product(range(2 * q), repeat=inputs - 1)))
    choice = np.hstack([np.zeros((len(choice), 1), int), choice])  # dy and -dy give the same mu: fix the first
    dy = np.zeros((len(choice), steps + 1, q))
    dy[:, onset:onset + inputs] = units[choice] * (m * alpha ** np.arange(inputs))[None, :, None]
    x = np.zeros((degrees.shape[0], len(choice), P.p))
    mu2 = np.zeros(x.shape[:2])
    for k in range(steps):
        y, y_next = np.broadcast_to(dy[:, k], x.shape[:2] + (q,)), np.broadcast_to(dy[:, k + 1], x.shape[:2] + (q,))
        beta = estimate(P, x, y)
        mu2 += np.einsum("svi,svi->sv", beta, beta) / (c * g**k) ** 2
        u = control(P, -degrees[:, k][:, None, None] * beta)  # the received broadcasts are the same in both runs
        x = observer_step(P, x, y, y_next, u)
    return float(np.sqrt(mu2.max()))


def responses(system, obs, degrees, g, alpha, steps):
    """The scaled response ``g^-k beta(k)`` of each single input ``dy(s) = alpha^s e_j`` along a degree sequence.

    Run through the protocol's own update on the difference of two runs, all inputs at once:
    a (steps q) x (steps p) matrix whose product with a vertex sequence is the pair's response.
    """
    P = protocol_matrices(SimpleNamespace(system=system, observer=obs.observer, coordinates=obs.coordinates, K=obs.K, L=obs.L))
    q = system.q
    count = steps * q
    dy = np.zeros((count, steps + 1, q))
    dy[np.arange(count), np.repeat(np.arange(steps), q), np.tile(np.arange(q), steps)] = np.repeat(alpha ** np.arange(steps), q)
    x = np.zeros((count, P.p))
    out = np.zeros((count, steps, P.p))
    for k in range(steps):
        beta = estimate(P, x, dy[:, k])
        out[:, k] = beta / g**k
        x = observer_step(P, x, dy[:, k], dy[:, k + 1], control(P, -degrees[k] * beta))
    return out.reshape(count, -1)


def alternating_max(M, q, rng, starts=12, sweeps=300):
    """The largest ||v M|| found over vertex sequences (one +-e_j per step) by alternating maximisation from several starts."""
    steps = M.shape[0] // q
    best = 0.0
    for s in range(starts):
        v = rng.standard_normal((steps, q)) if s else np.ones((steps, q))
        value = 0.0
        for _ in range(sweeps):
            j = np.argmax(np.abs(v), axis=1)
            vertex = np.zeros((steps, q))
            vertex[np.arange(steps), j] = np.where(v[np.arange(steps), j] < 0, -1.0, 1.0)
            z = vertex.ravel() @ M
            new = float(np.linalg.norm(z))
            if new <= value * (1 + 1e-13):
                break
            value, v = new, (M @ z).reshape(steps, q)
        best = max(best, value)
    return best


#: (alpha, g, the most the bound may exceed the best long pair): measured 1.50, 1.69 and 1.0000001 (the triangle bound
#: alone: 2.25, 2.61 and 1.004).
SLOW_FADING = [(0.9, 0.95, 1.55), (0.95, 0.99, 1.75), (0.5, 0.99, 1.001)]


@pytest.mark.parametrize("alpha, g, within", SLOW_FADING)
def test_slowly_fading_secrets_long_pairs_stay_below_the_bound_which_stays_close(alpha, g, within, rng):
    """alpha / g near 1: the worst pairs are long, which short vertex enumerations miss.

    An alternating-maximisation adversary over 300 to 560 steps, along held, alternating and
    random degree sequences, never beats the bound; and the bound (after the overlap
    refinement) stays within ``within`` times the best such pair.
    """
    system = dp.as_system(A2, B2, np.eye(2))
    obs = SimpleNamespace(observer="full", L=0.5 * np.eye(2), coordinates=None, K=np.array([[0.1, 0.3]]))
    sw = as_switching_network([nx.path_graph(4), nx.cycle_graph(4)])  # agents 0 and 3 switch between degrees 1 and 2
    priv = switching_privacy(system, sw.degree_table, obs.K, obs)
    mu = gaussian_switching_mu(priv, np.ones(4), np.full(4, g), Neighbouring(1.0, alpha))[0]
    steps = int(np.ceil(np.log(1e-9) / np.log(alpha / g)))
    signals = [np.full(steps, 1.0), np.full(steps, 2.0), np.tile([1.0, 2.0], steps)[:steps], *(rng.choice([1.0, 2.0], steps) for _ in range(2))]
    found = max(alternating_max(responses(system, obs, d, g, alpha, steps), 2, rng, starts=4) for d in signals)
    assert found <= mu * (1 + 1e-9)
    assert mu <= within * found, (mu, found)


@pytest.mark.parametrize("name", CASES)
def test_no_pair_the_adversary_finds_beats_the_claim(name):
    system, obs, sw, g, m, alpha = _case(name)
    priv = switching_privacy(system, sw.degree_table, obs.K, obs)
    c = 1.3
    mu = gaussian_switching_mu(priv, np.full(sw.N, c), np.full(sw.N, g), Neighbouring(m, alpha))
    eps = gaussian_epsilon(DELTA, mu)
    ratios = []
    for cl in priv.classes:
        i = cl.agents[0]
        found = adversary_mu(system, obs, sw, i, g, c, m, alpha, inputs=4 if system.q > 1 else 7, prefix=6 if sw.count > 2 else 7)
        assert float(gaussian_delta(eps[i], found)) <= DELTA * (1 + 1e-9)
        assert found <= mu[i] * (1 + 1e-9)
        ratios.append(found / mu[i])
    print(f"{name}: found / claimed mu per class {np.round(ratios, 3)}")
    assert min(ratios) >= RATIO_FLOOR


def test_onsets_are_covered():
    """Reduced order (the first input enters differently from a delayed one): pairs starting at k0 <= K0 stay below the claim."""
    system, obs, sw, g, m, alpha = _case(CASES[2])
    priv = switching_privacy(system, sw.degree_table, obs.K, obs)
    K0, c = 3, 1.3
    mu = gaussian_switching_mu(priv, np.full(sw.N, c), np.full(sw.N, g), Neighbouring(m, alpha, max_onset=K0))
    plain = gaussian_switching_mu(priv, np.full(sw.N, c), np.full(sw.N, g), Neighbouring(m, alpha))
    cl = next(cl for cl in priv.classes if not cl.fixed)
    i = cl.agents[0]
    found = [adversary_mu(system, obs, sw, i, g, c, m, alpha, inputs=6, prefix=6, onset=k0) for k0 in (1, K0)]
    assert max(found) <= mu[i] * (1 + 1e-9)
    assert found[1] > plain[i]  # the onset pair beats the absolute-time claim: the onset bound is needed
    assert found[1] >= RATIO_FLOOR * mu[i]


@settings(max_examples=4, deadline=None)
@given(A=state_matrices(2, (0.4, 0.9)), seed=st.integers(0, 2**16))
def test_sound_and_monotone_on_drawn_systems(A, seed):
    """Random 2-state plants and gains on two degrees: brute force never beats the bound, which decreases in g and
    is never above its one-input ("triangle") version."""
    gen = np.random.default_rng(seed)
    B, C = gen.normal(size=(2, 1)), gen.normal(size=(1, 2))
    K, L = 0.1 * gen.normal(size=(1, 2)), 0.3 * gen.normal(size=(2, 1))
    system = dp.as_system(A, B, C)
    obs = SimpleNamespace(observer="full", L=L, coordinates=None, K=K)
    sw = as_switching_network([nx.path_graph(3), nx.cycle_graph(3)])  # agents 0 and 2: degrees {1, 2}
    priv = switching_privacy(system, sw.degree_table, K, obs)
    cl = priv.classes[int(priv.class_of[0])]
    g = max(cl.rate_lyapunov, 0.5) + 0.5 * (1 - max(cl.rate_lyapunov, 0.5))
    assume(g < 0.99)
    nb = Neighbouring(1.0, 0.5)
    mu = gaussian_switching_mu(priv, np.ones(3), np.full(3, g), nb)
    found = adversary_mu(system, obs, sw, 0, g, 1.0, 1.0, 0.5, inputs=6, prefix=6, steps=200)
    assert found <= mu[0] * (1 + 1e-9)
    assert found >= 0.5 * mu[0]  # 0.86 to 1.00 (median 0.98) was measured on 18 seeded draws
    higher = gaussian_switching_mu(priv, np.ones(3), np.full(3, g + 0.3 * (1 - g)), nb)
    assert higher[0] <= mu[0] * (1 + 1e-9)
    assert mu[0] <= gaussian_switching_mu(priv, np.ones(3), np.full(3, g), nb, bound="triangle")[0] * (1 + 1e-12)


def test_the_bound_s_lower_pair_is_a_real_pair():
    """The pair behind ``lower``, run through the protocol along its signal (held), has at least that mu and at most the bound."""
    system, obs, sw, g, m, alpha = _case(CASES[1])
    priv = switching_privacy(system, sw.degree_table, obs.K, obs)
    cl = next(cl for cl in priv.classes if not cl.fixed)
    sb = gaussian_switching_bound(cl, g, Neighbouring(m, alpha))
    P = protocol_matrices(SimpleNamespace(system=system, observer="full", coordinates=None, K=obs.K, L=obs.L))
    steps = 200
    degs = np.array(sb.signal + (sb.signal[-1],) * (steps - len(sb.signal)))
    dy = np.zeros((steps + 1, system.q))
    dy[: len(sb.dy)] = sb.dy
    x, mu2 = np.zeros((1, P.p)), 0.0
    for k in range(steps):
        mu2 += float(np.sum(x**2)) / g ** (2 * k)
        x = observer_step(P, x, dy[k][None], dy[k + 1][None], control(P, -degs[k] * x))
    assert sb.lower <= np.sqrt(mu2) * (1 + 1e-9) <= sb.value * (1 + 1e-9)
    assert sb.lower >= 0.9 * sb.value  # the search closes most of the gap


@pytest.fixture(scope="module")
def small():
    """Gains certified on a path/cycle(4) switching set (the double integrator)."""
    return {"A": A2, "B": B2, "C": np.eye(2), "K": [[0.1, 0.3]], "L": 0.5 * np.eye(2), "m": 1.0, "alpha": 0.5}


GRAPHS = [nx.path_graph(4), nx.cycle_graph(4)]
#: With c = 1 these gains meet this budget only with g_i above their own rate 0.979 (epsilon 4.26 at g = 0.99, 4.15 at g -> 1).
BUDGET = 4.2


@pytest.fixture(scope="module")
def gaussian_design(small):
    """c free: g_i at the gains' fastest rate and the least c_i there (every mu_i is the budget's mu)."""
    s = small
    return dp.design_gains(s["A"], s["B"], s["C"], GRAPHS, BUDGET, K=s["K"], L=s["L"], c=None, m=s["m"], alpha=s["alpha"],
                           noise="gaussian", delta=DELTA)


def test_design_meets_the_budget_and_records_mu(gaussian_design):
    d = gaussian_design
    assert d.certified and d.switching and d.noise == "gaussian" and d.delta == DELTA
    # epsilon_i is the Gaussian mechanism's at delta of the recorded mu_i, and c free puts every mu_i on the budget
    np.testing.assert_allclose(d.epsilon_i, gaussian_epsilon(DELTA, d.mu_i), rtol=1e-12)
    np.testing.assert_allclose(d.mu_i, gaussian_mu(BUDGET, DELTA), rtol=1e-9)
    assert np.all(gaussian_delta(BUDGET, d.mu_i) <= DELTA * (1 + 1e-9))
    # the recorded mu_i is the accountant's at the schedule, and g_i is the gains' own rate (plus the margin)
    assert np.all(gaussian_switching_mu(d.switching_privacy, d.c, d.g, Neighbouring(d.m, d.alpha)) <= d.mu_i * (1 + 1e-12))
    assert np.max(d.g) <= max(d.rate_parts["consensus"], d.rate_parts["observer"]) + 1.01e-3
    assert "gaussian_switching" in " ".join(d.notes)


def test_record_round_trip_and_compose(gaussian_design):
    d = gaussian_design
    back = dp.load_design(d.to_dict())
    assert back.certified and back.noise == "gaussian" and back.delta == d.delta and back.switching
    np.testing.assert_allclose(back.mu_i, d.mu_i, rtol=1e-12)
    # R runs: sensitivity mu sqrt(R) (Gaussian composition), against the closed form of the mechanism
    assert dp.compose(d, runs=4) == pytest.approx(float(gaussian_epsilon(DELTA, 2.0 * d.mu)), rel=1e-12)
    assert dp.compose(d, runs=4) < 4 * d.epsilon


def test_verify_holds_on_a_switching_gaussian_design_and_no_pair_beats_it(gaussian_design):
    """verify's own pair search (by mu, along the agent's switching degrees) and its consensus check on a real design."""
    report = dp.verify(gaussian_design, rng=5, audit_trials=0)  # steps and trials chosen from its slow rate 0.979
    assert report.holds, report.report()
    privacy = report.privacy
    assert privacy.noise == "gaussian" and privacy.delta == DELTA
    found_mu = np.array([cl.found_mu for cl in privacy.tightness])
    found_eps = np.array([cl.worst_found for cl in privacy.tightness])
    claimed = np.array([cl.claimed_epsilon for cl in privacy.tightness])
    # every pair found is a real pair: delta(eps_i; mu_pair) <= delta, and the search comes close to the sound mu
    assert np.all(gaussian_delta(claimed, found_mu) <= DELTA * (1 + 1e-9))
    assert np.min(found_mu / np.array([cl.sound_mu for cl in privacy.tightness])) >= RATIO_FLOOR
    assert privacy.worst_loss == pytest.approx(float(np.max(found_eps)), rel=1e-12)


def test_looseness_of_a_gaussian_switching_design_is_in_mu(small, gaussian_design):
    """switching_looseness in the Gaussian geometry: every number a mu, real pairs below the sound mu, and close to it.

    The fixed-graph column is checked against an independent route: the same gains and
    schedule analysed on the one graph (the cycle) where the class's degree is held.
    """
    from dpdesign.analysis.looseness import switching_looseness

    d, s = gaussian_design, small
    rows = switching_looseness(d, max_period=2, candidates=4)
    assert {r.measure for r in rows} == {"mu"} and sorted(a for r in rows for a in r.agents) == list(range(4))
    cycle = dp.analyze(s["A"], s["B"], s["C"], GRAPHS[1], K=s["K"], L=s["L"], g=d.g, c=d.c, m=s["m"], alpha=s["alpha"],
                       noise="gaussian", delta=DELTA)
    checked = False
    for r in rows:
        rep = r.agents[0]
        row = (f"degrees {r.degrees}: sound {r.sound:.6g} fixed {r.fixed_worst:.6g} periodic {r.periodic_worst:.6g} "
               f"along {r.periodic_sequence} search lower {r.search_lower:.6g} ratio {r.ratio:.5f}")
        assert r.sound <= d.mu_i[rep] * (1 + 1e-12), row
        assert max(r.periodic_worst, r.search_lower) <= r.sound * (1 + 1e-9), row
        assert 1 - 1e-9 <= r.ratio <= 1 / RATIO_FLOOR, row
        if r.degrees == (2.0,):  # the middle of the path: degree 2 in both graphs, so its class never switches
            assert r.fixed_worst == pytest.approx(cycle.mu_i[rep], rel=1e-9), row
            assert r.sound == pytest.approx(r.fixed_worst, rel=1e-9), row
            checked = True
    assert checked


def test_markov_switching_is_priced_for_every_signal(small, gaussian_design):
    """A Markov chain's paths are signals: its design is priced like arbitrary switching among the same graphs."""
    s, d = small, gaussian_design
    sw = as_switching_network(GRAPHS, transition=[[0.9, 0.1], [0.2, 0.8]])
    markov = dp.analyze(s["A"], s["B"], s["C"], sw, K=s["K"], L=s["L"], g=d.g, c=d.c, m=s["m"], alpha=s["alpha"],
                        noise="gaussian", delta=DELTA)
    assert markov.network.kind == "Markov chain" and markov.certified
    np.testing.assert_allclose(markov.mu_i, d.mu_i, rtol=1e-12)


@pytest.mark.slow
def test_runs_are_priced_on_switching_graphs(small):
    """c given and the budget binding (g_i above the gains' rate): the root solve on the switching bound, over 4 runs."""
    s = small
    d = dp.design_gains(s["A"], s["B"], s["C"], GRAPHS, BUDGET, K=s["K"], L=s["L"], c=2.0, m=s["m"], alpha=s["alpha"],
                        noise="gaussian", delta=DELTA, runs=4)
    assert d.certified and d.runs == 4
    assert np.max(d.g) > max(d.rate_parts["consensus"], d.rate_parts["observer"]) + 1e-3
    # four runs of mu_i compose to one mechanism of 2 mu_i, within (eps_star, delta), and tight (the root)
    assert float(np.max(d.mu_i)) * 2 == pytest.approx(gaussian_mu(BUDGET, DELTA), rel=1e-4)
    assert float(np.max(d.mu_i)) * 2 <= gaussian_mu(BUDGET, DELTA) * (1 + 1e-9)
    assert dp.compose(d, runs=4) <= BUDGET * (1 + 1e-9)


def test_one_graph_switching_set_equals_the_fixed_graph_design():
    ex = example1()
    kw = {"K": ex.K, "L": ex.L, "c": 1.2, "m": ex.m, "alpha": ex.alpha, "noise": "gaussian", "delta": DELTA}
    fixed = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 1.5, method="riccati", **kw)
    one = dp.design_gains(ex.A, ex.B, ex.C, [ex.graph], 1.5, **kw)
    assert one.switching and not fixed.switching and one.certified
    # the budget binds (g above the gains' floor): both solve the same root, the switching one to xtol 1e-6
    assert np.all(fixed.g > max(fixed.rate_parts["consensus"], fixed.rate_parts["observer"]) + 1e-3)
    np.testing.assert_allclose(one.g, fixed.g, rtol=1e-6)
    np.testing.assert_allclose(one.mu_i, fixed.mu_i, rtol=1e-6)
    assert one.epsilon <= 1.5 * (1 + 1e-9)


def _refusal_numbers(text):
    least_c = float(re.search(r"Raise c to at least ([0-9.e+-]+?)[;\s]", text).group(1))
    least_eps = float(re.search(r"raise eps_star above ([0-9.e+-]+?)\.?\s", text).group(1))
    return least_c, least_eps


def test_an_unreachable_budget_names_the_least_c_and_eps_star(small):
    s = small
    with pytest.raises(BudgetInfeasibleError) as info:
        dp.design_gains(s["A"], s["B"], s["C"], GRAPHS, 2.0, K=s["K"], L=s["L"], c=1.0, m=s["m"], alpha=s["alpha"],
                        noise="gaussian", delta=DELTA)
    least_c, least_eps = _refusal_numbers(str(info.value))
    # recomputed from the accountant at g -> 1: the worst mu's epsilon at delta, and the c that brings mu to mu_star
    system = dp.as_system(s["A"], s["B"], s["C"])
    obs = SimpleNamespace(observer="full", L=s["L"], coordinates=None)
    priv = switching_privacy(system, as_switching_network(GRAPHS).degree_table, np.array(s["K"]), obs)
    worst = float(np.max(gaussian_switching_mu(priv, np.ones(4), np.full(4, 1 - 1e-9), Neighbouring(s["m"], s["alpha"]))))
    assert least_eps == pytest.approx(float(gaussian_epsilon(DELTA, worst)), rel=2e-3)
    assert least_c == pytest.approx(worst / gaussian_mu(2.0, DELTA), rel=2e-3)
    assert least_eps > 2.0 and least_c > 1.0


@pytest.mark.slow
def test_the_named_least_c_is_certified(small):
    s = small
    with pytest.raises(BudgetInfeasibleError) as info:
        dp.design_gains(s["A"], s["B"], s["C"], GRAPHS, 2.0, K=s["K"], L=s["L"], c=1.0, m=s["m"], alpha=s["alpha"],
                        noise="gaussian", delta=DELTA)
    least_c, _ = _refusal_numbers(str(info.value))
    d = dp.design_gains(s["A"], s["B"], s["C"], GRAPHS, 2.0, K=s["K"], L=s["L"], c=least_c * 1.001, m=s["m"], alpha=s["alpha"],
                        noise="gaussian", delta=DELTA)
    assert d.certified and d.epsilon <= 2.0 * (1 + 1e-9)


def test_laplace_runs_on_switching_graphs_name_the_fix(small):
    s = small
    with pytest.raises(DpdesignInputError, match="noise='gaussian'"):
        dp.design_gains(s["A"], s["B"], s["C"], GRAPHS, 2.0, K=s["K"], L=s["L"], c=0.4, runs=3)
