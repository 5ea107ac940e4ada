"""Accuracy: the deviation of the agreement, its offset, the added disagreement, and objective="accuracy".

References used here, none of them the implementation's own recursion:
* the whole N n-dimensional closed loop of the noise-driven states, covariance propagated
  with Kronecker products (no average, no Laplacian modes, no grouping of agents);
* Monte Carlo runs of :func:`dpdesign.simulate` (the protocol as the agents run it);
* scalar closed forms derived by hand in the docstrings.
"""

import json

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dpdesign as dp
from dpdesign.core.parallel import spawn_seeds
from dpdesign.design.api import accuracy
from dpdesign.model.agreement import agreement_msd, agreement_offset, average_amplitude
from dpdesign.bench import random_case
from dpdesign.examples import example1, example2
from dpdesign.analysis.simulation import simulate


def _design(which, **kw):
    ex = example1(rng=kw.pop("rng", 0)) if which == 1 else example2(rng=kw.pop("rng", 0))
    return dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=kw.pop("g", ex.g), c=kw.pop("c", ex.c), m=ex.m,
                      alpha=ex.alpha, observer=ex.observer, T=ex.T, **kw)


def _irregular_design(observer):
    """Example 1's (or 2's) gains on a small irregular graph with per-agent c_i, g_i (exercises every grouping)."""
    ex = example1() if observer == "full" else example2()
    G = nx.complete_graph(7)
    G.remove_edges_from([(0, 1), (2, 3), (0, 4)])  # degrees 4, 5, 6; Laplacian spectrum {0, 4, 5, 6, 7, 7, 7}
    rng = np.random.default_rng(5)
    N = G.number_of_nodes()
    g = rng.uniform(0.9, 0.97, N)
    c = rng.uniform(0.5, 1.5, N)
    return dp.analyze(ex.A, ex.B, ex.C, G, K=ex.K, L=ex.L, g=g, c=c, m=ex.m, alpha=ex.alpha, observer=observer, T=ex.T)


def _full_closed_loop(design, steps):
    """Independent reference: covariance of the noise-driven N n-dim plant state, from eq. (4).

    x(k+1) = (I (x) A - Lap (x) BK) x + (Adj (x) BK) eta, e unaffected by the noise; Cov eta = 2 diag(b_j^2) (x) I.
    The disagreement runs in z = (Q' (x) I) x with Q an orthonormal basis of 1-perp (Lap Q Q' = Lap), so
    z(k+1) = (I (x) A - Q' Lap Q (x) BK) z + (Q' Adj (x) BK) eta: no subtraction of the (growing) average.
    Returns (E||back avg||^2, E sum_i ||back (x_i - avg)||^2) per step.
    """
    if design.observer == "full":
        A, B, back = design.system.A, design.system.B, np.eye(design.system.n)
    else:
        T = design.T
        A, B, back = T @ design.system.A @ np.linalg.inv(T), T @ design.system.B, np.linalg.inv(T)
    N, n = design.network.N, A.shape[0]
    Adj = design.network.adjacency.toarray()
    Lap = np.diag(Adj.sum(1)) - Adj
    BK = B @ design.K
    F = np.kron(np.eye(N), A) - np.kron(Lap, BK)
    G = np.kron(Adj, BK)
    avg = np.kron(np.full((1, N), 1.0 / N), back)
    Q = np.linalg.svd(np.ones((N, 1)))[0][:, 1:]
    Fz = np.kron(np.eye(N - 1), A) - np.kron(Q.T @ Lap @ Q, BK)
    Gz = np.kron(Q.T @ Adj, BK)
    dis = np.kron(Q, back)
    S = np.zeros((N * n, N * n))
    Z = np.zeros(((N - 1) * n, (N - 1) * n))
    out_avg, out_dis = [0.0], [0.0]
    scales = design.noise_scale(steps)
    for k in range(steps):
        W = np.kron(np.diag(2 * scales[k] ** 2), np.eye(n))  # the schedule the design runs (0 where noiseless)
        S = F @ S @ F.T + G @ W @ G.T
        Z = Fz @ Z @ Fz.T + Gz @ W @ Gz.T
        out_avg.append(np.trace(avg @ S @ avg.T))
        out_dis.append(np.trace(dis @ Z @ dis.T))
    return np.array(out_avg), np.array(out_dis)


@pytest.mark.parametrize("observer", ["full", "reduced"])
def test_agreement_and_disagreement_equal_the_whole_closed_loop(observer):
    d = _irregular_design(observer)
    acc = accuracy(d, steps=60)
    ref_avg, ref_dis = _full_closed_loop(d, 60)
    assert np.allclose(acc.agreement_msd, ref_avg, rtol=1e-9, atol=0)
    assert np.allclose(acc.disagreement_ms, ref_dis, rtol=1e-9, atol=1e-300)
    # the infinite-horizon cost is the tail-complete sum of the per-step values
    long = dp.accuracy(d, steps=4000)
    assert long.disagreement_cost == pytest.approx(np.sum(long.disagreement_ms), rel=1e-9)


def _monte_carlo(design, steps, trials, seed):
    """Per-trial ||back avg(k)||^2 and sum_i ||back (x_i - avg)||^2 from simulate with x(0) = 0 (noise part only)."""
    N, n = design.network.N, design.system.n
    sim = simulate(design, steps=steps, trials=trials, rng=seed, x0=np.zeros((N, n)))
    back = np.eye(n) if design.T is None else np.linalg.inv(design.T)
    x = sim.x @ back.T  # (steps + 1, N, trials, n), plant coordinates
    avg = x.mean(axis=1)
    return np.sum(avg**2, axis=-1), np.sum((x - avg[:, None]) ** 2, axis=(1, 3))


def _within_ci(exact, samples, z=4.0):
    mean, se = samples.mean(), samples.std(ddof=1) / np.sqrt(samples.size)
    return abs(mean - exact) <= z * se, (exact, mean, se)


@pytest.mark.parametrize("which", [1, 2])
def test_accuracy_matches_simulation(which):
    """Monte Carlo of the protocol as it runs (both observers) within 4 standard errors at several steps."""
    d = _design(which)
    acc = accuracy(d, steps=30)
    avg, dis = _monte_carlo(d, 30, 3000, seed=11)
    for k in (3, 10, 30):
        ok, info = _within_ci(acc.agreement_msd[k], avg[k])
        assert ok, ("agreement", k, info)
        ok, info = _within_ci(acc.disagreement_ms[k], dis[k])
        assert ok, ("disagreement", k, info)
    # the transient cost over the horizon, per trial
    ok, info = _within_ci(np.sum(acc.disagreement_ms), dis.sum(axis=0))
    assert ok, info


def _scalar_design(a, kappa, N, c, g, ell=0.3, schedule="paper"):
    A = np.array([[a]])
    return dp.analyze(A, [[1.0]], [[1.0]], nx.complete_graph(N), K=[[kappa]], L=[[ell]], g=g, c=c, m=1.0, alpha=0.2,
                      schedule=schedule)


def test_scalar_closed_forms():
    """Hand derivation, n = 1, B = C = 1, complete graph K_N (d = N - 1, lambda_l = N for l >= 2), common c, g.

    Average: delta(k+1) = a delta(k) + (kappa/N) sum_j d eta_j(k), Var of the input
    = (kappa d/N)^2 N 2 c^2 g^2k = s0 g^2k with s0 = 2 kappa^2 d^2 c^2 / N, so
    E delta(k)^2 = s0 sum_{t<k} a^(2(k-1-t)) g^2t = s0 (a^2k - g^2k) / (a^2 - g^2).
    Offset (|a| >= 1): zeta = sum_t a^-(t+1) w(t), E zeta^2 = s0 sum_t a^-2(t+1) g^2t = s0 / (a^2 - g^2);
    for a = 1 the deviation tends to it.
    Disagreement: mode l has M = a - N kappa and input (U' A_G eta)_l = (d - N) (U' eta)_l = -(U' eta)_l,
    variance 2 c^2 g^2k, so the added cost is (N - 1) 2 kappa^2 c^2 / ((1 - g^2)(1 - (a - N kappa)^2)),
    and per step (N - 1) 2 kappa^2 c^2 (M^2k - g^2k) / (M^2 - g^2).
    """
    N, c, g, kappa = 6, 0.8, 0.9, 0.15
    d = N - 1
    s0 = 2 * kappa**2 * d**2 * c**2 / N
    k = np.arange(41)
    for a in (1.1, 1.0):
        acc = accuracy(_scalar_design(a, kappa, N, c, g), steps=40)
        assert np.allclose(acc.agreement_msd, s0 * (a ** (2 * k) - g ** (2 * k)) / (a**2 - g**2), rtol=1e-12)
        assert acc.offset.mean_square == pytest.approx(s0 / (a**2 - g**2), rel=1e-12)
        M = a - N * kappa
        assert acc.disagreement_cost == pytest.approx((N - 1) * 2 * kappa**2 * c**2 / ((1 - g**2) * (1 - M**2)), rel=1e-10)
        assert np.allclose(acc.disagreement_ms, (N - 1) * 2 * kappa**2 * c**2 * (M ** (2 * k) - g ** (2 * k)) / (M**2 - g**2),
                           rtol=1e-10)
    assert acc.offset.kind == "marginal" and acc.limit == pytest.approx(s0 / (1 - g**2), rel=1e-12)
    # Schur a: no offset, the deviation tends to 0, and the energy is s0 / ((1 - g^2)(1 - a^2)) (sum of the above over k)
    acc = accuracy(_scalar_design(0.8, kappa, N, c, g), steps=10)
    assert acc.offset.kind == "stable" and acc.limit == 0.0 and acc.offset.mean_square == 0.0
    assert acc.deviation_kind == "energy"
    assert acc.deviation == pytest.approx(s0 / ((1 - g**2) * (1 - 0.8**2)), rel=1e-12)


def test_scalar_closed_forms_without_the_first_noise():
    """The same derivation with no noise at k = 0 (schedule="private_start", full order): every sum over the
    input steps t starts at t = 1, which drops the t = 0 term of each closed form of test_scalar_closed_forms:
    E delta(k)^2 = s0 [(a^2k - g^2k) / (a^2 - g^2) - a^(2(k-1))] (k >= 1), E zeta^2 = s0 g^2 / (a^2 (a^2 - g^2)),
    the disagreement cost and the energy carry a factor g^2, the per-step disagreement loses M^(2(k-1))."""
    N, c, g, kappa = 6, 0.8, 0.9, 0.15
    d = N - 1
    s0 = 2 * kappa**2 * d**2 * c**2 / N
    k = np.arange(41)
    first = np.where(k >= 1, 1.0, 0.0)
    for a in (1.1, 1.0):
        acc = accuracy(_scalar_design(a, kappa, N, c, g, schedule="private_start"), steps=40)
        assert np.allclose(acc.agreement_msd, s0 * ((a ** (2 * k) - g ** (2 * k)) / (a**2 - g**2) - first * a ** (2 * (k - 1.0))),
                           rtol=1e-10, atol=1e-14)
        assert acc.offset.mean_square == pytest.approx(s0 * g**2 / (a**2 * (a**2 - g**2)), rel=1e-12)
        M = a - N * kappa
        assert acc.disagreement_cost == pytest.approx(g**2 * (N - 1) * 2 * kappa**2 * c**2 / ((1 - g**2) * (1 - M**2)), rel=1e-10)
        assert np.allclose(acc.disagreement_ms, (N - 1) * 2 * kappa**2 * c**2
                           * ((M ** (2 * k) - g ** (2 * k)) / (M**2 - g**2) - first * M ** (2 * (k - 1.0))), rtol=1e-9, atol=1e-14)
    acc = accuracy(_scalar_design(0.8, kappa, N, c, g, schedule="private_start"), steps=10)
    assert acc.deviation == pytest.approx(g**2 * s0 / ((1 - g**2) * (1 - 0.8**2)), rel=1e-12)


def test_marginal_scalar_offset_by_simulation():
    """a = 1 (an integrator): the noise moves the agreement for good; Monte Carlo of the final average."""
    d = _scalar_design(1.0, 0.15, 6, 0.8, 0.8)
    acc = accuracy(d, steps=120)
    avg, _ = _monte_carlo(d, 120, 4000, seed=3)
    ok, info = _within_ci(acc.agreement_msd[120], avg[120])
    assert ok, info
    assert acc.agreement_msd[120] == pytest.approx(acc.limit, rel=1e-9)  # 0.8^240 is far below 1e-9


def test_offset_and_energy_by_simulation():
    """Unstable a = 1.1: a^-k delta(k) -> zeta, so E (a^-k avg(k))^2 estimates E zeta^2; Schur a = 0.8: the energy
    sum_k E avg(k)^2 (the tail after 150 steps is below 0.9^300)."""
    d = _scalar_design(1.1, 0.15, 6, 0.8, 0.9)
    avg, _ = _monte_carlo(d, 150, 4000, seed=8)
    ok, info = _within_ci(accuracy(d, steps=1).offset.mean_square, avg[150] / 1.1**300)
    assert ok, info
    d = _scalar_design(0.8, 0.15, 6, 0.8, 0.9)
    avg, _ = _monte_carlo(d, 150, 4000, seed=9)
    acc = accuracy(d, steps=1)
    assert acc.deviation_kind == "energy"
    ok, info = _within_ci(acc.deviation, avg.sum(axis=0))
    assert ok, info


def test_offset_on_non_normal_matrices():
    """Oblique projection onto the unstable/marginal subspace, against long recursions.

    Marginal (eigenvalue 1 with a coupled stable mode): the deviation converges to the offset.
    Unstable: E||delta(k)||^2 / E||A^k zeta||^2 -> 1 (the stable part and the tail vanish relatively).
    """
    rng = np.random.default_rng(2)
    G = rng.standard_normal((3, 2))
    amp, g = np.array([0.3, 0.5, 0.2]), np.array([0.9, 0.95, 0.9])
    V = np.array([[1.0, 0.8, -0.3], [0.0, 1.0, 0.9], [0.2, 0.0, 1.0]])
    for lam, kind in (([1.0, 0.6, -0.5], "marginal"), ([1.05, 0.6, -0.5], "unstable")):
        A = V @ np.diag(lam) @ np.linalg.inv(V)
        off = agreement_offset(A, G, amp, g)
        assert off.kind == kind and off.dimension == 1
        k = 600
        msd = agreement_msd(A, G, amp, g, k)[k]
        Ak = np.linalg.matrix_power(A, k)
        assert msd == pytest.approx(np.trace(Ak @ off.covariance @ Ak.T), rel=1e-8)
    # a rotation on the unit circle: bounded, no limit
    A = np.array([[np.cos(0.3), -np.sin(0.3), 0.0], [np.sin(0.3), np.cos(0.3), 0.0], [0.0, 0.0, 0.5]])
    assert agreement_offset(A, G, amp, g).kind == "oscillating" and agreement_offset(A, G, amp, g).limit is None
    # a Jordan block at 1 grows polynomially
    for coupling in (1.0, 1e-3):  # a small coupling grows slowly, but grows (a double integrator's Jordan block)
        A = np.array([[1.0, coupling, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.5]])
        off = agreement_offset(A, G, amp, g)
        assert off.kind == "unstable" and off.limit == np.inf
        k = 2000
        Ak = np.linalg.matrix_power(A, k)
        assert agreement_msd(A, G, amp, g, k)[k] == pytest.approx(np.trace(Ak @ off.covariance @ Ak.T), rel=1e-6)


def test_unstable_example_offset_is_the_scaled_limit():
    """Example 1: A = diag(1.2, 0.5): E||delta(k)||^2 / 1.2^2k tends to the offset's (1, 1) entry."""
    acc = accuracy(_design(1), steps=150)
    assert acc.offset.kind == "unstable" and acc.limit == np.inf
    assert acc.agreement_msd[150] / 1.2**300 == pytest.approx(acc.offset.covariance[0, 0], rel=1e-8)
    assert acc.offset.covariance[1, 1] == 0.0 or abs(acc.offset.covariance[1, 1]) < 1e-15


def test_weights_for_a_digraph_average():
    """r with r' L = 0: the amplitudes are r_j d_j c_j (here r = 1/N reproduces the default)."""
    net = dp.as_network(nx.cycle_graph(5))
    c = np.arange(1.0, 6.0)
    assert np.allclose(average_amplitude(net, c), 2 * c / 5)
    r = np.array([0.1, 0.2, 0.3, 0.2, 0.2])
    assert np.allclose(average_amplitude(net, c, r), r * 2 * c)


# --------------------------------------------------------------------------- objective="accuracy"


def _deviation_of(ex, K, L, g, eps_star, observer="full", T=None):
    """Deviation of the design with common decay g on the sound budget curve (c from the sound loss at c = 1)."""
    unit = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=K, L=L, g=g, c=1.0, m=ex.m, alpha=ex.alpha, observer=observer, T=T)
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=K, L=L, g=g, c=unit.epsilon_i / eps_star, m=ex.m, alpha=ex.alpha,
                   observer=observer, T=T, eps_star=eps_star)
    return accuracy(d, steps=1).deviation


@pytest.mark.parametrize("which", [1, 2])
def test_accuracy_objective_beats_rate_and_the_grid(which):
    ex = example1() if which == 1 else example2()
    kw = dict(observer=ex.observer, T=ex.T) if ex.observer == "reduced" else {}
    eps_star = 3.0
    rate = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, eps_star, c=None, m=ex.m, alpha=ex.alpha, method="riccati", **kw)
    acc = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, eps_star, c=None, m=ex.m, alpha=ex.alpha, method="riccati",
                          objective="accuracy", **kw)
    assert np.allclose(acc.K, rate.K) and np.allclose(acc.L, rate.L)
    assert acc.certified and acc.epsilon <= eps_star * (1 + 1e-9)
    assert np.all(np.isfinite(acc.c)) and np.all(np.isfinite(acc.g)) and np.all(acc.g < 1)
    dev_rate, dev_acc = accuracy(rate, steps=1).deviation, accuracy(acc, steps=1).deviation
    assert dev_acc <= dev_rate * (1 + 1e-12)
    # brute force: no common decay on a grid does better (each grid point is a fresh analyze)
    lower = max(float(np.max(np.abs(np.linalg.eigvals(rate.system.A - rate.L @ rate.system.C)))) if ex.observer == "full" else 0.0,
                ex.alpha)
    # the default rate ceiling: at most ten times the rate objective's convergence time
    ceiling = 1 - (1 - rate.rate) / 10
    assert np.max(acc.g) <= ceiling and acc.rate <= ceiling
    for g in np.linspace(max(lower, 0.55), min(0.999, ceiling), 12):
        try:
            dev = _deviation_of(ex, rate.K, rate.L, g, eps_star, **kw)
        except dp.DpdesignError:
            continue
        assert dev_acc <= dev * (1 + 1e-9)


def test_accuracy_objective_under_a_rate_ceiling_and_with_auto():
    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 3.0, c=None, m=ex.m, alpha=ex.alpha, method="riccati",
                        objective="accuracy", max_rate=0.9)
    assert np.max(d.g) <= 0.9 and d.rate <= 0.9 and d.certified
    free = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 3.0, c=None, m=ex.m, alpha=ex.alpha, method="riccati", objective="accuracy",
                           max_rate=0.999)
    assert accuracy(free, steps=1).deviation <= accuracy(d, steps=1).deviation
    auto_rate = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 3.0, c=None, m=ex.m, alpha=ex.alpha)
    auto_acc = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 3.0, c=None, m=ex.m, alpha=ex.alpha, objective="accuracy")
    assert np.allclose(auto_acc.K, auto_rate.K) and auto_acc.certified and auto_acc.epsilon <= 3.0 * (1 + 1e-9)
    assert accuracy(auto_acc, steps=1).deviation <= accuracy(auto_rate, steps=1).deviation


#: Draws of the current run of the random-systems property: "certified" and "refused".
RANDOM_OUTCOMES: dict[str, int] = {}


@settings(max_examples=5, derandomize=True, database=None)
@given(seed=st.integers(0, 2**32 - 1))
def accuracy_objective_never_worse_on_random_systems(seed):
    A, B, C, G = random_case(np.random.default_rng(seed), n_range=(2, 3), agents_range=(6, 9))
    try:
        rate = dp.design_gains(A, B, C, G, 4.0, c=None, method="riccati")
    except dp.DpdesignError:
        RANDOM_OUTCOMES["refused"] = RANDOM_OUTCOMES.get("refused", 0) + 1
        return
    RANDOM_OUTCOMES["certified"] = RANDOM_OUTCOMES.get("certified", 0) + 1
    acc = dp.design_gains(A, B, C, G, 4.0, c=None, method="riccati", objective="accuracy")
    assert acc.certified and acc.epsilon <= 4.0 * (1 + 1e-9) and np.all(np.isfinite(acc.c))
    assert accuracy(acc, steps=1).deviation <= accuracy(rate, steps=1).deviation * (1 + 1e-12)


@pytest.mark.slow
def test_accuracy_objective_never_worse_on_random_systems():
    """Floor: 2 of the 5 derandomized random cases have a riccati design to compare with (3 today)."""
    RANDOM_OUTCOMES.clear()
    accuracy_objective_never_worse_on_random_systems()
    print(f"random accuracy outcomes: {RANDOM_OUTCOMES}")
    assert RANDOM_OUTCOMES.get("certified", 0) >= 2, RANDOM_OUTCOMES


def test_objective_bad_input():
    ex = example1()
    args = (ex.A, ex.B, ex.C, ex.graph, 3.0)
    with pytest.raises(dp.DpdesignInputError, match="objective"):
        dp.design_gains(*args, objective="speed")
    with pytest.raises(dp.DpdesignInputError, match="max_rate"):
        dp.design_gains(*args, max_rate=0.9)  # only with objective="accuracy"
    with pytest.raises(dp.DpdesignInputError, match="max_rate"):
        dp.design_gains(*args, objective="accuracy", max_rate=1.5)
    with pytest.raises(dp.DpdesignInputError, match="objective"):
        dp.design_gains(*args, objective="accuracy", accountant="paper")
    with pytest.raises(dp.InfeasibleDesignError, match="max_rate"):
        dp.design_gains(*args, c=None, method="riccati", objective="accuracy", max_rate=0.3)


# --------------------------------------------------------------------------- the result object


def test_accuracy_result_api(tmp_path):
    d = _design(1)
    acc = accuracy(d)
    with pytest.raises(Exception):
        acc.steps = 3
    with pytest.raises(ValueError):
        acc.agreement_msd[0] = 1.0
    assert acc.steps >= 50 and np.all(np.isfinite(acc.agreement_msd))
    record = json.loads(json.dumps(acc.to_dict()))
    assert record["offset"]["kind"] == "unstable" and record["offset"]["limit"] is None and "unstable" in record["offset"]["limit_why"]
    assert acc.summary_line() in acc.report() and "accuracy" in acc.summary_line()
    import matplotlib

    matplotlib.use("Agg")
    ax = acc.plot()
    assert ax.get_lines()
    for bad in (0, -1, 2.5, True, 10**9, "10"):
        with pytest.raises(dp.DpdesignInputError, match="steps"):
            accuracy(d, steps=bad)
    with pytest.raises(dp.DpdesignInputError, match="design"):
        accuracy({"K": 1})


def test_accuracy_objective_default_ceiling_keeps_a_usable_rate():
    # without a ceiling the least offset sat at g_i = 1 - 1e-9 (rate printed as 1); the default is
    # at most ten times the rate objective's convergence time, and a higher ceiling is honoured
    A, B, C, G = random_case(np.random.default_rng(spawn_seeds(0, 10)[0]))
    rate = dp.design_gains(A, B, C, G, 5.0, c=None, m=1.0, alpha=0.5)
    acc = dp.design_gains(A, B, C, G, 5.0, c=None, m=1.0, alpha=0.5, objective="accuracy")
    ceiling = 1 - (1 - rate.rate) / 10
    assert acc.certified and acc.rate <= ceiling * (1 + 1e-12) and np.max(acc.g) <= ceiling
    assert accuracy(acc, steps=1).deviation <= accuracy(rate, steps=1).deviation
    loose = dp.design_gains(A, B, C, G, 5.0, c=None, m=1.0, alpha=0.5, objective="accuracy", max_rate=0.999)
    assert np.max(loose.g) <= 0.999 and accuracy(loose, steps=1).deviation <= accuracy(acc, steps=1).deviation * (1 + 1e-9)
