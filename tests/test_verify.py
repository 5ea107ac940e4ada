import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.analysis.simulation import simulate
from dpdesign.analysis.verification import verify as _verify
from dpdesign.examples import example1, example2


def _check_headline(report) -> None:
    """The headline's loss is the table's largest found loss; the named closest class is the table's closest to its claim."""
    p = report.privacy
    rows = p.tightness
    assert p.worst_loss == max(t.worst_found for t in rows)
    largest = max(rows, key=lambda t: t.worst_found)
    assert p.worst_agent in largest.agents or any(p.worst_agent in t.agents and t.worst_found == p.worst_loss for t in rows)
    closest = max(rows, key=lambda t: t.worst_found - t.claimed_epsilon)
    assert p.closest_loss - next(t.claimed_epsilon for t in rows if p.closest_agent in t.agents) == pytest.approx(
        closest.worst_found - closest.claimed_epsilon, abs=1e-12)
    text = " ".join(report.report().split())  # the report wraps its lines at 100 characters
    assert f"largest loss found {p.worst_loss:.5g} (agent {p.worst_agent}" in text
    assert f"closest to its claim: agent {p.closest_agent}, {p.closest_loss:.5g}" in text


def verify(design, **kwargs):
    """verify, with the headline checked against the tightness table on every design these tests build."""
    report = _verify(design, **kwargs)
    _check_headline(report)
    return report


def example_design(which):
    ex = example1() if which == 1 else example2()
    return dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha,
                      observer=ex.observer, T=ex.T)


def test_simulation_matches_independent_loop():
    """The vectorised simulator against a plain per-agent loop of eqs. (1), (6), (4)."""
    d = example_design(1)
    sim = simulate(d, steps=5, trials=1, rng=3)
    A, B, C, K, L = d.system.A, d.system.B, d.system.C, d.K, d.L
    Adj = d.network.adjacency.toarray()
    x, xh = sim.x[0, :, 0].copy(), np.zeros((10, 2))
    for k in range(5):
        theta = sim.theta[k, :, 0]
        u = np.array([K @ sum(Adj[i, j] * (theta[j] - xh[i]) for j in range(10)) for i in range(10)])
        xh = np.array([A @ xh[i] + B @ u[i] + L @ (C @ x[i] - C @ xh[i]) for i in range(10)])
        x = np.array([A @ x[i] + B @ u[i] for i in range(10)])
        assert np.allclose(sim.x[k + 1, :, 0], x) and np.allclose(sim.xhat[k + 1, :, 0], xh)


@pytest.mark.parametrize("which", [1, 2])
def test_statistics_mode_removes_only_the_agreement(which):
    """record="stats" recentres on the network average: same errors as the full arrays, no rounding floor."""
    ex = example1() if which == 1 else example2()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 3.0, c=1.0, m=ex.m, alpha=ex.alpha, observer=ex.observer, T=ex.T)
    stats = simulate(d, steps=25, trials=40, rng=3, record="stats")
    arrays = simulate(d, steps=25, trials=40, rng=3, record="all")
    dev = arrays.x - arrays.x.mean(axis=1, keepdims=True)
    assert np.allclose(stats.consensus_ms, np.einsum("kitd,kitd->kt", dev, dev).mean(axis=1), rtol=1e-8)
    assert np.allclose(stats.consensus_ms, arrays.consensus_ms, rtol=1e-8)
    # A has the eigenvalue 1.2: without recentring the error stops at a rounding floor near k = 65
    long = simulate(d, steps=150, trials=40, rng=3, record="stats").consensus_ms
    slope = np.exp(np.polyfit(np.arange(100, 151), np.log(long[100:]), 1)[0] / 2)
    assert slope == pytest.approx(d.rate, abs=0.01)


def test_default_horizon_is_the_first_step_where_the_rate_has_fallen_by_1e8():
    from dpdesign.analysis.verification import verification_steps

    def brute_force(rate: float) -> int:
        """The first k with rate^k <= 1e-8, counted step by step, then held in [60, 5000]."""
        k, power = 0, 1.0
        while power > 1e-8 and k < 5000:
            k, power = k + 1, power * rate
        return min(5000, max(60, k))

    rates = np.r_[np.linspace(0.05, 0.9995, 157), 0.5, 0.95, 0.99, 0.9999]
    assert [verification_steps(float(r)) for r in rates] == [brute_force(float(r)) for r in rates]


def test_noise_reproducible_and_scaled():
    d = example_design(1)
    a = simulate(d, steps=3, trials=4000, rng=1)
    b = simulate(d, steps=3, trials=4000, rng=1)
    assert np.array_equal(a.theta, b.theta)
    eta = a.theta[2] - a.xhat[2]
    # Laplace(b) has mean |eta| = b
    assert np.allclose(np.mean(np.abs(eta), axis=(1, 2)), d.c * d.g**2, rtol=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("which", [1, 2])
def test_examples_confirmed(which):
    d = example_design(which)
    r = verify(d, trials=400, steps=100, rng=0, audit_trials=4000)
    assert r.holds
    assert abs(r.consensus.empirical_rate - r.consensus.theoretical_rate) < 0.03
    assert r.privacy.worst_loss <= d.epsilon_i.max()
    assert r.privacy.audit_lower <= d.epsilon


@pytest.mark.slow
def test_false_claim_caught():
    A = np.array([[0.3, 0.1], [0.8, 1.05]])
    B, C = np.array([[0.0], [1.0]]), np.array([[0.0, 1.0]])
    with pytest.raises(dp.UnsoundClaimError) as info:
        dp.design_gains(A, B, C, nx.petersen_graph(), 5.0, observer="reduced", T=np.eye(2), L=[[0.3]], c=1.0, method="paper")
    d = info.value.design
    r = verify(d, trials=200, steps=60, rng=0, audit_trials=4000)
    assert not r.privacy.holds and not r.holds
    assert r.privacy.worst_loss > r.privacy.claimed_epsilon
    assert "violating pair" in r.report()


def test_falsely_small_rate_fails():
    import dataclasses

    d = example_design(1)
    honest = verify(d, trials=200, steps=100, rng=0, audit_trials=0)
    assert honest.consensus.rate_holds and honest.consensus.holds
    lie = verify(dataclasses.replace(d, rate=d.rate - 0.02), trials=200, steps=100, rng=0, audit_trials=0)
    assert not lie.consensus.rate_holds and not lie.consensus.holds and not lie.holds
    assert "rate:      FAILS" in lie.report()


def test_coincident_radii_rate_not_a_false_alarm():
    """Paper's gains at eps* = 3, c = 1.2: g_i = consensus radius = 0.84, so ms error ~ k^p 0.84^(2k).

    The log-linear fit reads 0.844 (its whole CI above 0.84 + 0.001); the fit with log k does not.
    """
    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 3.0, c=1.2, m=ex.m, alpha=ex.alpha, K=ex.K, L=ex.L)
    assert d.rate_parts["noise"] == pytest.approx(d.rate_parts["consensus"])
    r = verify(d, trials=200, steps=60, rng=0, audit_trials=0)
    c = r.consensus
    assert c.coincident and c.rate_interval[0] > d.rate + 1e-3
    assert c.poly_interval[0] <= d.rate + 1e-3
    assert c.rate_holds and "k^p" in r.report()


def test_search_agents_honoured_and_tightness_certificate():
    d = example_design(1)  # random g_i: ten classes
    r = verify(d, trials=50, steps=60, rng=0, search_agents=5, audit_trials=0)
    assert r.privacy.searched_classes == 5 and r.privacy.total_classes == 10
    full = verify(d, trials=50, steps=60, rng=0, audit_trials=0)
    assert len(full.privacy.tightness) == 10
    for t in full.privacy.tightness:
        assert t.worst_found <= t.sound_epsilon * (1 + 1e-9)
        assert t.gap == pytest.approx(t.sound_epsilon / t.worst_found - 1)
    data = full.to_dict()
    import json

    json.dumps(data)
    assert len(data["privacy"]["tightness"]) == 10 and "gap" in full.report()
    import matplotlib

    matplotlib.use("Agg")
    from dpdesign.plots import plot_tightness

    ax = plot_tightness(full)
    assert "Tightness" in ax.get_title() and "10 of 10" in ax.get_title()


def test_verify_runs_the_audit():
    d = example_design(1)
    r = verify(d, trials=50, steps=60, rng=0, audit_trials=2000)
    assert r.privacy.audit is not None and 0 <= r.privacy.audit_lower <= d.epsilon_i_tight.max()
    assert len(r.audit_samples) == 2


@pytest.mark.parametrize("kwargs, match", [
    ({"trials": 0}, "trials"),
    ({"trials": "5"}, "trials"),
    ({"steps": -1}, "steps"),
    ({"steps": 10**9}, "steps"),
    ({"steps": 100000, "trials": 100000}, "steps x trials"),
    ({"tolerance": -1.0}, "tolerance"),
    ({"search_agents": 0}, "search_agents"),
    ({"audit_trials": 5}, "audit_trials"),
    ({"rate_tolerance": 2.0}, "rate_tolerance"),
    ({"rng": "garbage"}, "rng"),
    ({"progress": "yes"}, "progress"),
])
def test_verify_door_checks(kwargs, match):
    d = example_design(1)
    with pytest.raises(dp.DpdesignInputError, match=match):
        verify(d, **kwargs)


def test_verify_rejects_non_design():
    with pytest.raises(dp.DpdesignInputError, match="design"):
        verify({})


def test_verify_measures_the_agreement_deviation(monkeypatch):
    """verify's noise-only run measures E||xbar - xbar_0||^2; a wrong prediction (doubled) is caught."""
    from dataclasses import replace

    import dpdesign.analysis.verification.checks as V
    from dpdesign.examples import example2

    ex = example2()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 6.0, observer="reduced", T=ex.T, c=ex.c, m=ex.m, alpha=ex.alpha)
    r = verify(d, trials=200, steps=40, rng=1, audit_trials=0)
    acc = r.accuracy
    assert acc.holds and acc.trials == V.ACCURACY_RUNS and "accuracy check: holds" in r.report()
    assert np.all((acc.lower <= acc.measured) & (acc.measured <= acc.upper))
    assert np.all((acc.lower < acc.predicted) & (acc.predicted < acc.upper))
    assert r.to_dict()["accuracy"]["trials"] == V.ACCURACY_RUNS
    real = V.design_accuracy  # the exact accuracy the check compares with (dpdesign.accuracy's, without its door check)
    for factor in (2.0, 0.5):  # a doubled and a halved prediction are both caught
        monkeypatch.setattr(V, "design_accuracy", lambda design, steps=None, f=factor: replace(
            real(design, steps=steps), agreement_msd=f * real(design, steps=steps).agreement_msd))
        wrong = verify(d, trials=200, steps=40, rng=1, audit_trials=0)
        assert not wrong.accuracy.holds and not wrong.holds, factor


def test_headline_is_the_largest_loss_on_random_designs():
    """On random systems and graphs (distinct claims per class), worst_loss is the table's largest found loss."""
    rng = np.random.default_rng(7)
    built = 0
    for seed in range(12):
        n = int(rng.integers(2, 4))
        A = np.diag(rng.uniform(0.4, 1.15, n)) + 0.1 * rng.standard_normal((n, n))
        B = np.eye(n)[:, :1] + 0.1 * rng.standard_normal((n, 1))
        C = np.eye(n)[:1]
        G = nx.gnp_random_graph(8, 0.45, seed=seed)
        if not nx.is_connected(G):
            continue
        try:
            d = dp.design_gains(A, B, C, G, float(rng.uniform(2, 6)), c=float(rng.uniform(0.8, 2)), m=1.0, alpha=0.5)
        except dp.DpdesignError:
            continue
        verify(d, trials=20, steps=40, rng=seed, audit_trials=0)
        built += 1
        if built == 3:
            break
    assert built == 3


def test_tiny_run_measures_the_accuracy_whatever_the_trials():
    """A 10-agent design with trials=20: the noise-only run takes its own 50 runs (it fits easily) and is measured."""
    d = example_design(1)
    r = verify(d, trials=20, steps=40, rng=0, audit_trials=0)
    assert r.accuracy.trials >= 50 and "memory" not in r.report()


def _ring_with_chords_reduced():
    """A reduced-order design (n = 3, q = 2) on a directed 6-ring with chords (0, 3), (2, 5), c = 50: g_i = consensus radius."""
    G = nx.DiGraph()
    G.add_edges_from([(i, (i + 1) % 6) for i in range(6)] + [(0, 3), (2, 5)])
    A = np.array([[0.3, 0.2, 0.0], [0.1, 1.05, 0.3], [0.1, 0.0, 0.8]])
    B, C = np.array([[0.0], [1.0], [0.5]]), np.array([[0, 1.0, 0], [0, 0, 1.0]])
    return dp.design_gains(A, B, C, G, 5.0, c=50.0, m=1.0, alpha=0.5, observer="reduced")


def _false_alarm_designs():
    ex = example1()
    return {
        "example1, g_i = consensus radius": dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha),
        "paper gains, eps* = 3": dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 3.0, c=1.2, m=ex.m, alpha=ex.alpha, K=ex.K, L=ex.L),
        "reduced 6-ring with chords": _ring_with_chords_reduced(),
        "example1's own g_i (distinct radii)": example_design(1),
    }


def test_coinciding_radii_at_40_trials_hold():
    """The reduced 6-ring whose g_i equals the consensus radius: with 40 runs the plain fit's CI lies above
    claim + tolerance (the k r^(2k) transient), but not beyond the transient bias bound, so the verdict holds."""
    from dpdesign.analysis.verification.checks import consensus_check
    from dpdesign.analysis.verification.fit import verification_steps

    d = _ring_with_chords_reduced()
    assert d.certified and d.rate_parts["noise"] == pytest.approx(d.rate_parts["consensus"])
    # the noise-free protocol (c = 0) contracts at the claim over a long window (complex modes make short windows wobble)
    import dataclasses

    quiet = simulate(dataclasses.replace(d, c=np.zeros(6)), steps=400, trials=1, rng=0, record="stats").consensus_ms
    assert np.exp(np.polyfit(np.arange(100, 401), np.log(quiet[100:]), 1)[0] / 2) <= d.rate + 1e-3
    fails = 0
    for seed in range(5):
        cons, _ = consensus_check(d, verification_steps(d.rate), 40, np.random.default_rng(seed), None, 1e-3, False, {})
        fails += not cons.rate_holds
        assert cons.transient_factor > 1.01 and cons.coincident
    assert fails == 0


@pytest.mark.slow
def test_rate_verdict_false_alarm_rate_on_certified_designs():
    """The rate test's false-alarm rate, measured: certified designs (coinciding radii included), 20..500 runs.

    Nominal: at most 2.5% (the lower end of a 95% bootstrap interval above the claim, which the
    transient allowance only lowers).  160 verdicts; more than 8 false alarms (5%) fails.
    """
    from dpdesign.analysis.verification.checks import consensus_check
    from dpdesign.analysis.verification.fit import verification_steps

    alarms, total = 0, 0
    for d in _false_alarm_designs().values():
        steps = verification_steps(d.rate)
        for trials in (20, 40, 100, 500):
            for seed in range(10):
                cons, _ = consensus_check(d, steps, trials, np.random.default_rng([seed, trials]), None, 1e-3, False, {})
                alarms += not cons.rate_holds
                total += 1
    assert total == 160 and alarms <= 8, f"{alarms} false alarms in {total}"


def test_verify_chooses_its_runs_within_a_stated_budget():
    """trials=None: a pilot sizes the runs for the precision targets, within the time budget the report states."""
    from dpdesign.analysis.verification.plan import MAX_AUTO_TRIALS, MIN_TRIALS

    d = example_design(1)
    r = verify(d, rng=0, audit_trials=0)
    plan = r.plan
    assert plan.chosen and MIN_TRIALS <= r.trials <= MAX_AUTO_TRIALS and r.trials == plan.trials
    assert r.simulation.consensus_trials.shape[1] == r.trials and r.steps == plan.steps
    assert "time budget of 40 s" in r.report() and r.to_dict()["plan"]["trials"] == r.trials
    if plan.trials == plan.for_precision:
        # the precision target: a rate CI half-width near rate_tolerance (twice it, for the pilot's own error)
        lo, hi = r.consensus.rate_interval
        assert (hi - lo) / 2 <= 2 * r.consensus.rate_tolerance
    # a budget no run fits: the floor of runs, and the report says the budget was exceeded
    tight = verify(d, rng=0, audit_trials=0, time_budget=1e-6)
    assert tight.trials == MIN_TRIALS and "floor" in tight.report() and "over the budget" in tight.report()


def test_explicit_steps_and_trials_are_honoured():
    d = example_design(1)
    r = verify(d, trials=30, steps=45, rng=0, audit_trials=0)
    assert r.trials == 30 and r.steps == 45 and not r.plan.chosen and "as given" in r.report()
    assert r.simulation.consensus_trials.shape == (46, 30)


def test_a_size_refusal_speaks_of_time():
    d = example_design(1)
    with pytest.raises(dp.DpdesignInputError, match="of simulation") as info:
        verify(d, steps=100000, trials=100000)
    assert "GiB" not in str(info.value) and "time_budget" in str(info.value)
    with pytest.raises(dp.DpdesignInputError, match="time_budget"):
        verify(d, time_budget=-1.0)
