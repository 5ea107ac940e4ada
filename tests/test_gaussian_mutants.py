"""The Gaussian accountants' numbers against references computed here, fast enough for mutation testing.

Each test compares a number of :mod:`dpdesign.privacy.gaussian`,
:mod:`dpdesign.privacy.gaussian_switching` or :mod:`dpdesign.budget.gaussian` with something
that does not use it: the (epsilon, delta) curve's closed form (scipy's normal CDF, mpmath at
high precision), the vertex bound's proposition evaluated with ``W_J`` found by enumerating
every vertex sequence of responses simulated from the difference recursion, the onset term
``g^-K0 mu*``, pairs priced by the protocol's difference recursion along enumerated switching
signals, the supersolution inequalities of the switching tail, and the budget's root checked by
pricing its decay again.  The systems are small (one to two states, one or two outputs) and the
fades fast, so the whole file runs in seconds (it is mutmut's test selection, pyproject.toml).
"""

from __future__ import annotations

import itertools
import warnings
from types import SimpleNamespace

import mpmath
import numpy as np
import pytest
import scipy.linalg
from scipy.special import ndtri
from scipy.stats import norm

import dpdesign as dp
from dpdesign.budget.decay import G_MARGIN
from dpdesign.budget.gaussian import (
    gaussian_design_epsilon,
    gaussian_design_mu,
    gaussian_schedule,
    gaussian_switching_schedule,
    gaussian_target,
)
from dpdesign.core.errors import BudgetInfeasibleError, DpdesignInputError, InfeasibleDesignError
from dpdesign.core.linalg import ALMOST_ONE
from dpdesign.examples import example2
from dpdesign.privacy.dynamics import DifferenceDynamics, GainPrivacy
from dpdesign.privacy.gaussian import (
    check_delta,
    gaussian_bound,
    gaussian_delta,
    gaussian_epsilon,
    gaussian_mu,
    gaussian_sensitivity,
    response_norm,
)
from dpdesign.privacy.gaussian_switching import (
    _Problem,
    _quadratic_tail,
    class_mu,
    gaussian_switching_bound,
    gaussian_switching_mu,
)
from dpdesign.privacy import gaussian as gaussian_module
from dpdesign.privacy.impulse import ImpulseNorms
from dpdesign.privacy.neighbouring import ExponentialSchedule, Neighbouring
from dpdesign.privacy.sound import tight_epsilon
from dpdesign.privacy.switching_rates import switching_privacy
from dpdesign.privacy.triangle import triangle_parts
from dpdesign.privacy.vertex import choose_exact_steps, choose_horizon

A2 = np.array([[1.0, 0.1], [0.0, 1.0]])
B2 = np.array([[0.0], [1.0]])


# --------------------------------------------------------------------------- independent pricing of pairs


def _dynamics(seed: int, n: int, q: int, released: bool, radius: float, degrees: int = 1) -> DifferenceDynamics:
    rng = np.random.default_rng(seed)
    Fs, Gs, Es = [], [], []
    for _ in range(degrees):
        F = rng.standard_normal((n, n))
        Fs.append(F * radius / max(abs(np.linalg.eigvals(F))))
        Gs.append(rng.standard_normal((n, q)))
        Es.append(rng.standard_normal((n, q)) if released else np.zeros((n, q)))
    return DifferenceDynamics(np.array(Fs), np.array(Gs), np.array(Es), released=released)


def _responses(F, G, E, released: bool, dy: np.ndarray, g: float, signal=None, first: bool = True) -> np.ndarray:
    """The scaled responses ``g^-k beta(k)`` (b, steps, n [+ q]) of pairs dy (b, steps, q) by the difference recursion.

    ``x(k) = xw(k) + E dy(k)`` with ``xw(k+1) = F_sigma(k) x(k) + G_sigma(k) dy(k)``; a pair starting at step 0
    (``first``) has ``x(0) = 0`` (nothing before it), an all-interior pair ``x(0) = E dy(0)``.
    """
    b, steps, _ = dy.shape
    F, G = np.asarray(F), np.asarray(G)
    if F.ndim == 2:
        F, G = F[None], G[None]
    sig = np.zeros(steps, dtype=int) if signal is None else np.asarray(signal)
    xw = np.zeros((b, F.shape[1]))
    out = []
    for k in range(steps):
        x = xw + (0.0 if (first and k == 0) else dy[:, k] @ E.T)
        beta = np.concatenate([x, dy[:, k]], axis=1) if released else x
        out.append(beta * g ** (-k))
        xw = x @ F[sig[k]].T + dy[:, k] @ G[sig[k]].T
    return np.stack(out, axis=1)


def _mu(F, G, E, released, dy, g, signal=None, first=True) -> np.ndarray:
    z = _responses(F, G, E, released, dy, g, signal, first)
    return np.sqrt(np.einsum("bkn,bkn->b", z, z))


def _vertex_codes(J: int, q: int) -> np.ndarray:
    """Every vertex sequence (first sign +): (count, J) signed codes +-(j + 1)."""
    heads = [c + 1 for c in range(q)]
    rest = [s * (c + 1) for c in range(q) for s in (1, -1)]
    return np.array([combo for combo in itertools.product(heads, *([rest] * (J - 1)))])


def _vertex_dy(codes: np.ndarray, q: int, alpha: float, steps: int, m: float = 1.0) -> np.ndarray:
    b, J = codes.shape
    dy = np.zeros((b, steps, q))
    for s in range(J):
        dy[np.arange(b), s, np.abs(codes[:, s]) - 1] = np.sign(codes[:, s]) * m * alpha**s
    return dy


def _enumerated_W(dyn, g: float, r: float, J: int, H: int, first: bool) -> tuple[float, np.ndarray]:
    """``W_J``: the largest norm of ``sum_s +-a_{s,j_s}`` over every vertex sequence, each a_{s,j} simulated (cut at H)."""
    F, G, E = dyn.F[0], dyn.G[0], dyn.E[0]
    q = G.shape[1]
    vecs = np.zeros((J, q, H, F.shape[0] + (q if dyn.released else 0)))
    for s in range(J):
        for j in range(q):
            dy = np.zeros((1, H, q))
            dy[0, s, j] = 1.0
            vecs[s, j] = _responses(F, G, E, dyn.released, dy, g, first=first and s == 0)[0] * g**s * r**s
    codes = _vertex_codes(J, q)
    total = sum(np.sign(codes[:, s])[:, None] * vecs[s, np.abs(codes[:, s]) - 1].reshape(len(codes), -1) for s in range(J))
    norms = np.linalg.norm(total, axis=1)
    return float(norms.max()), codes[int(np.argmax(norms))]


# --------------------------------------------------------------------------- the (epsilon, delta) curve


def test_check_delta_accepts_probabilities_and_names_the_argument_of_a_bad_one():
    assert check_delta(0.25) == 0.25 and isinstance(check_delta(np.float32(0.5)), float)
    for bad in (0.0, 1.0, -0.1, 1.5, True, "x", None, float("nan")):
        with pytest.raises(DpdesignInputError) as info:
            check_delta(bad, name="the_delta")
        text = str(info.value)
        assert text == f"the_delta: expected a probability in (0, 1); found {bad!r}. Pass e.g. delta=1e-6."
    with pytest.raises(DpdesignInputError, match=r"^delta: expected"):  # the argument's default name
        check_delta(2.0)


@pytest.mark.parametrize("mu", [0.05, 0.7, 2.0, 6.0])
@pytest.mark.parametrize("eps", [0.0, 0.3, 2.5])
def test_delta_is_the_closed_form_of_the_gaussian_mechanism(eps, mu):
    exact = norm.cdf(mu / 2 - eps / mu) - np.exp(eps) * norm.cdf(-mu / 2 - eps / mu)
    value = gaussian_delta(eps, mu)
    assert isinstance(value, float) and value == pytest.approx(exact, rel=1e-9, abs=1e-300)


def test_delta_far_in_the_tail_against_high_precision_and_on_arrays():
    with mpmath.workdps(80):  # both terms near 1e-80: their difference needs the digits
        for eps, mu in [(20.0, 1.0), (60.0, 3.0), (8.0, 0.5)]:
            a, b = mpmath.mpf(mu) / 2 - mpmath.mpf(eps) / mu, -mpmath.mpf(mu) / 2 - mpmath.mpf(eps) / mu
            exact = float(mpmath.ncdf(a) - mpmath.exp(eps) * mpmath.ncdf(b))
            assert 0 < exact < 1e-12 and gaussian_delta(eps, mu) == pytest.approx(exact, rel=1e-8)
    eps = np.array([[0.0, 1.0, 3.0]])
    mu = np.array([[0.0], [1.5], [np.inf]])
    out = gaussian_delta(eps, mu)
    assert out.shape == (3, 3)
    assert np.all(out[0] == 0.0) and np.all(out[2] == 1.0)
    # far below the smallest double the two terms agree to rounding: delta is 0, silently (log 0 = -inf, no warning)
    assert gaussian_delta(50.0, 1e-3) == 0.0 and gaussian_delta(10.0, 1e-4) == 0.0
    assert gaussian_delta(np.inf, np.inf) == 1.0 and gaussian_delta(1e300, np.inf) == 1.0  # mu = inf: delta 1 at every eps
    np.testing.assert_allclose(out[1], norm.cdf(0.75 - eps[0] / 1.5) - np.exp(eps[0]) * norm.cdf(-0.75 - eps[0] / 1.5), rtol=1e-9)


@pytest.mark.parametrize("delta", [1e-9, 1e-3, 0.3, 0.8])
def test_epsilon_is_the_least_that_meets_delta(delta):
    mus = np.array([0.0, 1e-3, 0.4, 1.0, 3.0, 9.0, np.inf])
    eps = gaussian_epsilon(delta, mus)
    assert eps.shape == mus.shape and eps[0] == 0.0 and eps[-1] == np.inf
    for mu, e in zip(mus[1:-1], eps[1:-1]):
        exact0 = 2 * norm.cdf(mu / 2) - 1  # delta at epsilon 0
        if exact0 <= delta:
            assert e == 0.0
            continue
        assert gaussian_delta(e, mu) <= delta * (1 + 1e-12)
        assert gaussian_delta(e * (1 - 1e-9) - 1e-12, mu) > delta  # the least: a hair less misses delta
    one = gaussian_epsilon(delta, 3.0)
    assert isinstance(one, float) and one == eps[4]
    with pytest.raises(DpdesignInputError):
        gaussian_epsilon(1.0, 1.0)


@pytest.mark.parametrize("eps, delta", [(1e-6, 1e-3), (0.0, 0.6), (0.5, 1e-6), (3.0, 1e-10), (1.0, 0.7), (40.0, 1e-5),
                                        (1.0, 0.3), (0.01, 0.99)])  # 0 < z < 1; twice the safe end still meets delta (doubling)
def test_mu_is_the_largest_that_meets_epsilon_delta(eps, delta):
    mu = gaussian_mu(eps, delta)
    assert gaussian_delta(eps, mu) <= delta * (1 + 1e-12)
    assert gaussian_delta(eps, mu * (1 + 1e-9)) > delta  # the largest
    if eps == 0.0:  # delta(0; mu) = 2 Phi(mu / 2) - 1
        assert mu == pytest.approx(2 * ndtri((1 + delta) / 2), rel=1e-9)
    with pytest.raises(DpdesignInputError):
        gaussian_mu(eps, 0.0)


@pytest.mark.parametrize("delta", [1e-3, 1e-9, 0.3])
def test_mu_at_zero_epsilon_is_the_closed_form_and_the_largest(delta):
    """At eps = 0 (with delta < 1/2 the bracket's safe end was mu = 0, whose reciprocal divided by zero)."""
    mu = gaussian_mu(0.0, delta)
    assert mu == pytest.approx(2 * ndtri((1 + delta) / 2), rel=1e-9)
    assert gaussian_delta(0.0, mu) <= delta < gaussian_delta(0.0, mu * (1 + 1e-9))


def test_delta_underflows_to_zero_not_nan():
    """eps = inf and a subnormal mu make both terms of the curve underflow: the delta is 0 there (its limit)."""
    assert gaussian_delta(np.inf, 2.0) == 0.0
    assert gaussian_delta(1.0, 5e-324) == 0.0
    assert np.isfinite(gaussian_delta(np.array([0.0, 1.0, np.inf]), np.array([1e-310, 1e-310, 1.0]))).all()


def test_mu_refuses_a_negative_epsilon():
    for bad in (-0.1, float("nan"), float("-inf")):
        with pytest.raises(DpdesignInputError) as info:
            gaussian_mu(bad, 1e-6)
        assert str(info.value) == f"eps: expected a number >= 0; found {bad!r}. Pass the epsilon of the (eps, delta) budget."


# --------------------------------------------------------------------------- the fixed-graph vertex bound


CASES = [(0, 2, 1, False), (1, 2, 2, False), (3, 2, 2, True), (5, 1, 1, True)]


@pytest.mark.parametrize("seed, n, q, released, setting",
                         [(*case, setting) for case in CASES for setting in ("fast fade", "short horizon", "halved J")]
                         + [(*CASES[2], "J0 = 8"), (*CASES[2], "J0 = 9")])
def test_vertex_bound_is_its_proposition_with_W_J_enumerated(seed, n, q, released, setting, monkeypatch):
    """``mu* <= (W_J + sum r^s tau(H - s)) / (1 - r^J)`` and ``mu <= W_J^first + tails + r^J mu*`` (each capped by the
    l1 triangle bound), with both W's the maximum over every vertex sequence of simulated responses.  Under a small
    memory cap the horizon is halved (to at least J + 1; the tails tau(H - s) carry the rest of the response) or, at
    slower fade, the exact steps J (while above 8)."""
    dyn = _dynamics(seed, n, q, released, 0.5)
    norms = ImpulseNorms(dyn)
    g, alpha = {"halved J": (0.8, 0.5), "J0 = 8": (0.8, 0.32), "J0 = 9": (0.8, 0.352)}.get(setting, (0.7, 0.2))
    r = alpha / g
    J0 = choose_exact_steps(r, most=60)
    H0 = choose_horizon(norms, 0, g, J0, tol=1e-7)
    cap = None if setting == "fast fade" else 300 if setting == "short horizon" else J0 * q * (H0 * n + J0 * q) - 1
    if cap is not None:
        monkeypatch.setattr(gaussian_module, "_VEC_DOUBLES", cap)
    b = gaussian_bound(norms, 0, g, Neighbouring(1.0, alpha))
    J, H = b.J, b.H
    if setting == "fast fade":
        assert (J, H) == (J0, H0) and J <= 8 and r**J < 1e-2
    elif setting == "short horizon":  # the largest halving of the horizon that fits (or J + 1)
        assert J == J0 <= 8 and H < H0 and (J * q * (H * n + J * q) <= cap or H == J + 1)
        assert J * q * ((2 * H + 1) * n + J * q) > cap
    elif setting == "J0 = 8":  # at most 8 exact steps are kept: the horizon is halved instead
        assert J0 == J == 8 and H == max(J + 1, H0 // 2)
    else:  # above 8 the exact steps are halved first
        assert J0 > 8 and (J, H) == (J0 // 2, H0)
    assert b.exact
    tri_base, tri_int = (float(x[0]) for x in triangle_parts(norms, np.array([0]), np.array([g]), Neighbouring(1.0, alpha)))
    w_int, _ = _enumerated_W(dyn, g, r, J, H, first=False)
    tails = norms.weighted_tail("lag", np.full(J, g), np.zeros(J, int), H - np.arange(J)) * r ** np.arange(J)
    interior = min(tri_int, (w_int + tails.sum()) / (1 - r**J))
    assert b.vertex_interior == pytest.approx(interior, rel=1e-10)
    if released:
        w_first, best = _enumerated_W(dyn, g, r, J, H, first=True)
        tails[0] = norms.weighted_tail("first", np.array([g]), np.array([0]), H)[0]
        value = min(tri_base, w_first + tails.sum() + r**J * interior)
    else:
        w_first, best = w_int, _enumerated_W(dyn, g, r, J, H, first=False)[1]
        value = min(tri_base, interior)
    assert b.vertex == pytest.approx(value, rel=1e-10)
    assert b.lower == pytest.approx(w_first, rel=1e-10)  # the best vertex pair, cut at H
    assert b.value == min(b.vertex, b.gain) and b.interior == min(b.vertex_interior, b.gain_interior)
    # the reported pair is that vertex sequence (up to the global sign) and its mu, simulated, is the lower bound
    dy = np.zeros((1, H, q))
    dy[0, np.arange(J), b.outputs] = b.signs * alpha ** np.arange(J)
    assert _mu(dyn.F[0], dyn.G[0], dyn.E[0], released, dy, g)[0] == pytest.approx(b.lower, rel=1e-10)
    assert b.signs.shape == (J,) and set(np.abs(b.signs)) == {1.0}


@pytest.mark.parametrize("seed, n, q, released", CASES[1:3])
def test_every_bound_is_above_every_vertex_pair_and_scales_with_m(seed, n, q, released):
    dyn = _dynamics(seed, n, q, released, 0.5)
    norms = ImpulseNorms(dyn)
    g, alpha, m = 0.7, 0.2, 2.5
    codes = _vertex_codes(5, q)
    dy = _vertex_dy(codes, q, alpha, 60, m)
    first = _mu(dyn.F[0], dyn.G[0], dyn.E[0], released, dy, g).max()
    interior = _mu(dyn.F[0], dyn.G[0], dyn.E[0], released, dy, g, first=False).max()
    b = gaussian_bound(norms, 0, g, Neighbouring(m, alpha))
    b1 = gaussian_bound(norms, 0, g, Neighbouring(1.0, alpha))
    for name in ("value", "lower", "interior", "vertex", "vertex_interior", "gain", "gain_interior"):
        assert getattr(b, name) == pytest.approx(m * getattr(b1, name), rel=1e-12)
    assert first <= b.value * (1 + 1e-12) and first <= b.gain * (1 + 1e-12) and b.lower <= b.value
    assert interior <= b.interior * (1 + 1e-12) and interior <= b.gain_interior * (1 + 1e-12)
    assert b.value <= first * (1 + 2e-3) and b.vertex_interior <= interior * (1 + 2e-3)  # r^5 ~ 2e-3 of the tail


def test_onset_term_is_g_to_the_minus_K0_times_the_interior_bound_where_it_binds():
    """max_onset K0: the interior pair delayed by K0 has g^-K0 its mu (the noise is g^K0 smaller); one step short misses."""
    dyn = _dynamics(3, 2, 2, True, 0.5, degrees=2)
    norms = ImpulseNorms(dyn)
    g, alpha, K0 = np.array([0.7, 0.8, 0.7]), 0.2, 3
    idx = np.array([1, 0, 0])
    plain = gaussian_sensitivity(norms, idx, g, Neighbouring(1.0, alpha))
    onset = gaussian_sensitivity(norms, idx, g, Neighbouring(1.0, alpha, max_onset=K0))
    for i in range(3):
        b = gaussian_bound(norms, int(idx[i]), float(g[i]), Neighbouring(1.0, alpha))
        assert plain[i] == b.value
        assert b.interior * g[i] ** -K0 > b.value  # the onset term binds
        assert onset[i] == pytest.approx(b.interior * g[i] ** -K0, rel=1e-12)
    # a real pair at onset K0: the interior vertex pair delayed by K0, priced by the recursion at c = 1
    codes = _vertex_codes(4, 2)
    dy = np.zeros((len(codes), 40, 2))
    dy[:, K0:] = _vertex_dy(codes, 2, alpha, 40 - K0)
    pair = _mu(dyn.F[1], dyn.G[1], dyn.E[1], True, dy, 0.7).max()
    assert pair <= onset[0] * (1 + 1e-12) and pair > 0.7 * onset[0]  # g^-(K0 - 1) mu* would be beaten


def test_sensitivity_refuses_a_decay_outside_the_domain_and_maps_agents_to_their_rows():
    dyn = _dynamics(1, 2, 1, False, 0.5, degrees=2)
    norms = ImpulseNorms(dyn)
    nb = Neighbouring(1.0, 0.3)
    for bad in (0.3, 0.2, 1.0, float(norms.radius()[1]) * 0.99):
        with pytest.raises(InfeasibleDesignError):
            gaussian_sensitivity(norms, np.array([0, 1]), np.array([0.8, bad]), nb)
    out = gaussian_sensitivity(norms, np.array([1, 0, 1, 1]), np.array([0.8, 0.8, 0.9, 0.8]), nb)
    ref = {(j, gg): gaussian_bound(norms, j, gg, nb).value for j, gg in [(1, 0.8), (0, 0.8), (1, 0.9)]}
    assert list(out) == [ref[(1, 0.8)], ref[(0, 0.8)], ref[(1, 0.9)], ref[(1, 0.8)]]
    assert ref[(1, 0.9)] < ref[(1, 0.8)]  # slower noise decay, less sensitivity


@pytest.mark.parametrize("released", [False, True])
def test_response_norm_is_the_recursion_of_the_pair(released):
    dyn = _dynamics(7, 2, 2, released, 0.6)
    dy = np.random.default_rng(7).standard_normal((6, 2))
    expected = _mu(dyn.F[0], dyn.G[0], dyn.E[0], released, dy[None], 0.8)[0]
    assert response_norm(dyn, 0, dy, 0.8) == pytest.approx(expected, rel=1e-12)


# --------------------------------------------------------------------------- the switching accountant


def _switching_class(observer: str):
    if observer == "full":
        system = dp.as_system(A2, B2, np.eye(2))
        obs = SimpleNamespace(observer="full", L=0.5 * np.eye(2), coordinates=None)
        K = np.array([[0.1, 0.3]])
    else:
        ex = example2()
        system = dp.as_system(ex.A, ex.B, ex.C)
        obs = SimpleNamespace(observer="reduced", L=ex.L, coordinates=system.reduced(ex.T), K=ex.K)
        K = np.array(ex.K)
    priv = switching_privacy(system, np.array([[1.0, 2.0], [2.0, 2.0]]), K, obs)
    return priv, next(c for c in priv.classes if not c.fixed)


def _switching_pairs(cl, g: float, alpha: float, m: float, inputs: int, signal_steps: int, tail: int) -> float:
    """The largest mu of vertex pairs of ``inputs`` steps along every degree sequence of ``signal_steps`` steps,
    each held at its last degree for ``tail`` more steps (real pairs along real signals)."""
    dyn = cl.dyn
    q = dyn.G.shape[2]
    codes = _vertex_codes(inputs, q)
    steps = signal_steps + tail
    dy = _vertex_dy(codes, q, alpha, steps, m)
    best = 0.0
    for seq in itertools.product(range(len(cl.degrees)), repeat=signal_steps):
        signal = np.concatenate([seq, np.full(tail, seq[-1])])
        best = max(best, float(_mu(dyn.F, dyn.G, dyn.E[0], dyn.released, dy, g, signal).max()))
    return best


def _decoded_mu(cl, sb, g: float) -> float:
    """mu of the bound's reported pair along its reported signal prefix, by the recursion."""
    steps = len(sb.signal)
    dy = np.zeros((1, steps, sb.dy.shape[1]))
    dy[0, : sb.dy.shape[0]] = sb.dy
    signal = [cl.degrees.index(d) for d in sb.signal]
    return float(_mu(cl.dyn.F, cl.dyn.G, cl.dyn.E[0], cl.dyn.released, dy, g, signal)[0])


@pytest.mark.parametrize("observer", ["full", "reduced"])
def test_switching_bound_is_above_enumerated_pairs_and_its_own_pair_is_real(observer):
    _, cl = _switching_class(observer)
    g, alpha, m = 0.9, 0.2, 1.5
    nb = Neighbouring(m, alpha)
    sb = gaussian_switching_bound(cl, g, nb)
    tb = gaussian_switching_bound(cl, g, nb, bound="triangle")
    brute = _switching_pairs(cl, g, alpha, m, 3, 7, 120)
    assert brute <= sb.value * (1 + 1e-12) and brute <= sb.vertex * (1 + 1e-12)
    assert sb.value <= brute * (1 + 5e-3) and sb.value <= sb.lower * (1 + 1e-5)  # fast fade: the bound is the worst pair
    assert _decoded_mu(cl, sb, g) == pytest.approx(sb.lower, rel=1e-9)
    assert sb.lower <= sb.value * (1 + 1e-12) and sb.lower >= brute * (1 - 1e-12)
    assert set(sb.signal) <= set(cl.degrees) and np.all(np.abs(np.abs(sb.dy).sum(axis=1) - m * alpha ** np.arange(len(sb.dy))) < 1e-15)
    # the triangle bound (one input searched) is never below the vertex bound, and is not mixed with the l2 gain
    assert tb.value >= sb.vertex * (1 - 1e-12) and tb.value == tb.vertex and tb.sizes == (1,)
    assert tb.lower <= brute * (1 + 1e-12) and _decoded_mu(cl, tb, g) == pytest.approx(tb.lower, rel=1e-9)
    assert sb.interior <= sb.vertex_interior and sb.exact and sb.reason == ""
    assert sb.sizes[:4] == (1, 2, 3, 4) and sb.best_k in sb.sizes and sb.nodes > 0
    one = gaussian_switching_bound(cl, g, Neighbouring(1.0, alpha))
    assert one.value * m == pytest.approx(sb.value, rel=1e-12) and one.lower * m == pytest.approx(sb.lower, rel=1e-12)


@pytest.mark.parametrize("observer", ["full", "reduced"])
def test_switching_interior_bound_is_above_interior_pairs_and_the_onset_binds(observer):
    """All-interior pairs (x(0) = E dy(0)) stay below ``interior``; with max_onset K0 class_mu is g^-K0 of it."""
    _, cl = _switching_class(observer)
    g, alpha, K0 = 0.9, 0.2, 4
    dyn = cl.dyn
    q = dyn.G.shape[2]
    codes = _vertex_codes(3, q)
    dy = _vertex_dy(codes, q, alpha, 100)
    best = 0.0
    for seq in itertools.product(range(2), repeat=6):
        signal = np.concatenate([seq, np.full(94, seq[-1])])
        best = max(best, float(_mu(dyn.F, dyn.G, dyn.E[0], dyn.released, dy, g, signal, first=False).max()))
    sb = gaussian_switching_bound(cl, g, Neighbouring(1.0, alpha))
    assert best <= sb.interior * (1 + 1e-12) and sb.interior <= best * (1 + 5e-3)
    mu = class_mu(cl, g, Neighbouring(1.0, alpha, max_onset=K0))
    assert sb.interior * g**-K0 > sb.value and mu == pytest.approx(sb.interior * g**-K0, rel=1e-12)
    assert class_mu(cl, g, Neighbouring(1.0, alpha)) == sb.value


def test_switching_bound_is_above_pairs_at_slow_fade_and_below_the_triangle():
    _, cl = _switching_class("reduced")
    g, alpha = 0.9, 0.6
    nb = Neighbouring(1.0, alpha)
    sb = gaussian_switching_bound(cl, g, nb)
    tb = gaussian_switching_bound(cl, g, nb, bound="triangle")
    brute = _switching_pairs(cl, g, alpha, 1.0, 4, 6, 200)
    assert brute <= sb.value * (1 + 1e-12) and sb.value <= sb.vertex <= tb.value * (1 + 1e-12)
    assert sb.lower <= sb.value and _decoded_mu(cl, sb, g) == pytest.approx(sb.lower, rel=1e-9)
    assert sb.value <= brute * 1.05


@pytest.mark.parametrize("observer", ["full", "reduced"])
def test_the_switching_triangle_bound_is_its_one_input_case_enumerated(observer):
    """``bound="triangle"``: ``mu* <= What_1 / (1 - r)`` and ``mu <= What_1^first + r mu*`` (released output), with
    What_1 the largest ``sqrt(Lambda + U(w))`` over one input +e_j and every degree sequence of the searched free
    steps, enumerated here; no refinement and no l2 gain mixed in."""
    _, cl = _switching_class(observer)
    g, alpha = 0.9, 0.6
    pb = _Problem(cl, g, alpha)
    r, depth = pb.r, 1 + pb.free

    def what_1(first: bool) -> float:
        best = 0.0
        for seq in itertools.product(range(pb.D), repeat=depth):
            for j in range(pb.q):
                v = np.eye(pb.q)[j]
                z = np.zeros(pb.n) if first else pb.E @ v
                lam = float(z @ z) + (1.0 if pb.released else 0.0)
                w = pb.Ft[seq[0]] @ z + pb.Gt[seq[0]] @ v
                for d in seq[1:]:
                    lam += float(w @ w)
                    w = pb.Ft[d] @ w
                best = max(best, float(np.sqrt(lam + pb.U(w[None])[0])))
        return best

    tb = gaussian_switching_bound(cl, g, Neighbouring(1.0, alpha), bound="triangle")
    interior = what_1(False) / (1 - r)
    assert tb.interior == pytest.approx(interior, rel=1e-9) and tb.vertex_interior == tb.interior
    expected = what_1(True) + r * interior if pb.released else interior
    assert tb.value == pytest.approx(expected, rel=1e-9) and tb.vertex == tb.value and tb.best_k == 1


def test_the_overlap_refinement_reaches_the_fixed_point_of_V_k_and_proves_itself(monkeypatch):
    """``mu* <= V_k(mu*)`` with V_k increasing, convex, slope < 1: every x with ``V_k(x) <= x`` is above the fixed
    point x* (so above mu*), and the refinement's result (Aitken's step included, exercised at alpha/g = 0.89) is
    such an x.  x* is found here by iterating ``x <- V_k(x)`` to convergence with the accountant's own V_k searches
    (here the refinement stops at 2.941 against x* = 2.736, within its rounds; the l2-gain bound, 2.472, is returned)."""
    import dpdesign.privacy.gaussian_switching as gs

    _, cl = _switching_class("full")
    seen = []
    search = gs._search

    def spy(pb, k, first, W, budget, tail=0.0):
        seen.append((pb, W.copy()))
        return search(pb, k, first, W, budget, tail=tail)

    monkeypatch.setattr(gs, "_search", spy)
    sb = gaussian_switching_bound(cl, 0.9, Neighbouring(1.0, 0.8))
    pb, W = seen[-1]
    k = sb.best_k
    assert k >= 4

    def V(x: float) -> float:
        return search(pb, k, False, W, 10**6, tail=pb.r**k * x).upper

    x = sb.vertex_interior
    for _ in range(200):
        nxt = V(x)
        if abs(nxt - x) <= 1e-13 * x:
            break
        x = nxt
    assert V(sb.vertex_interior) <= sb.vertex_interior * (1 + 1e-12)  # the bound proves itself
    assert x * (1 - 1e-9) <= sb.vertex_interior  # at or above the fixed point, so above mu*


def test_an_oscillating_class_reports_its_alternating_pair_with_its_signs():
    """F_d = -0.8, -0.3: the worst pairs alternate in sign; the reported pair, signs included, is a real pair."""
    system = dp.as_system(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]))
    obs = SimpleNamespace(observer="full", L=np.array([[0.3]]), coordinates=None)
    priv = switching_privacy(system, np.array([[1.0, 2.0], [2.0, 2.0]]), np.array([[-0.5]]), obs)
    cl = next(c for c in priv.classes if not c.fixed)
    nb = Neighbouring(2.0, 0.2)
    sb = gaussian_switching_bound(cl, 0.9, nb)
    assert np.any(sb.dy < 0) and np.all(np.abs(np.abs(sb.dy).sum(axis=1) - 2.0 * 0.2 ** np.arange(len(sb.dy))) < 1e-15)
    assert _decoded_mu(cl, sb, 0.9) == pytest.approx(sb.lower, rel=1e-9) and sb.lower <= sb.value
    assert _switching_pairs(cl, 0.9, 0.2, 2.0, 4, 6, 60) <= sb.value * (1 + 1e-12)


def test_switching_bound_is_inf_outside_its_domain_and_says_why():
    _, cl = _switching_class("full")
    nb = Neighbouring(1.0, 0.5)
    rate = cl.rate_lyapunov
    assert 0.2 < rate < 0.5
    for g, alpha in [(0.5, 0.5), (0.4, 0.5), (1.0, 0.5), (float("nan"), 0.5), (rate * 0.999, 0.2), (rate, 0.2)]:
        # the domain is open at alpha, at 1 and at the common-Lyapunov rate
        sb = gaussian_switching_bound(cl, g, Neighbouring(1.0, alpha))
        assert sb.value == sb.interior == float("inf") and sb.lower == 0.0 and sb.exact is False
        assert sb.sizes == () and sb.best_k == 0 and sb.nodes == 0 and sb.signal == ()
        assert f"g = {g:.6g}" in sb.reason and f"{cl.rate_lyapunov:.6g}" in sb.reason and str(cl.degrees) in sb.reason
        assert f"alpha = {alpha:g}" in sb.reason and f"[{cl.rate_lower:.6g}, {cl.rate_upper:.6g}]" in sb.reason
    with pytest.raises(DpdesignInputError):
        gaussian_switching_bound(cl, 0.9, nb, bound="nope")


def test_switching_tail_is_a_supersolution_that_bounds_every_free_sum():
    """U(y) >= ||y||^2 + max_d U(Ft_d y) (T[U] <= U), and U(y) >= the free squared sum along every signal."""
    for observer in ("full", "reduced"):
        _, cl = _switching_class(observer)
        pb = _Problem(cl, 0.9, 0.2)
        y = np.random.default_rng(5).standard_normal((40, pb.n))
        u = pb.U(y)
        nxt = np.max([pb.U(y @ pb.Ft[d].T) for d in range(pb.D)], axis=0)
        assert np.all(np.einsum("bn,bn->b", y, y) + nxt <= u * (1 + 1e-9))
        for seq in itertools.product(range(pb.D), repeat=8):
            x, total = y.copy(), np.zeros(len(y))
            for d in seq:
                total += np.einsum("bn,bn->b", x, x)
                x = x @ pb.Ft[d].T
            assert np.all(total <= u * (1 + 1e-12))
        # free steps after the inputs: rt^T <= 1/20 first reached at T, capped at 12 and at D^T <= 2^12
        T = next(t for t in range(1, 200) if pb.rt**t <= 0.05)
        assert pb.free == min(T, 12, int(12 / np.log2(max(pb.D, 2)))) and pb.r == pytest.approx(0.2 / 0.9)


def test_quadratic_tail_satisfies_its_inequalities_and_is_the_least_candidate():
    """``I + Ft_d' Q Ft_d <= Q`` for every d, and ``lambda_max(Q)`` no larger than the kappa-scaled P or each Stein solution."""
    _, cl = _switching_class("full")
    Ft = cl.dyn.F / 0.9
    P = 0.5 * (cl.P + cl.P.T)
    Q = _quadratic_tail(Ft, P)
    assert Q is not None
    for F in Ft:
        assert np.min(np.linalg.eigvalsh(Q - F.T @ Q @ F - np.eye(2))) >= -1e-9
    top = float(np.max(np.linalg.eigvalsh(Q)))

    def scaled(S):
        dec = min(float(np.min(np.linalg.eigvalsh(S - F.T @ S @ F))) for F in Ft)
        return np.inf if dec <= 0 else float(np.max(np.linalg.eigvalsh(S))) / dec

    for S in [P] + [scipy.linalg.solve_discrete_lyapunov(M.T / th, np.eye(2)) for M in (*Ft, Ft.mean(axis=0)) for th in (1.0, 1.2)]:
        assert top <= scaled(0.5 * (S + S.T)) * (1 + 1e-6)
    assert _quadratic_tail(Ft * 1.2, P) is None or np.all(np.isfinite(_quadratic_tail(Ft * 1.2, P)))


def test_class_mu_prices_a_fixed_class_with_the_fixed_graph_accountant_and_caches_by_every_argument():
    priv, cl = _switching_class("full")
    fixed = next(c for c in priv.classes if c.fixed)
    norms = ImpulseNorms(fixed.dyn)
    for alpha, m in [(0.2, 1.0), (0.3, 2.0)]:
        nb = Neighbouring(m, alpha)
        assert class_mu(fixed, 0.9, nb) == float(gaussian_sensitivity(norms, np.zeros(1, int), np.array([0.9]), nb)[0])
        tri = tight_epsilon(norms, np.zeros(1, int), ExponentialSchedule(np.ones(1), np.array([0.9])), nb, bound="triangle")
        assert class_mu(fixed, 0.9, nb, bound="triangle") == float(tri[0])
        assert class_mu(cl, 0.9, nb) == gaussian_switching_bound(cl, 0.9, nb).value
        assert class_mu(cl, 0.9, nb, "triangle") == gaussian_switching_bound(cl, 0.9, nb, bound="triangle").value
    onset = Neighbouring(1.0, 0.2, max_onset=2)
    assert class_mu(fixed, 0.9, onset) == float(gaussian_sensitivity(norms, np.zeros(1, int), np.array([0.9]), onset)[0])
    for bad in (0.2, 1.0, 0.1):
        assert class_mu(fixed, bad, Neighbouring(1.0, 0.2)) == float("inf")
        assert class_mu(fixed, bad, Neighbouring(1.0, 0.2), bound="triangle") == float("inf")
        assert class_mu(cl, bad, Neighbouring(1.0, 0.2, max_onset=3)) == float("inf")


def test_a_class_that_does_not_switch_gets_the_fixed_graph_bounds_inside_its_open_domain():
    """Two outputs, so the l1 triangle and the l1 vertex bound differ; the domain's ends (rho(F), alpha, 1) are open."""
    from dpdesign.privacy.gaussian_switching import _fixed_unit

    dyn = _dynamics(1, 2, 2, False, 0.5)
    cl = SimpleNamespace(dyn=dyn)
    norms = ImpulseNorms(dyn)
    rho = float(norms.radius()[0])
    nb = Neighbouring(1.5, 0.2)
    sched = ExponentialSchedule(np.ones(1), np.array([0.8]))
    tri = float(tight_epsilon(norms, np.zeros(1, int), sched, nb, bound="triangle")[0])
    assert tri > float(tight_epsilon(norms, np.zeros(1, int), sched, nb, bound="vertex")[0])
    assert _fixed_unit(cl, 0.8, nb, "triangle") == tri
    assert _fixed_unit(cl, 0.8, nb, "vertex") == float(gaussian_sensitivity(norms, np.zeros(1, int), np.array([0.8]), nb)[0])
    for g, alpha in [(rho, 0.2), (0.7, 0.7), (1.0, 0.2)]:
        assert rho > 0.2 and rho < 0.7
        for bound in ("vertex", "triangle"):
            assert _fixed_unit(cl, g, Neighbouring(1.0, alpha), bound) == float("inf")


def test_switching_mu_divides_each_class_by_c():
    priv, cl = _switching_class("full")
    nb = Neighbouring(1.0, 0.2)
    c, g = np.array([2.0, 0.5]), np.array([0.9, 0.95])
    mu = gaussian_switching_mu(priv, c, g, nb)
    expected = [class_mu(priv.classes[int(priv.class_of[i])], g[i], nb) / c[i] for i in range(2)]
    assert mu.shape == (2,) and list(mu) == expected


# --------------------------------------------------------------------------- the budget


def _gain_privacy() -> GainPrivacy:
    dyn = _dynamics(2, 2, 1, False, 0.5, degrees=2)
    return GainPrivacy(ImpulseNorms(dyn), np.array([0, 1, 1]), np.zeros(2), None, 1.0)


@pytest.mark.parametrize("runs", [1, 4])
def test_target_and_design_epsilon_compose_runs_in_mu(runs):
    for eps, delta in [(0.0, 0.6), (1.0, 1e-6)]:
        target = gaussian_target(eps, delta, runs)
        assert target == pytest.approx(gaussian_mu(eps, delta) / np.sqrt(runs), rel=1e-15)
        if eps == 0.0:
            assert target == pytest.approx(2 * ndtri((1 + delta) / 2) / np.sqrt(runs), rel=1e-9)
    mu = np.array([0.5, 1.0, 0.0, np.inf])
    out = gaussian_design_epsilon(mu, 1e-5, runs)
    assert out.shape == (4,)
    np.testing.assert_array_equal(out, gaussian_epsilon(1e-5, mu * np.sqrt(runs)))
    one = gaussian_design_epsilon(np.array([2.0, 0.5]), 1e-5)  # one run by default
    np.testing.assert_array_equal(one, gaussian_epsilon(1e-5, np.array([2.0, 0.5])))
    assert gaussian_target(1.0, 1e-6) == gaussian_mu(1.0, 1e-6)


def test_design_mu_is_inf_outside_the_domain_and_the_sensitivity_over_c_inside():
    priv = _gain_privacy()
    nb = Neighbouring(1.0, 0.3)
    rho = priv.norms.radius()
    c = np.array([2.0, 0.5, 1.0])
    for alpha, g in [(0.3, np.array([0.8, 0.8, 0.9])), (0.3, np.array([0.3, 1.0, 0.9])), (0.3, np.array([0.2, rho[1], 1.2])),
                     (0.6, np.array([0.6, 0.6, 0.7]))]:  # the ends exactly: g = rho(F), g = alpha, g = 1
        nb = Neighbouring(1.0, alpha)
        out = gaussian_design_mu(priv, c, g, nb)
        for i in range(3):
            inside = g[i] > max(rho[priv.idx[i]], alpha) and g[i] < 1
            expected = gaussian_sensitivity(priv.norms, priv.idx[i : i + 1], g[i : i + 1], nb)[0] / c[i] if inside else np.inf
            assert out[i] == expected


def test_schedule_with_c_free_sits_at_the_fastest_decay_and_prices_c_at_the_target():
    priv = _gain_privacy()
    nb = Neighbouring(1.0, 0.3)
    lower = np.maximum(priv.norms.radius()[priv.idx], 0.3)
    target = gaussian_target(1.0, 1e-5, 3)
    for floor in (np.zeros(3), np.array([0.95, 0.0, 0.9]), np.full(3, 1.0)):
        g, c = gaussian_schedule(priv, None, 1.0, 1e-5, nb, floor, runs=3)
        np.testing.assert_array_equal(g, np.minimum(np.maximum(floor, lower + G_MARGIN), ALMOST_ONE))
        mu = gaussian_sensitivity(priv.norms, priv.idx, g, nb) / c
        np.testing.assert_allclose(mu, target, rtol=1e-12)
        np.testing.assert_allclose(gaussian_design_epsilon(mu, 1e-5, runs=3), 1.0, rtol=1e-9)


def test_schedule_with_c_given_is_the_least_decay_meeting_the_budget_and_refuses_with_numbers():
    priv = _gain_privacy()
    nb = Neighbouring(1.0, 0.3)
    c = np.array([20.0, 20.0, 40.0])
    eps, delta, runs = 1.0, 1e-5, 2
    target = gaussian_target(eps, delta, runs)
    g, c_out = gaussian_schedule(priv, c, eps, delta, nb, np.zeros(3), runs=runs)
    np.testing.assert_array_equal(c_out, c)
    mu = gaussian_sensitivity(priv.norms, priv.idx, g, nb) / c
    assert np.all(mu <= target * (1 + 1e-12))
    below = gaussian_sensitivity(priv.norms, priv.idx, g * (1 - 1e-9), nb) / c
    assert np.all(below > target)  # the least decay: a hair faster breaks the budget
    assert g[1] > g[2]  # the agent with twice the noise decays faster
    floor = np.array([0.99, 0.0, 0.0])
    g2, _ = gaussian_schedule(priv, c, eps, delta, nb, floor, runs=runs)
    assert g2[0] == 0.99 and g2[1] == g[1] and g2[2] == g[2]
    with pytest.raises(BudgetInfeasibleError) as info:
        gaussian_schedule(priv, np.full(3, 1e-3), eps, delta, nb, np.zeros(3), runs=runs)
    assert "Gaussian accountant" in str(info.value) and f"{target:.6g}" in str(info.value)
    # the refusal prices g -> 1 with the vertex bound: the least eps_star is what that sensitivity meets over the runs
    worst = float(np.max(gaussian_sensitivity(priv.norms, priv.idx, np.full(3, ALMOST_ONE), nb))) / 1e-3
    assert info.value.least_eps_star == pytest.approx(gaussian_epsilon(delta, worst * np.sqrt(runs)), rel=1e-9)
    g1, _ = gaussian_schedule(priv, c, eps, delta, nb, np.zeros(3))  # one run by default: a faster decay suffices
    mu1 = gaussian_sensitivity(priv.norms, priv.idx, g1, nb) / c
    assert np.all(g1 < g) and np.all(mu1 <= gaussian_target(eps, delta) * (1 + 1e-12)) and np.all(mu1 > target)


def test_switching_schedule_meets_the_budget_at_the_least_decay():
    priv, cl = _switching_class("full")
    nb = Neighbouring(1.0, 0.2)
    eps, delta = 2.0, 1e-5
    target = gaussian_target(eps, delta, 2)
    g, c = gaussian_switching_schedule(priv, None, eps, delta, nb, np.zeros(2), runs=2)
    expected_g = np.minimum(np.maximum(0.0, np.maximum(priv.rate_domain, 0.2) + G_MARGIN), ALMOST_ONE)
    np.testing.assert_array_equal(g, expected_g)
    np.testing.assert_allclose(gaussian_switching_mu(priv, c, g, nb), target, rtol=1e-12)
    c = np.array([4.0, 4.0])
    g, c_out = gaussian_switching_schedule(priv, c, eps, delta, nb, np.array([0.0, 0.97]), runs=2)
    np.testing.assert_array_equal(c_out, c)
    mu = gaussian_switching_mu(priv, c, g, nb)
    assert np.all(mu <= target * (1 + 1e-12)) and g[1] >= 0.97
    assert gaussian_switching_mu(priv, c, g * (1 - 1e-5), nb)[0] > target
    with pytest.raises(BudgetInfeasibleError) as info:
        gaussian_switching_schedule(priv, np.full(2, 1e-3), eps, delta, nb, np.zeros(2), runs=2)
    assert "for every switching signal" in str(info.value) and f"{target:.6g}" in str(info.value)
    worst = float(np.max(gaussian_switching_mu(priv, np.full(2, 1e-3), np.full(2, ALMOST_ONE), nb)))
    assert info.value.least_eps_star == pytest.approx(gaussian_epsilon(delta, worst * np.sqrt(2)), rel=1e-9)
    with pytest.raises(DpdesignInputError, match=r"^c: "):
        gaussian_switching_schedule(priv, np.ones(3), eps, delta, nb, np.zeros(2))
    g1, _ = gaussian_switching_schedule(priv, c, eps, delta, nb, np.array([0.0, 0.97]))  # one run by default
    mu1 = gaussian_switching_mu(priv, c, g1, nb)
    assert g1[0] < g[0] and np.all(mu1 <= gaussian_target(eps, delta) * (1 + 1e-12)) and mu1[0] > target


# --------------------------------------------------------------------------- the overlap refinement on a known V_k


def _refine_with(monkeypatch, V, searched, interior: float, best_k: int = 1, inexact=()):
    """Run ``_refine`` with its searches replaced by the maps ``V[k](x)`` (x = tail / r^k), 10 nodes per search.

    Returns the result and the searches made, (k, x) in order; the calls whose index is in ``inexact`` report a
    search that ran out of budget."""
    import dpdesign.privacy.gaussian_switching as gs
    from dpdesign.privacy.switching import SearchResult

    pb = SimpleNamespace(r=0.9)
    calls = []

    def search(pb_, k, first, W, budget, tail=0.0):
        assert pb_ is pb and not first and budget == gs._NODE_BUDGET
        x = tail / pb.r**k
        calls.append((k, x))
        return SearchResult(float(V[k](x)), 0.0, 10, len(calls) - 1 not in inexact, np.zeros(0, dtype=np.int64))

    monkeypatch.setattr(gs, "_search", search)
    return gs._refine(pb, np.zeros(25), list(searched), interior, best_k), calls


def _affine(b: float, s: float):
    return lambda x: b + s * x


def test_refinement_on_an_affine_V_takes_aitkens_limit_raised_by_its_step(monkeypatch):
    """V_k(x) = b_k + s x (slope s below r^k): the pass over k >= 4 picks the least V_k(interior); two steps later
    Aitken's estimate is the fixed point x* = b / (1 - s) exactly, raised by 1 % it proves itself, and the bound is
    V_k(1.01 x*) = x* (1 + 0.01 s).  Five searches: three for the pass, one step, one check of the guess."""
    s = 0.5
    for best, b in [(6, {4: 0.12, 6: 0.1, 8: 0.11}), (4, {4: 0.1, 6: 0.11, 8: 0.12})]:
        V = {k: _affine(bk, s) for k, bk in b.items()} | {k: _affine(1.0, s) for k in (1, 2, 3)}
        xstar = b[best] / (1 - s)  # 0.2: the second differences stay below 1
        (x, k, nodes, exact), calls = _refine_with(monkeypatch, V, [1, 2, 3, 4, 6, 8], 1.0)
        assert x == pytest.approx(xstar * (1 + 0.01 * s), rel=1e-12) and k == best and nodes == 50 and exact
        assert [c[0] for c in calls] == [4, 6, 8, best, best]
        assert calls[-1][1] == pytest.approx(1.01 * xstar, rel=1e-12) and calls[3][1] == pytest.approx(V[best](1.0), rel=1e-12)
        assert V[best](x) <= x and x >= xstar  # it proves itself, so it is above the fixed point (and mu*)
    (_, _, nodes, exact), _ = _refine_with(monkeypatch, V, [1, 2, 3, 4, 6, 8], 1.0, inexact=(3,))
    assert nodes == 50 and not exact  # one search out of budget: the refinement is not exact


def test_refinement_iterates_until_the_gain_is_below_its_tolerance_when_aitkens_guess_is_above(monkeypatch):
    """Started 3 % above x*, the raised guess 1.01 x* is above the iterates: no guess is tried, ``x <- V_k(x)``
    runs until a step gains less than 1e-3 of x (slope 1/4, x* = 4: after three steps, at x* (1 + 0.03 / 4^4), where
    a gain below 1e-3 / x would take a fourth); slope 1/2, x* = 2: four rounds end it, at x* (1 + 0.03 / 2^5)."""
    for s, steps, b in [(0.25, 3, 3.0), (0.5, 4, 1.0)]:
        V = {4: _affine(b, s), 6: _affine(b + 1.0, s)}
        xstar = b / (1 - s)
        (x, k, nodes, exact), calls = _refine_with(monkeypatch, V, [1, 2, 4, 6], xstar * 1.03, best_k=2)
        assert x == pytest.approx(xstar * (1 + 0.03 * s ** (steps + 1)), rel=1e-12) and k == 4
        assert nodes == 10 * (2 + steps) and [c[0] for c in calls] == [4, 6] + [4] * steps and exact


def test_refinement_keeps_the_last_iterate_that_a_search_did_not_improve(monkeypatch):
    """A search may not lower its input (a budget-limited V_k above x): the last iterate is returned (it is V_k of
    an x that proved itself).  Here V(x) = 1 + x / 2 above 3.5 and 3.5 below: 10, 6, 4, 3; Aitken's guess 2.02 is
    checked twice and fails (V = 3.5); V(3) = 3.5 is not below 3."""
    V = {4: lambda x: 1.0 + 0.5 * x if x > 3.5 else 3.5}
    (x, k, nodes, exact), calls = _refine_with(monkeypatch, V, [1, 2, 3, 4], 10.0)
    assert x == 3.0 and k == 4 and nodes == 60 and exact
    assert [round(c[1], 12) for c in calls] == [10.0, 6.0, 2.02, 4.0, 2.02, 3.0]


def test_refinement_with_no_gain_returns_the_triangle_bound_and_its_k(monkeypatch):
    """No V_k(interior) below interior (here equal): the triangle bound and its k come back, after the one pass."""
    V = {4: lambda x: x, 6: lambda x: x + 1.0}
    (x, k, nodes, exact), calls = _refine_with(monkeypatch, V, [1, 2, 3, 4, 6], 2.5, best_k=3)
    assert (x, k, nodes, exact) == (2.5, 3, 20, True) and [c[0] for c in calls] == [4, 6]


def test_refinement_below_four_searched_counts_refines_the_largest(monkeypatch):
    """When the sizes stopped before 4 inputs (r^k tiny or a search out of budget), only the largest searched count
    is refined, even where a smaller one would give less."""
    V = {2: _affine(0.01, 0.5), 3: _affine(0.1, 0.5)}
    (x, k, nodes, _), calls = _refine_with(monkeypatch, V, [1, 2, 3], 1.0)
    assert k == 3 and calls[0] == (3, 1.0) and {c[0] for c in calls} == {3}
    assert x == pytest.approx(0.2 * 1.005, rel=1e-12) and nodes == 30


# --------------------------------------------------------------------------- the switching search against enumeration


def _enumerated_heads(cl, g: float, alpha: float, k: int, first: bool, tail: float):
    """Every degree sequence of the search's k + free steps x every k-input vertex head (first sign +), priced by the
    protocol's recursion: the leaf values ``sqrt(Lambda_k + (sqrt(Lambda_after + U(w)) + tail)^2)``, the truncated
    mu of each pair over those steps, and the search's problem (its U is the tail under test elsewhere)."""
    pb = _Problem(cl, g, alpha)
    dyn, q, depth = cl.dyn, pb.q, k + pb.free
    codes = _vertex_codes(k, q)
    dy = _vertex_dy(codes, q, alpha, depth + 1)
    values, truncated = [], []
    for seq in itertools.product(range(pb.D), repeat=depth):
        z = _responses(dyn.F, dyn.G, dyn.E[0], dyn.released, dy, g, signal=(*seq, 0), first=first)
        sq = np.einsum("bkn,bkn->bk", z[:, :depth], z[:, :depth])
        lam_k, lam_after = sq[:, :k].sum(axis=1), sq[:, k:].sum(axis=1)
        w = z[:, depth, : pb.n]  # the scaled state after the last searched step (no input there)
        values.append(np.sqrt(lam_k + (np.sqrt(lam_after + pb.U(w)) + tail) ** 2))
        truncated.append(np.sqrt(lam_k + lam_after))
    return np.concatenate(values), np.concatenate(truncated), pb


def _path_mu(cl, pb, path: np.ndarray, g: float, alpha: float, first: bool) -> float:
    """mu of a search path's pair along its degrees (codes: degree * (2q + 1) + input, 2q: none), by the recursion."""
    width = 2 * pb.q + 1
    dy = np.zeros((1, len(path), pb.q))
    for s, c in enumerate(path % width):
        if c < 2 * pb.q:
            dy[0, s, c % pb.q] = (1.0 if c < pb.q else -1.0) * alpha**s
    dyn = cl.dyn
    return float(_mu(dyn.F, dyn.G, dyn.E[0], dyn.released, dy, g, path // width, first)[0])


@pytest.mark.parametrize("batch", [512, 2])
@pytest.mark.parametrize("observer", ["full", "reduced"])
def test_switching_search_is_the_maximum_over_every_head_and_signal(observer, batch, monkeypatch):
    """``_search`` (What_k, and with a tail the refinement's V_k) against every degree sequence x vertex head of
    2 and 3 inputs, with W_1, W_2 enumerated too (its pruning uses them): equal to 1e-9, exact; its lower bound a
    real pair at least as large as the best leaf's own truncated mu, never above the best truncated mu.  With
    batches of 2 nodes the search is nearly depth-first, so its pruning, not one wide batch, finds the maximum."""
    import dpdesign.privacy.switching as switching
    from dpdesign.privacy.gaussian_switching import _search

    monkeypatch.setattr(switching, "BATCH", batch)
    _, cl = _switching_class(observer)
    g, alpha = 0.9, 0.6
    W = np.zeros(4)
    for k in (1, 2, 3):
        W[k] = _enumerated_heads(cl, g, alpha, k, False, 0.0)[0].max()
    for k, first, x in [(2, False, 0.0), (3, False, 0.0), (3, False, 2.0), (2, True, 1.5), (3, True, 0.0)]:
        if first and not cl.dyn.released:
            continue
        tail = (alpha / g) ** k * x
        values, truncated, pb = _enumerated_heads(cl, g, alpha, k, first, tail)
        found = _search(pb, k, first, W, 10**6, tail=tail)
        assert found.exact and found.upper == pytest.approx(values.max(), rel=1e-9)
        best_leaf = truncated[values >= values.max() * (1 - 1e-12)].min()
        assert best_leaf * (1 - 1e-12) <= found.lower <= truncated.max() * (1 + 1e-12)
        assert found.path.dtype == np.int64 and _path_mu(cl, pb, found.path, g, alpha, first) == pytest.approx(found.lower, rel=1e-9)


def test_switching_search_out_of_budget_returns_its_largest_open_bound():
    """No budget: the root, bound inf, is the open node (0 nodes, not exact); a small budget: above the enumerated
    maximum (sound), not exact; the first level fixes the first input's sign (mu(v) = mu(-v)): q heads per degree."""
    from dpdesign.privacy.gaussian_switching import _children, _search

    _, cl = _switching_class("full")
    values, _, pb = _enumerated_heads(cl, 0.9, 0.6, 3, False, 0.0)
    W = np.array([0.0, np.inf, np.inf, np.inf])
    none = _search(pb, 3, False, W, 0)
    assert none.upper == np.inf and none.nodes == 0 and not none.exact and none.lower == 0.0
    assert none.path.size == 0 and none.path.dtype == np.int64  # codes are integers, even with no step
    small = _search(pb, 3, False, W, 50)
    assert not small.exact and small.nodes >= 50 and small.upper >= values.max() * (1 - 1e-12)
    width = 2 * pb.q + 1
    for t, count in [(0, pb.q), (1, 2 * pb.q)]:
        w2, lam2, codes = _children(pb, t, 3, False, np.zeros((1, pb.n)), np.zeros(1))
        assert w2.shape == (pb.D * count, pb.n) and lam2.shape == (pb.D * count,)
        assert sorted(codes) == sorted(d * width + j for d in range(pb.D) for j in range(count))


# --------------------------------------------------------------------------- the switching bound's bookkeeping


def _with_dynamics(cl, F, G, E):
    import dataclasses

    return dataclasses.replace(cl, dyn=DifferenceDynamics(np.asarray(F), np.asarray(G), np.asarray(E), released=cl.dyn.released))


def test_a_class_no_input_moves_has_zero_sensitivity_and_an_empty_pair():
    """G = E = 0 (the estimate ignores the agent's output): every search finds 0, the refinement gains nothing (its
    triangle k is kept), and the reported pair is empty (integer codes, no step)."""
    _, cl = _switching_class("full")  # (a released output moves by itself: the reduced observer has no zero class)
    zero = _with_dynamics(cl, cl.dyn.F, np.zeros_like(cl.dyn.G), np.zeros_like(cl.dyn.E))
    sb = gaussian_switching_bound(zero, 0.9, Neighbouring(1.0, 0.6))
    assert sb.value == sb.interior == sb.lower == sb.vertex == sb.vertex_interior == 0.0
    assert sb.signal == () and sb.dy.shape == (0, cl.dyn.G.shape[2]) and sb.best_k == 1 and sb.exact
    assert sb.sizes == (1, 2, 3, 4, 6, 8, 12, 16, 24)  # r = 2/3: r^24 > 1e-4, every size is searched


def test_the_reported_pair_uses_the_output_that_matters():
    """The full-order class with its two outputs swapped: its worst pair moves the second output (code 1), and the
    reported pair, decoded, is that real pair (mu by the recursion equals ``lower``)."""
    _, cl = _switching_class("full")
    swapped = _with_dynamics(cl, cl.dyn.F, cl.dyn.G[:, :, ::-1], cl.dyn.E[:, :, ::-1])
    for alpha in (0.2, 0.8):
        sb = gaussian_switching_bound(swapped, 0.9, Neighbouring(1.0, alpha))
        assert len(sb.dy) > 0 and np.all(sb.dy[:, 1] != 0) and np.all(sb.dy[:, 0] == 0)
        assert _decoded_mu(swapped, sb, 0.9) == pytest.approx(sb.lower, rel=1e-9)


@pytest.mark.parametrize("observer", ["full", "reduced"])
def test_switching_bound_counts_every_search_and_is_exact_only_if_every_search_is(observer, monkeypatch):
    """``nodes`` is the sum over the sizes' searches, the refinement's and the first-step ones; one search out of
    budget in any of those phases makes the bound inexact.  With a released output the value is the least
    first-step V_k(mu*) over the searched k (the refinement's tail r^k vertex_interior), not the triangle split."""
    import dpdesign.privacy.gaussian_switching as gs
    from dataclasses import replace

    _, cl = _switching_class(observer)
    nb = Neighbouring(1.0, 0.2)  # fast fade: every search finishes within its budget
    search = gs._search
    log = []

    def spy(pb, k, first, W, budget, tail=0.0):
        found = search(pb, k, first, W, budget, tail=tail)
        phase = "first" if first else ("refine" if tail else "sizes")
        log.append((phase, k, tail / pb.r**k, found))
        return replace(found, exact=False) if phase == spy.inexact and not any(p == phase for p, *_ in log[:-1]) else found

    spy.inexact = None
    monkeypatch.setattr(gs, "_search", spy)
    sb = gaussian_switching_bound(cl, 0.9, nb)
    assert sb.nodes == sum(f.nodes for *_, f in log) and sb.exact
    phases = {p for p, *_ in log}
    assert phases == ({"sizes", "refine", "first"} if cl.dyn.released else {"sizes", "refine"})
    if cl.dyn.released:
        firsts = [(x, f.upper) for p, _, x, f in log if p == "first"]
        assert all(x == pytest.approx(sb.vertex_interior, rel=1e-12) for x, _ in firsts)
        assert sb.vertex == min(u for _, u in firsts)
    for phase in sorted(phases):
        log.clear()
        spy.inexact = phase
        assert not gaussian_switching_bound(cl, 0.9, nb).exact


def test_class_mu_computes_each_class_and_decay_once_and_bounds_its_cache(monkeypatch):
    """A repeated call is served from the cache (one bound per class, decay and relation), two classes at the same
    decay do not share an entry, the cache is cleared when it exceeds 4096 entries; a huge onset overflows to inf
    silently."""
    import dpdesign.privacy.gaussian_switching as gs

    _, full = _switching_class("full")
    _, reduced = _switching_class("reduced")
    computed = []
    original = gs.gaussian_switching_bound

    def counting(cl, g, neighbouring, *, bound="vertex"):
        computed.append(cl)
        return original(cl, g, neighbouring, bound=bound)

    monkeypatch.setattr(gs, "gaussian_switching_bound", counting)
    monkeypatch.setattr(gs, "_CACHE", {})
    nb = Neighbouring(1.0, 0.2)
    first = [class_mu(cl, 0.9, nb) for cl in (full, reduced, full, reduced)]
    assert computed == [full, reduced] and first[0] == first[2] != first[1] == first[3]
    assert first[0] == original(full, 0.9, nb).value and first[1] == original(reduced, 0.9, nb).value
    filler = {("filler", i): (full, 0.0) for i in range(4096)}
    monkeypatch.setattr(gs, "_CACHE", dict(filler))
    class_mu(full, 0.9, nb)
    assert len(gs._CACHE) == 4097  # 4096 entries: kept
    class_mu(full, 0.95, nb)
    assert len(gs._CACHE) == 1  # 4097: cleared, then the new entry
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert class_mu(full, 0.9, Neighbouring(1.0, 0.2, max_onset=10**4)) == float("inf")


@pytest.mark.parametrize("observer, over_rate, tail", [("full", 1.02, "lyapunov"), ("full", None, "quadratic"),
                                                       ("reduced", None, "either")])
def test_switching_tail_is_one_free_step_then_the_smaller_supersolution_on_the_inputs_states(observer, over_rate, tail):
    """``U(y) = ||y||^2 + max_d Ubar(Ft_d y)`` with Ubar the common-Lyapunov one, ``|y|_*^2 / (lambda_min(P)
    (1 - rt^2))`` (``|y|_*^2`` the largest ``y' Pi' P Pi y / rate^(2l)`` over products Pi of l < lift degree
    matrices), or ``y' Q y`` (Q of ``_quadratic_tail``) where that is below it on the unit vectors and the input
    columns of Gt and E.  Near the rate (g = 1.02 rate, lift 4) the Lyapunov one is kept, at g = 0.9 the quadratic."""
    _, cl = _switching_class(observer)
    g = cl.rate_lyapunov * over_rate if over_rate else 0.9
    pb = _Problem(cl, g, 0.1)
    F, P = cl.dyn.F, 0.5 * (cl.P + cl.P.T)
    rt = cl.rate_lyapunov / g
    products = [np.linalg.multi_dot([np.eye(pb.n), *F[list(seq)]]) if seq else np.eye(pb.n)
                for l in range(cl.lift) for seq in itertools.product(range(pb.D), repeat=l)]

    def lyapunov(y):
        star = np.max([np.einsum("bi,ij,bj->b", y @ M.T, P, y @ M.T) / cl.rate_lyapunov ** (2 * l)
                       for M, l in zip(products, [l for l in range(cl.lift) for _ in range(pb.D**l)])], axis=0)
        return star / (np.min(np.linalg.eigvalsh(P)) * (1 - rt**2))

    Q = _quadratic_tail(F / g, P)
    probes = np.concatenate([np.eye(pb.n), (cl.dyn.G / g).transpose(0, 2, 1).reshape(-1, pb.n), cl.dyn.E[0].T])
    probes = probes[np.any(probes != 0, axis=1)]  # full order: E = 0, a zero probe says nothing
    ratio = np.max(np.einsum("bi,ij,bj->b", probes, Q, probes) / lyapunov(probes)) if Q is not None else np.inf
    quadratic = ratio < 1
    if abs(ratio - 1) > 1e-6:  # one state (the reduced observer): the two coincide, either gives the same U
        assert quadratic == (tail == "quadratic")
    ubar = (lambda y: np.einsum("bi,ij,bj->b", y, Q, y)) if quadratic else lyapunov
    y = np.random.default_rng(11).standard_normal((30, pb.n))
    expected = np.einsum("bn,bn->b", y, y) + np.max([ubar(y @ (F[d] / g).T) for d in range(pb.D)], axis=0)
    np.testing.assert_allclose(pb.U(y), expected, rtol=1e-7)  # lambda_min carries a 1e-9 rounding margin


@pytest.mark.parametrize("seed, P_from, winner", [(2, "random", "mean"), (3, "random", "a degree"), (9, "Stein mix", "P")])
def test_quadratic_tail_is_the_least_of_its_documented_candidates(seed, P_from, winner):
    """Random contracting pairs Ft_d (2 states): Q is ``S / decrease(S)`` for the candidate S with the least
    ``lambda_max(S) / decrease(S)`` among the class's P and the Stein solutions of each Ft_d and of their mean at
    theta = 1, 1.05, 1.2 (those with ``S > 0`` decreasing along every degree); it does not depend on P's scale.  The
    seeds are cases where the mean's candidate wins, where P fails (it does not decrease along a degree) and a later
    one wins, and where P (a mix of the Stein solutions, eigenvalues below 1) wins."""
    rng = np.random.default_rng(seed)
    Ft = rng.standard_normal((2, 2, 2))
    Ft *= 0.6 / np.max(np.abs(np.linalg.eigvals(Ft)))
    if P_from == "random":
        A = rng.standard_normal((2, 2))
        P = A @ A.T + 0.1 * np.eye(2)
    else:
        S0, S1 = (scipy.linalg.solve_discrete_lyapunov(F.T, np.eye(2)) for F in Ft)
        P = 0.05 * (S0 + S1 + S0.T + S1.T) / 2

    def decrease(S):
        return min(float(np.min(np.linalg.eigvalsh(S - F.T @ S @ F))) for F in Ft)

    named = [("P", P)] + [(name, 0.5 * (S + S.T)) for name, M in [("a degree", Ft[0]), ("a degree", Ft[1]), ("mean", Ft.mean(axis=0))]
                          for th in (1.0, 1.05, 1.2) for S in [scipy.linalg.solve_discrete_lyapunov(M.T / th, np.eye(2))]]
    valid = [(float(np.max(np.linalg.eigvalsh(S))) / decrease(S), name, S) for name, S in named
             if decrease(S) > 0 and np.min(np.linalg.eigvalsh(S)) > 0]
    least, name, S = min(valid, key=lambda v: v[0])
    assert name == winner and (P_from == "Stein mix") == (np.max(np.linalg.eigvalsh(P)) < 1)
    assert (decrease(P) <= 0) == (seed == 3)
    Q = _quadratic_tail(Ft, P)
    np.testing.assert_allclose(Q, S / decrease(S), rtol=1e-6)
    assert float(np.max(np.linalg.eigvalsh(Q))) == pytest.approx(least, rel=1e-6)
    np.testing.assert_allclose(_quadratic_tail(Ft, P * 1e-3), Q, rtol=1e-9)


@pytest.mark.parametrize("observer", ["full", "reduced"])
def test_switching_bound_is_the_least_of_the_vertex_and_the_common_l2_gain_bounds_where_the_gain_binds(observer):
    """alpha/g = 0.89: the common l2-gain bound (its certificate seeded with the class's P when lift is 1) is below
    the vertex bound, and the value is the least of the two, interior and first-step alike; both stay above the
    pairs enumerated along every degree sequence of 6 steps (held 150 more)."""
    from dpdesign.privacy.gaussian_gain import switching_gain_bound

    _, cl = _switching_class(observer)
    g, alpha = 0.9, 0.8
    sb = gaussian_switching_bound(cl, g, Neighbouring(1.0, alpha))
    dyn = cl.dyn
    gain = switching_gain_bound(dyn.F, dyn.G, dyn.E[0], dyn.released, g, alpha, lyapunov=cl.P if cl.lift == 1 else None)
    assert gain is not None and gain.value < sb.vertex and gain.interior < sb.vertex_interior
    assert sb.value == min(sb.vertex, gain.value) and sb.interior == min(sb.vertex_interior, gain.interior)
    assert _switching_pairs(cl, g, alpha, 1.0, 4, 6, 150) <= sb.value * (1 + 1e-12)


@pytest.mark.parametrize("degrees", [2, 3])
def test_free_steps_stop_at_a_twentieth_of_the_rate_at_most_12_and_at_2_to_the_12_signals(degrees):
    """The reduced observer's class (lift 1), with the mean of its two degrees' matrices as a third degree (it
    contracts in the same P), at g = 0.6 (rt = 0.75, rt^11 <= 1/20 first): 11 free steps with two degrees, 7 with
    three (3^7 <= 2^12 < 3^8)."""
    _, cl = _switching_class("reduced")
    F, G, E = cl.dyn.F, cl.dyn.G, cl.dyn.E
    if degrees == 3:
        F, G, E = (np.concatenate([M, M.mean(axis=0, keepdims=True)]) for M in (F, G, E))
    pb = _Problem(_with_dynamics(cl, F, G, E), 0.6, 0.2)
    rt = cl.rate_lyapunov / 0.6
    T = next(t for t in range(1, 100) if rt**t <= 0.05)
    cap = max(t for t in range(0, 13) if degrees**t <= 2**12)
    assert T == 11 and pb.D == degrees and pb.free == min(T, 12, cap) == (11 if degrees == 2 else 7)


# --------------------------------------------------------------------------- the fixed-graph bound's bookkeeping


@pytest.mark.parametrize("released", [False, True])
def test_vertex_bound_counts_every_search_and_is_exact_only_if_every_search_is(released, monkeypatch):
    """``nodes`` is the sum over the branch and bound's searches (the sizes of W, then the first-step one); one
    search out of budget makes the bound inexact."""
    dyn = _dynamics(3 if released else 1, 2, 2, released, 0.5)
    norms = ImpulseNorms(dyn)
    nb = Neighbouring(1.0, 0.3)
    search = gaussian_module.branch_and_bound
    counts = []

    def spy(gram, k, q, W, r):
        up, lo, ch, nodes, ok = search(gram, k, q, W, r)
        counts.append(nodes)
        return up, lo, ch, nodes, ok and len(counts) != spy.inexact

    spy.inexact = 0
    monkeypatch.setattr(gaussian_module, "branch_and_bound", spy)
    b = gaussian_bound(norms, 0, 0.7, nb)
    assert b.exact and len(counts) >= 2 and b.nodes == sum(counts) and all(c > 0 for c in counts)
    for which in (1, len(counts)):  # the first size searched, and the last search
        counts.clear()
        spy.inexact = which
        assert not gaussian_bound(norms, 0, 0.7, nb).exact


def test_vertex_bound_horizon_and_memory_cap_at_their_ends(monkeypatch):
    """The horizon is the least power of two whose tail is below 1e-7 of the total (512 here, where 1e-6 gives 256);
    a product exactly at the memory cap is kept; at J0 = 8 a cap too small for anything halves H down to J + 1 and
    stops there (sound: the tails carry the rest)."""
    dyn = _dynamics(0, 2, 1, False, 0.8)
    norms = ImpulseNorms(dyn)
    nb = Neighbouring(1.0, 0.1)
    J0 = choose_exact_steps(0.1 / 0.85, most=60)
    H0 = choose_horizon(norms, 0, 0.85, J0, tol=1e-7)
    assert H0 == 512 and choose_horizon(norms, 0, 0.85, J0, tol=1e-6) == 256
    b = gaussian_bound(norms, 0, 0.85, nb)
    assert (b.J, b.H) == (J0, H0)
    monkeypatch.setattr(gaussian_module, "_VEC_DOUBLES", J0 * 1 * (H0 * 2 + J0 * 1))
    assert (gaussian_bound(norms, 0, 0.85, nb).J, gaussian_bound(norms, 0, 0.85, nb).H) == (J0, H0)
    dyn8 = _dynamics(3, 2, 2, True, 0.5)
    monkeypatch.setattr(gaussian_module, "_VEC_DOUBLES", 1)
    b8 = gaussian_bound(ImpulseNorms(dyn8), 0, 0.8, Neighbouring(1.0, 0.32))
    assert (b8.J, b8.H) == (8, 9) and b8.exact


def test_sensitivity_with_a_huge_onset_is_inf_silently():
    dyn = _dynamics(1, 2, 1, False, 0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = gaussian_sensitivity(ImpulseNorms(dyn), np.array([0]), np.array([0.8]), Neighbouring(1.0, 0.3, max_onset=10**4))
    assert out[0] == float("inf")


def test_vertex_bound_gives_way_to_the_l2_gain_bound_where_that_is_less():
    """alpha/g = 0.75 on a one-output plant: the l2-gain bound (computed here by its own function) is below the
    vertex bound and is the value, interior and first-step alike; it stays above every 5-input vertex pair."""
    from dpdesign.privacy.gaussian_gain import gain_bound

    dyn = _dynamics(0, 2, 1, False, 0.5)
    g, alpha = 0.8, 0.6
    b = gaussian_bound(ImpulseNorms(dyn), 0, g, Neighbouring(1.0, alpha))
    gain = gain_bound(dyn.F[0], dyn.G[0], dyn.E[0], dyn.released, g, alpha)
    assert gain is not None and b.gain == gain.value and b.gain_interior == gain.interior
    assert b.value == gain.value < b.vertex and b.interior == gain.interior < b.vertex_interior
    pairs = _mu(dyn.F[0], dyn.G[0], dyn.E[0], False, _vertex_dy(_vertex_codes(5, 1), 1, alpha, 200), g)
    assert pairs.max() <= b.value * (1 + 1e-12)


def test_vertex_bound_reports_its_pair_with_three_outputs():
    """Three outputs (codes +-(j + 1) decoded to j = |code| - 1): the reported pair, simulated, is the lower bound."""
    dyn = _dynamics(4, 2, 3, False, 0.5)
    g, alpha = 0.7, 0.2
    b = gaussian_bound(ImpulseNorms(dyn), 0, g, Neighbouring(1.0, alpha))
    dy = np.zeros((1, b.H, 3))
    dy[0, np.arange(b.J), b.outputs] = b.signs * alpha ** np.arange(b.J)
    assert set(b.outputs) <= {0, 1, 2} and b.lower > 0
    assert _mu(dyn.F[0], dyn.G[0], dyn.E[0], False, dy, g)[0] == pytest.approx(b.lower, rel=1e-10)
