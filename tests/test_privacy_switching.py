"""The switching accountant against exact pair losses along fixed, periodic and random signals, the fixed accountant and the budget."""

import dataclasses
import functools
import itertools
from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import dpdesign as dp
from dpdesign.core.errors import BudgetInfeasibleError
from dpdesign.examples import example1, example2
from dpdesign.analysis.looseness import switching_looseness
from dpdesign.analysis.pairs import search_worst_pair
from dpdesign.budget.switching import switching_decay, switching_noise_schedule
from dpdesign.privacy import Neighbouring, full_order_dynamics, switching_bound, switching_epsilon, switching_privacy
from dpdesign.privacy.switching import periodic_degree_sequences
from dpdesign.privacy.switching_rates import product_rates
from dpdesign.model.switching import as_switching_network
from dpdesign.synthesis.lmi import lyapunov_program

from .strategies import state_matrices


def small_design(A, B, C, K, L, g, alpha=0.5, c=1.0, max_onset=None):
    return dp.analyze(A, B, C, nx.path_graph(4), K=K, L=L, g=g, c=c, m=1.0, alpha=alpha, max_onset=max_onset)


def case_full():
    """A 3-state full-order case whose switched rate exceeds both fixed rates (seeded search, kept)."""
    A = np.array([[0.9, 0.3, 0.0], [-0.2, 0.7, 0.25], [0.1, 0.0, 0.8]])
    B = np.array([[0.0], [0.4], [1.0]])
    C = np.array([[1.0, 0.0, 0.5]])
    K = np.array([[0.05, 0.1, 0.12]])
    L = np.array([[0.3], [0.1], [0.2]])
    return A, B, C, K, L


def switching_of(design, graphs):
    sw = as_switching_network(graphs)
    priv = switching_privacy(design.system, sw.degree_table, design.K, design.observer_gain, lyapunov_program=lyapunov_program)
    return sw, priv, dataclasses.replace(design, network=sw)


@functools.lru_cache(maxsize=None)
def full_case_privacy():
    """The case_full gains on a path and a star (the accounting inputs do not depend on g)."""
    A, B, C, K, L = case_full()
    return switching_of(small_design(A, B, C, K, L, g=0.9), [nx.path_graph(4), nx.star_graph(3)])


def full_case(g, max_onset=None):
    A, B, C, K, L = case_full()
    sw, priv, _ = full_case_privacy()
    d = small_design(A, B, C, K, L, g=g, max_onset=max_onset)
    return d, priv, dataclasses.replace(d, network=sw)


def signals(degrees, rng, random=2, length=9):
    seqs = periodic_degree_sequences(degrees, 3)
    seqs += [np.array(degrees, float)[rng.integers(0, len(degrees), size=length)] for _ in range(random)]
    return seqs


def worst_along(design, agent, seqs, candidates=8):
    return max(search_worst_pair(design, agent, rng=0, candidates=candidates, degrees=s).loss for s in seqs)


# --------------------------------------------------------------------------- rates


@settings(max_examples=4)
@given(A=state_matrices(3, (0.3, 0.9)), scale=st.floats(0.02, 0.3), seed=st.integers(0, 2**16))
def test_rates_are_ordered_and_the_lyapunov_rate_is_checked_from_its_matrices(A, scale, seed):
    gen = np.random.default_rng(seed)
    B, C = gen.normal(size=(3, 1)), gen.normal(size=(1, 3))
    K, L = scale * gen.normal(size=(1, 3)), scale * gen.normal(size=(3, 1))
    obs = SimpleNamespace(observer="full", L=L, coordinates=None)
    sys_ = dp.as_system(A, B, C)
    table = np.array([[1.0, 2.0, 3.0], [3.0, 2.0, 1.0]])
    priv = switching_privacy(sys_, table, K, obs, lyapunov_program=lyapunov_program)
    plain = switching_privacy(sys_, table, K, obs)  # Stein certificates only: sound, possibly a higher rate
    for cl, cp in zip(priv.classes, plain.classes):
        assert cl.rate_lyapunov <= cp.rate_lyapunov * (1 + 1e-9) or cl.lift != cp.lift
        assert cp.rate_upper >= cl.rate_lower * (1 - 1e-12)
    for cl in plain.classes + priv.classes:
        F = full_order_dynamics(A, B, C, K, L, np.array(cl.degrees)).F
        fixed = max(float(np.max(np.abs(np.linalg.eigvals(f)))) for f in F)
        assert cl.rate_fixed == pytest.approx(fixed, rel=1e-9)
        assert cl.rate_upper >= cl.rate_lower * (1 - 1e-12) and cl.rate_lower >= fixed * (1 - 1e-12)
        # brute force: every product of length 2 has rho^(1/2) <= JSR <= rate_upper
        for f1 in F:
            for f2 in F:
                assert float(np.max(np.abs(np.linalg.eigvals(f1 @ f2)))) ** 0.5 <= cl.rate_upper * (1 + 1e-9)
        P = 0.5 * (cl.P + cl.P.T)
        assert np.linalg.eigvalsh(P)[0] > 0
        # every product of lift factors contracts P by rate^(2 lift), checked here by brute force
        for idx in itertools.product(range(len(F)), repeat=cl.lift):
            prod = np.eye(3)
            for j in idx:
                prod = F[j] @ prod
            gap = np.linalg.eigvalsh(cl.rate_lyapunov ** (2 * cl.lift) * P - prod.T @ P @ prod)[0]
            assert gap >= -1e-10 * np.linalg.eigvalsh(P)[-1]
        assert cl.rate_upper <= cl.rate_lyapunov * (1 + 1e-12)


def test_product_rates_of_a_known_pair():
    # two nilpotent-like shears whose product has radius 4: JSR = 2 (Jungers' classic pair, scaled)
    F = np.array([[[0.0, 1.0], [0.0, 0.0]], [[0.0, 0.0], [1.0, 0.0]]]) * 0.5
    lower, upper = product_rates(F)
    assert lower == pytest.approx(0.5, rel=1e-12)  # rho(F1 F2)^(1/2) = 0.5, every product of the pair
    assert upper >= 0.5 * (1 - 1e-12)


# --------------------------------------------------------------------------- soundness against real pairs


def test_sound_against_pairs_along_signals_full_order(rng):
    d, priv, dsw = full_case(0.9)
    eps = switching_epsilon(priv, d.c, d.g, Neighbouring(d.m, d.alpha))
    for cl in priv.classes:
        rep = cl.agents[0]
        worst = worst_along(dsw, rep, signals(cl.degrees, rng))
        assert worst <= eps[rep] * (1 + 1e-9)


def test_sound_against_pairs_reduced_order(rng):
    ex = example2()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha, observer="reduced", T=ex.T)
    sw, priv, dsw = switching_of(d, [ex.graph, nx.star_graph(d.network.N - 1)])
    eps = switching_epsilon(priv, d.c, d.g, Neighbouring(d.m, d.alpha))
    for cl in priv.classes:
        rep = cl.agents[0]
        worst = worst_along(dsw, rep, signals(cl.degrees, rng, random=1))
        assert worst <= eps[rep] * (1 + 1e-9)


def test_sound_with_onsets(rng):
    d, priv, dsw = full_case(0.93, max_onset=4)
    eps = switching_epsilon(priv, d.c, d.g, Neighbouring(d.m, d.alpha, max_onset=4))
    eps0 = switching_epsilon(priv, d.c, d.g, Neighbouring(d.m, d.alpha))
    assert np.all(eps >= eps0)
    cl = priv.classes[0]
    rep = cl.agents[0]
    for seq in signals(cl.degrees, rng, random=1):
        for k0 in (1, 4):
            found = search_worst_pair(dsw, rep, rng=0, candidates=8, degrees=seq, onset=k0)
            assert found.loss <= eps[rep] * (1 + 1e-9)


@settings(max_examples=5)
@given(A=state_matrices(2, (0.3, 0.85)), scale=st.floats(0.05, 0.4), seed=st.integers(0, 2**16),
       degrees=st.lists(st.integers(1, 4), min_size=2, max_size=3, unique=True))
def test_sound_on_drawn_systems(A, scale, seed, degrees):
    gen = np.random.default_rng(seed)
    B, C = gen.normal(size=(2, 1)), gen.normal(size=(1, 2))
    K, L = scale * gen.normal(size=(1, 2)), scale * gen.normal(size=(2, 1))
    obs = SimpleNamespace(observer="full", L=L, coordinates=None)
    table = np.array([[float(x)] * 4 for x in degrees])  # every agent sees every degree
    priv = switching_privacy(dp.as_system(A, B, C), table, K, obs)
    cl = priv.classes[0]
    assume(cl.rate_lyapunov < 0.9)
    g = 0.5 * (max(cl.rate_lyapunov, 0.5) + 1.0)
    d = small_design(A, B, C, K, L, g=g)
    dsw = dataclasses.replace(d, network=SimpleNamespace(N=4, degree_table=table))
    eps = switching_epsilon(priv, d.c, d.g, Neighbouring(1.0, 0.5))
    seqs = periodic_degree_sequences(cl.degrees, 2) + [np.array(cl.degrees, float)[gen.integers(0, len(cl.degrees), size=7)]]
    worst = worst_along(dsw, 0, seqs, candidates=4)
    assert worst <= eps[0] * (1 + 1e-9)
    # the vertex search never exceeds its own one-input (triangle) case
    tri = switching_epsilon(priv, d.c, d.g, Neighbouring(1.0, 0.5), bound="triangle")
    assert eps[0] <= tri[0] * (1 + 1e-12)


# --------------------------------------------------------------------------- against the fixed accountant


def test_equals_fixed_accountant_when_the_degree_never_changes():
    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    # two different graphs in which every agent has the same degree (3-regular on 10 nodes)
    G2 = nx.random_regular_graph(3, 10, seed=4)
    assert np.all(np.array([G2.degree(i) for i in range(10)]) == d.network.degrees)
    sw, priv, _ = switching_of(d, [ex.graph, G2])
    assert all(cl.fixed for cl in priv.classes)
    eps = switching_epsilon(priv, d.c, d.g, Neighbouring(d.m, d.alpha))
    np.testing.assert_allclose(eps, d.epsilon_i_tight, rtol=1e-12)


def test_at_least_the_fixed_lower_bounds_and_monotone_in_g():
    d, priv, dsw = full_case(0.9)
    neighbouring = Neighbouring(1.0, 0.5)
    cl = priv.classes[0]
    values = [switching_bound(cl, g, neighbouring).value for g in (0.85, 0.9, 0.95, 0.99)]
    assert all(a >= b * (1 - 1e-9) for a, b in zip(values, values[1:]))
    sb = switching_bound(cl, 0.9, neighbouring)
    assert sb.lower <= sb.value and sb.lower > 0
    below = switching_bound(cl, cl.rate_lyapunov * 0.999, neighbouring)
    assert below.value == np.inf and "common-Lyapunov rate" in below.reason


# --------------------------------------------------------------------------- the budget


def budget_case(bound):
    _, priv, _ = full_case(0.9)
    neighbouring = Neighbouring(1.0, 0.5)
    c = np.full(4, 2.0)
    eps_star = 6.0
    g = switching_decay(priv, c, eps_star, neighbouring, floor=np.zeros(4), bound=bound)
    eps = switching_epsilon(priv, c, g, neighbouring, bound=bound)
    assert np.all(eps <= eps_star * (1 + 1e-12))
    assert np.all(eps >= eps_star * (1 - 1e-3))
    with pytest.raises(BudgetInfeasibleError, match="Raise c above"):
        switching_decay(priv, c, 0.05, neighbouring, floor=np.zeros(4), bound=bound)
    # a floor above the root is kept, and still meets the budget
    g_hi = switching_decay(priv, c, eps_star, neighbouring, floor=np.full(4, 0.99), bound=bound)
    assert np.all(g_hi == 0.99)


def test_budget_meets_eps_star_and_is_close_triangle():
    budget_case("triangle")


@pytest.mark.slow
def test_budget_meets_eps_star_and_is_close_vertex():
    budget_case("vertex")


# --------------------------------------------------------------------------- looseness


@pytest.mark.parametrize("which", ["full", "example2"])
def test_looseness_report(which):
    if which == "full":
        _, priv, dsw = full_case(0.93)
    else:
        ex = example2()
        d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha, observer="reduced", T=ex.T)
        _, priv, dsw = switching_of(d, [ex.graph, nx.star_graph(d.network.N - 1)])
    rows = switching_looseness(dsw, priv=priv, max_period=3, candidates=8)
    for r in rows:
        # the table is the failure message (pytest -rA or a failure shows it), never printed into the progress dots
        row = (f"{which} degrees {r.degrees}: sound {r.sound:.6g}  fixed-graph bound {r.fixed_worst:.6g}  "
               f"worst periodic pair {r.periodic_worst:.6g} along {r.periodic_sequence}  search lower {r.search_lower:.6g}  "
               f"ratio {r.ratio:.5f}")
        assert r.periodic_worst <= r.sound * (1 + 1e-9) and r.search_lower <= r.sound * (1 + 1e-9) and r.ratio >= 1 - 1e-9, row


# --------------------------------------------------------------------------- verify's privacy check on switching designs


def test_verify_privacy_check_on_a_switching_design():
    from dpdesign.analysis.verification.checks import privacy_check
    from dpdesign.analysis.verification.report import SwitchingPrivacyCheck

    d, priv, dsw = full_case(0.93)
    eps = switching_epsilon(priv, d.c, d.g, Neighbouring(d.m, d.alpha))
    honest = dataclasses.replace(dsw, epsilon_i=eps, epsilon_i_tight=eps)
    check = privacy_check(honest, np.random.default_rng(0), 2, 0, {})
    assert isinstance(check, SwitchingPrivacyCheck)
    assert check.holds and check.sound_holds and check.audit is None
    assert check.total_classes == 3 and check.searched_classes == 2 and check.sequences >= 2 + 2 + 3
    # the worst pair is real: its loss along its own signal, recomputed independently
    seq = np.array(check.worst_sequence)
    table = dsw.network.degree_table
    again = search_worst_pair(dsw, check.worst_agent, rng=0, degrees=table[seq, check.worst_agent])
    assert check.worst_loss <= eps[check.worst_agent] * (1 + 1e-9) and again.loss <= eps[check.worst_agent] * (1 + 1e-9)
    for row in check.tightness:
        assert row.worst_found <= row.sound_epsilon * (1 + 1e-9)
    # a claim below a fixed graph's worst pair is caught
    fixed_worst = max(search_worst_pair(dsw, 0, rng=0, sequence=[l]).loss for l in range(2))
    bad = dataclasses.replace(honest, epsilon_i=np.full(4, 0.97 * fixed_worst))
    assert not privacy_check(bad, np.random.default_rng(0), 1, 0, {}).holds


def test_noise_schedule_for_switching_graphs():
    _, priv, _ = full_case(0.9)
    neighbouring = Neighbouring(1.0, 0.5)
    g, c = switching_noise_schedule(priv, None, 5.0, neighbouring, np.zeros(4), bound="triangle")
    eps = switching_epsilon(priv, c, g, neighbouring, bound="triangle")
    np.testing.assert_allclose(eps, 5.0, rtol=1e-12)  # c is explicit: epsilon is proportional to 1/c
    domain = np.array([cl.rate_fixed if cl.fixed else cl.rate_lyapunov for cl in priv.classes])[priv.class_of]
    assert np.all(g > np.maximum(domain, 0.5))
    g2, c2 = switching_noise_schedule(priv, np.full(4, 2.0), 6.0, neighbouring, np.zeros(4), bound="triangle")
    assert np.all(switching_epsilon(priv, c2, g2, neighbouring, bound="triangle") <= 6.0)


def test_sound_and_close_against_brute_force_over_signals_and_signs():
    """Every sign sequence of 6 inputs and every degree sequence of 10 steps (then held): a vectorised naive simulation."""
    A = np.array([[0.6, 0.5], [-0.3, 0.7]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.3]])
    K = np.array([[0.1, 0.15]])
    L = np.array([[0.3], [0.2]])
    obs = SimpleNamespace(observer="full", L=L, coordinates=None)
    priv = switching_privacy(dp.as_system(A, B, C), np.array([[1.0], [3.0]]), K, obs)
    g, alpha = 0.9, 0.5
    eps = float(switching_epsilon(priv, [1.0], [g], Neighbouring(1.0, alpha))[0])
    J, S, T = 6, 10, 300
    signs = np.array(list(itertools.product([1.0, -1.0], repeat=J - 1)))
    signs = np.hstack([np.ones((len(signs), 1)), signs])  # dy and -dy lose the same
    degs = np.array(list(itertools.product([1.0, 3.0], repeat=S)))
    F = {d: A - L @ C - d * B @ K for d in (1.0, 3.0)}
    # x for every (degree sequence, sign sequence): (D, R, n)
    x = np.zeros((len(degs), len(signs), 2))
    loss = np.zeros((len(degs), len(signs)))
    for k in range(T):
        loss += np.abs(x).sum(axis=2) / g**k
        dk = degs[:, min(k, S - 1)]
        Fk = np.where(dk[:, None, None] == 1.0, F[1.0], F[3.0])  # (D, n, n)
        u = (signs[:, k] * alpha**k)[None, :, None] * L[:, 0][None, None, :] if k < J else 0.0
        x = np.einsum("dij,drj->dri", Fk, x) + u
    brute = float(loss.max())
    assert brute <= eps * (1 + 1e-9)
    assert eps <= 1.25 * brute  # the bound is not far above real pairs


def test_budget_refuses_jointly_unstable_dynamics_with_numbers():
    # each F(d) alone is stable (radius 0.5), but their products grow: no g < 1 prices every signal
    F0, F2 = np.array([[0.3, 1.5], [0.0, 0.3]]), np.array([[0.3, 0.0], [1.5, 0.3]])  # F(0), F(2); rho(F0 F2)^(1/2) > 1.5
    L = 0.5 * np.eye(2)
    A, B, C = F0 + L, np.eye(2), np.eye(2)
    K = (F0 - F2) / 2.0  # F(d) = A - LC - d BK
    obs = SimpleNamespace(observer="full", L=L, coordinates=None)
    priv = switching_privacy(dp.as_system(A, B, C), np.array([[0.0], [2.0]]), K, obs)
    cl = priv.classes[0]
    F = full_order_dynamics(A, B, C, K, L, np.array([0.0, 2.0])).F
    assert max(float(np.max(np.abs(np.linalg.eigvals(f)))) for f in F) < 1 <= cl.rate_lower
    with pytest.raises(BudgetInfeasibleError, match="joint spectral radius"):
        switching_decay(priv, [1.0], 5.0, Neighbouring(1.0, 0.5), floor=[0.0])
    assert switching_bound(cl, 0.99, Neighbouring(1.0, 0.5)).value == np.inf


def test_the_search_lower_bound_is_a_real_pair():
    """The pair behind SwitchingBound.lower, priced by pairs (the protocol's observer) along its signal, loses at least lower."""
    from dpdesign.analysis.pairs import MAX_PERIOD, pair_loss

    for which in ("full", "reduced"):
        if which == "full":
            d, priv, dsw = full_case(0.93)
        else:
            ex = example2()
            d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha, observer="reduced", T=ex.T)
            _, priv, dsw = switching_of(d, [ex.graph, nx.star_graph(d.network.N - 1)])
        neighbouring = Neighbouring(d.m, d.alpha)
        for cl in priv.classes:
            if cl.fixed:
                continue
            rep = cl.agents[0]
            sb = switching_bound(cl, float(d.g[rep]), neighbouring)
            held = np.array(sb.signal + (sb.signal[-1],) * (MAX_PERIOD - len(sb.signal)))
            exact = pair_loss(dsw, rep, sb.dy, degrees=held)
            assert sb.lower / d.c[rep] <= exact * (1 + 1e-9)
            assert exact <= sb.value / d.c[rep] * (1 + 1e-9)


@pytest.mark.parametrize("D, max_period", [(2, 6), (3, 4)])
def test_periodic_sequences_are_exactly_the_primitive_ones(D, max_period):
    """Each periodic signal is tried once: the sequences whose least period is their length, one per length p up
    to max_period.  Their count per length is the number of primitive words, sum over d | p of mu(d) D^(p/d)
    (Moebius inversion), and brute force over all D^p words finds the same set."""
    import itertools

    from dpdesign.privacy.switching import periodic_degree_sequences

    def mobius(k):
        out, x, f = 1, k, 2
        while f * f <= x:
            if x % f == 0:
                x //= f
                if x % f == 0:
                    return 0
                out = -out
            f += 1
        return -out if x > 1 else out

    degrees = tuple(float(d) for d in range(1, D + 1))
    got = [tuple(s) for s in periodic_degree_sequences(degrees, max_period)]
    assert len(got) == len(set(got))
    for p in range(1, max_period + 1):
        words = {w for w in itertools.product(degrees, repeat=p)
                 if not any(p % a == 0 and w == w[:a] * (p // a) for a in range(1, p))}
        assert {s for s in got if len(s) == p} == words
        assert len(words) == sum(mobius(d) * D ** (p // d) for d in range(1, p + 1) if p % d == 0)
