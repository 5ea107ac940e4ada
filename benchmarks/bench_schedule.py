"""How far the accuracy objective's geometric schedule is from the best schedule of any shape, under both relations.

Initial-state neighbouring, per case: ``design_gains(..., neighbouring="initial_state", objective="accuracy", max_rate=CEILING)`` picks
gains and a schedule ``b_i(k) = c_i g_i^k`` (no noise before the first moved broadcast).  For the same
gains, eps_star and rate ceiling, a generic optimiser (scipy SLSQP) then chooses the first 30 scales
``b(k)`` freely and a geometric tail ``b(29) q^(k - 29)`` with ``q <= CEILING``, per agent class, to
minimise the same agreement offset ``sum_k u(k) b(k)^2`` under the same exact initial-state budget
``m max_j sum_k ||S Phi^k J e_j||_1 / b(k) <= eps_star``.  The column ``geo/opt`` is the geometric
schedule's offset over the optimiser's (1 = the geometric family is optimal; the goal is <= 1.05), ``worst
class`` the same ratio for the agent class where the two differ most.

Output neighbouring (``||dy(k)||_1 <= m alpha^k``): the vertex bound prices only ``b = c g^k``, so both
sides are priced by the one sound accountant of general schedules, the triangle bound
(:func:`dpdesign.privacy.triangle.triangle_generic` on a ``GeneralSchedule``): its loss is linear in
``1 / b(k)``, ``m sum_k conv(k) / b(k)`` plus a proven tail, with ``conv(k) = sum_s ||H(k, s)||_1 alpha^s``.
The geometric side is the design's decays ``g_i`` with ``c_i`` re-priced by that accountant (``geo``), and
the best decay of the geometric family under it (``family``, a bounded 1-D search); ``own/opt`` is the design
as it runs (its c_i from the tighter vertex bound, which prices only geometric schedules); the optimiser's
schedule is re-priced by the same accountant (its proven tail included) and scaled to meet eps_star
exactly before its offset is taken.

``opt offset`` is the least offset any schedule tried reaches (the optimiser's, started from the
geometric schedule, or one of the shapes below), so each ratio is at least 1.

Two other shapes show what would close a gap: ``1st/opt``, a free first noisy scale ``b(start)`` then
``g^k`` (initial state only), and ``shp/opt``, the response-shaped schedule
``b(t) = (max_j a_tj / u_t)^(1/3)`` for t < 30 then a geometric tail, ``a_tj`` the loss's weight on
``1 / b(t)``: for one vertex this is the exact per-step optimum of ``sum_t u_t b_t^2`` under
``sum_t a_t / b_t <= eps`` (stationarity ``2 u_t b_t = lambda a_t / b_t^2``), so it follows the
oscillation of the responses the geometric family cannot.  Each ``worst`` column is the ratio of the
agent class where that shape is furthest from the optimiser.

Printed, not asserted (timed and optimised quantities live here, not in the tests).
"""

from __future__ import annotations

import time

import networkx as nx
import numpy as np
import scipy.optimize

import dpdesign as dp
from dpdesign.examples import example1
from dpdesign.model.agreement import _split
from dpdesign.model.protocol import protocol_pair
from dpdesign.privacy.dynamics import gain_privacy
from dpdesign.privacy.initial_state import initial_state_dynamics
from dpdesign.privacy.neighbouring import GeneralSchedule, Neighbouring
from dpdesign.privacy.triangle import triangle_generic

#: Free steps of the generic schedule, the horizon of the sums, the rate ceiling shared by both.
FREE, HORIZON, CEILING, EPS_STAR = 30, 1500, 0.95, 1.0
#: The ceiling of the cases whose gains are slower than CEILING (path(10) under output neighbouring: 0.951).
FALLBACK_CEILING = 0.97
#: The output envelope's decay (design_gains' default).
ALPHA = 0.5


def _step_weights(design, H: int) -> np.ndarray:
    """u(t): the agreement offset (or, for Schur A, the deviation energy) of unit-variance Laplace noise at step t alone,
    per unit amplitude ``r_j d_j`` (the formulas of dpdesign.model.agreement, one step at a time)."""
    A, B, back = protocol_pair(design.system, design.coordinates)
    G = B @ design.K
    split = _split(np.asarray(A, float))
    if split.S11.size:
        Si = np.linalg.inv(split.S11)
        P = back @ split.Qu
        H0 = Si @ split.Eu @ G
        out, M = np.empty(H), np.eye(Si.shape[0])
        for t in range(H):
            Y = P @ M @ H0
            out[t] = 2.0 * np.sum(Y * Y)
            M = Si @ M
        return out
    import scipy.linalg

    X = scipy.linalg.solve_discrete_lyapunov(A, G @ G.T)
    return np.full(H, 2.0 * float(np.trace(back @ X @ back.T)))


def _responses(dyn, row: int, H: int) -> np.ndarray:
    """a[t, j] = ||S Phi^t J e_j||_1 for t < H."""
    Z, out = dyn.J.copy(), np.empty((H, dyn.J.shape[1]))
    for t in range(H):
        out[t] = np.abs(dyn.S @ Z).sum(axis=0)
        Z = dyn.Phi[row] @ Z
    return out


def _optimal(a: np.ndarray, u: np.ndarray, start: int, m: float, eps: float, q_low: float, x0: np.ndarray,
             q0: float, ceiling: float = CEILING) -> tuple[float, np.ndarray, float]:
    """Least ``sum_t u_t b_t^2`` over free b(start..FREE-1) and a geometric tail of ratio q in [q_low, ceiling].

    Returns the least cost found, the schedule's first FREE scales and its tail ratio q.
    """
    H = a.shape[0]
    t_tail = np.arange(FREE, H) - (FREE - 1)

    def schedule(z: np.ndarray) -> np.ndarray:
        logb, logq = z[:-1], z[-1]
        b = np.zeros(H)
        b[start:FREE] = np.exp(logb)
        b[FREE:] = np.exp(logb[-1] + t_tail * logq)
        return b

    def cost(z):
        b = schedule(z)
        return float(np.sum(u * b * b))

    def budgets(z):  # eps - loss_j >= 0 for every vertex j
        b = schedule(z)
        with np.errstate(divide="ignore", over="ignore"):
            inv = np.where(b > 0, 1.0 / np.maximum(b, 1e-300), 0.0)
        return eps - m * (a[start:] * inv[start:, None]).sum(axis=0)

    z0 = np.r_[np.log(x0[start:FREE]), np.log(q0)]
    bounds = [(None, None)] * (FREE - start) + [(np.log(q_low), np.log(ceiling))]
    res = scipy.optimize.minimize(cost, z0, method="SLSQP", bounds=bounds, constraints=[{"type": "ineq", "fun": budgets}],
                                  options={"maxiter": 500, "ftol": 1e-12})
    z = res.x if res.success and np.all(budgets(res.x) >= -1e-9 * eps) else z0
    return cost(z), schedule(z)[:FREE], float(np.exp(z[-1]))


def _on_budget(a: np.ndarray, u: np.ndarray, b: np.ndarray, start: int, eps: float) -> float:
    """Offset ``sum_t u_t (s b_t)^2`` of the shape b scaled by s to meet ``max_j sum_t a_tj / (s b_t) = eps`` (truncated sums)."""
    loss = float(np.max((a[start:] / b[start:, None]).sum(axis=0)))
    return float(np.sum(u * b * b)) * (loss / eps) ** 2


def _first_free(a: np.ndarray, u: np.ndarray, start: int, eps: float, g0: float, q_low: float, ceiling: float) -> float:
    """Least offset of the two-parameter shape: a free first noisy scale ``b(start)``, then ``g^k`` (k > start)."""
    k = np.arange(a.shape[0])

    def shape(z: np.ndarray) -> np.ndarray:
        b = np.where(k > start, np.exp(z[1]) ** (k - start), 0.0)
        b[start] = np.exp(z[0])
        return b

    res = scipy.optimize.minimize(lambda z: _on_budget(a, u, shape(z), start, eps), np.r_[0.0, np.log(g0)], method="L-BFGS-B",
                                  bounds=[(-20.0, 20.0), (np.log(q_low), np.log(ceiling))])
    return min(float(res.fun), _on_budget(a, u, shape(np.r_[0.0, np.log(g0)]), start, eps))


def _response_shaped(a: np.ndarray, u: np.ndarray, start: int, eps: float, q_low: float, ceiling: float) -> float:
    """Least offset of ``b_t = (max_j a_tj / u_t)^(1/3)`` for t < FREE (the per-step optimum of one vertex:
    ``d/db (u b^2 + lambda a / b) = 0``), then a geometric tail of ratio ``q in [q_low, ceiling]``."""
    k = np.arange(a.shape[0])
    head = np.cbrt(np.max(a[:FREE], axis=1) / u[:FREE])
    head[:start] = 0.0

    def shape(q: float) -> np.ndarray:
        return np.where(k < FREE, np.r_[head, np.zeros(k.size - FREE)], head[-1] * q ** np.maximum(k - (FREE - 1), 0))

    res = scipy.optimize.minimize_scalar(lambda q: _on_budget(a, u, shape(q), start, eps), bounds=(q_low, ceiling), method="bounded")
    return float(res.fun)


def _triangle_coefficients(norms, row: int, neighbouring, H: int) -> np.ndarray:
    """conv[t]: the triangle bound's weight on ``1 / b(t)``, t < H (the head of ``triangle_generic``, at m = 1)."""
    norms.extend(H)
    h = neighbouring.envelope(np.arange(H))
    lag = norms.lag[row, :H]
    if norms.dyn.released:
        inner = np.convolve(lag, h)[:H] - lag * h[0] + norms.first[row, :H] * h[0] + h
    else:
        inner = np.convolve(lag, h)[:H]
    return np.maximum(inner, 0.0)


def _tail_floor(norms, row: int, alpha: float) -> float:
    """The least tail ratio q the accountant's proven tail accepts: ``q > mu (T+2)/(T+1)``, ``mu = max(rho_bar, alpha)``."""
    rho = float(norms.radius()[row])
    rho_bar = min(0.5 * (rho + 1.0), max(rho * 1.02, rho + 1e-3))
    return max(rho_bar, alpha) * 1.002


def _general(b_head: np.ndarray, q: float, agents: int):
    """The GeneralSchedule ``b(k) = b_head[k]`` for k < len(b_head), then ``b_head[-1] q^(k - len + 1)``."""
    F = b_head.size

    def p(k: np.ndarray) -> np.ndarray:
        k = np.asarray(k, dtype=float)
        ki = np.minimum(k, F - 1).astype(int)
        with np.errstate(under="ignore"):
            return np.where(k < F, b_head[ki], b_head[-1] * q ** np.maximum(k - (F - 1), 0.0))

    return GeneralSchedule(np.ones(agents), p, ratio=1.0 / q, horizon=HORIZON)


def _priced(norms, row: int, neighbouring, b_head: np.ndarray, q: float) -> float:
    """The sound (triangle) loss of one agent class under the schedule (its proven tail included)."""
    return float(triangle_generic(norms, np.array([row]), _general(b_head, q, 1), neighbouring)[0])


def _output_row(name: str, d, neighbouring, ceiling: float, t0: float) -> str:
    """One line of the output-neighbouring table."""
    priv = gain_privacy(d.system, d.network, d.K, d.observer_gain)
    norms, idx = priv.norms, np.asarray(priv.idx)
    u = _step_weights(d, HORIZON)
    amp2 = (np.asarray(d.network.left_vector, float) * d.network.degrees) ** 2
    start = d.noise_start
    k = np.arange(HORIZON)
    totals = np.zeros(5)  # geo (design's g), family (best g), response-shaped, optimiser, the design's own
    worst = 0.0
    for row in np.unique(idx):
        agents = np.flatnonzero(idx == row)
        i = int(agents[0])
        conv = _triangle_coefficients(norms, int(row), neighbouring, HORIZON)
        q_low = _tail_floor(norms, int(row), neighbouring.alpha)

        def geometric(g: float) -> tuple[np.ndarray, float]:
            return np.where(np.arange(FREE) >= start, g ** np.arange(FREE), 0.0), g

        def offset_of(head: np.ndarray, q: float) -> float:
            # b -> (loss / eps_star) b meets eps_star with equality under the sound accountant
            scale = _priced(norms, int(row), neighbouring, head, q) / EPS_STAR
            if not np.isfinite(scale):
                return float("inf")  # outside the accountant's domain (its proven tail needs q above the dynamics' rate)
            b = np.where(k < FREE, np.r_[head, np.zeros(HORIZON - FREE)], head[-1] * q ** np.maximum(k - (FREE - 1), 0))
            return float(np.sum(u * (scale * b) ** 2))

        g_design = float(d.g[i])
        geo = offset_of(*geometric(g_design))
        own = float(np.sum(u * d.noise_scale(HORIZON)[:, i] ** 2))  # the design as it runs: c_i from the vertex bound
        lo = max(q_low, float(norms.radius()[row]) + 1e-6)
        with np.errstate(invalid="ignore"):  # points outside the accountant's domain cost inf
            fam = scipy.optimize.minimize_scalar(lambda g: offset_of(*geometric(g)), bounds=(lo, ceiling), method="bounded",
                                                 options={"xatol": 1e-5})
        family = min(geo, float(fam.fun))
        g_best = float(fam.x) if fam.fun < geo else g_design
        x0 = np.where(k >= start, g_best**k, 0.0)
        x0 *= neighbouring.m * float(np.sum(conv[start:] / x0[start:])) / EPS_STAR  # start on the budget
        _, head, q = _optimal(neighbouring.m * conv[:, None], u, start, 1.0, EPS_STAR, q_low, x0, max(g_best, q_low * 1.0001), ceiling)
        opt = offset_of(head, q)
        shaped_head = np.cbrt(neighbouring.m * conv[:FREE] / u[:FREE])  # the one-vertex per-step optimum (see _response_shaped)
        shaped_head[:start] = 0.0
        with np.errstate(invalid="ignore"):
            shp = scipy.optimize.minimize_scalar(lambda q: offset_of(shaped_head, q), bounds=(q_low, ceiling), method="bounded",
                                                 options={"xatol": 1e-5})
        shaped = float(shp.fun)
        opt = min(opt, family, shaped)
        w = amp2[agents].sum()
        totals += np.array([geo, family, shaped, opt, own]) * w
        worst = max(worst, geo / opt)
    return (f"{name:>28} {ceiling:>5.2f} {np.unique(idx).size:>7} {totals[0]:>11.4g} {totals[1]:>11.4g} {totals[3]:>11.4g} "
            f"{totals[0] / totals[3]:>8.4f} {totals[1] / totals[3]:>8.4f} {totals[2] / totals[3]:>8.4f} {worst:>11.4f} "
            f"{totals[4] / totals[3]:>8.4f} "
            f"{time.perf_counter() - t0:>6.1f}")


def _cases():
    ex = example1()
    yield "Example 1, Petersen", ex.A, ex.B, ex.C, ex.graph
    one = (np.eye(1), np.eye(1), np.eye(1))
    for name, G in (("path(10)", nx.path_graph(10)), ("ring(10)", nx.cycle_graph(10)), ("star(10)", nx.star_graph(9)),
                    ("Petersen", nx.petersen_graph())):
        yield f"first order, {name}", *one, G
    yield "double integrator, Petersen", np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[0.5], [1.0]]), np.eye(2), nx.petersen_graph()


def _initial_state_row(name: str, d, ceiling: float, t0: float) -> str:
    """One line of the initial-state table: the design's geometric schedule, two other shapes, the optimiser."""
    dyn, idx = initial_state_dynamics(d.system, d.network, d.K, d.observer_gain)
    u = _step_weights(d, HORIZON)
    amp2 = (np.asarray(d.network.left_vector, float) * d.network.degrees) ** 2
    start = d.noise_start
    totals = np.zeros(4)  # geometric (the design's), first scale free, response-shaped, optimiser
    worst = np.zeros(3)
    for row in np.unique(idx):
        agents = np.flatnonzero(idx == row)
        i = int(agents[0])
        a = _responses(dyn, int(row), HORIZON) * d.m
        b_geo = d.noise_scale(HORIZON)[:, i]
        q_low = max(float(dyn.radius[row]) + 1e-3, 1e-3)
        geo = float(np.sum(u * b_geo**2))
        opt, _, _ = _optimal(a, u, start, 1.0, EPS_STAR, q_low, b_geo, float(d.g[i]), ceiling)
        first = min(geo, _first_free(a, u, start, EPS_STAR, float(d.g[i]), q_low, ceiling))
        shaped = _response_shaped(a, u, start, EPS_STAR, q_low, ceiling)
        opt = min(opt, geo, first, shaped)
        totals += np.array([geo, first, shaped, opt]) * amp2[agents].sum()
        worst = np.maximum(worst, np.array([geo, first, shaped]) / opt)
    ratios = totals[:3] / totals[3]
    return (f"{name:>28} {ceiling:>5.2f} {np.unique(idx).size:>7} {totals[0]:>11.4g} {totals[3]:>11.4g} "
            + " ".join(f"{r:>8.4f} {w:>8.4f}" for r, w in zip(ratios, worst)) + f" {time.perf_counter() - t0:>6.1f}")


def _design(A, B, C, G, neighbouring: str):
    """The accuracy objective's design of one case (alpha only means something under output neighbouring)."""
    extra = {"alpha": ALPHA} if neighbouring == "output" else {}
    try:
        return dp.design_gains(A, B, C, G, EPS_STAR, m=1.0, neighbouring=neighbouring, c=None, objective="accuracy",
                               max_rate=CEILING, **extra), CEILING
    except dp.InfeasibleDesignError:
        return dp.design_gains(A, B, C, G, EPS_STAR, m=1.0, neighbouring=neighbouring, c=None, objective="accuracy",
                               max_rate=FALLBACK_CEILING, **extra), FALLBACK_CEILING


def main() -> None:
    print("initial-state neighbouring (the design's own exact accountant on both sides)")
    print(f"{'case':>28} {'ceil':>5} {'classes':>7} {'geo offset':>11} {'opt offset':>11} {'geo/opt':>8} {'worst':>8} "
          f"{'1st/opt':>8} {'worst':>8} {'shp/opt':>8} {'worst':>8} {'s':>6}")
    for name, A, B, C, G in _cases():
        t0 = time.perf_counter()
        try:
            d, ceiling = _design(A, B, C, G, "initial_state")
        except dp.DpdesignError as exc:
            print(f"{name:>28} no design: {str(exc)[:80]}")
            continue
        print(_initial_state_row(name, d, ceiling, t0))
    print(f"\noutput neighbouring (alpha = {ALPHA:g}; both sides priced by the triangle bound of general schedules)")
    print(f"{'case':>28} {'ceil':>5} {'classes':>7} {'geo offset':>11} {'family':>11} {'opt offset':>11} {'geo/opt':>8} {'fam/opt':>8} "
          f"{'shp/opt':>8} {'worst class':>11} {'own/opt':>8} {'s':>6}")
    for name, A, B, C, G in _cases():
        t0 = time.perf_counter()
        try:
            d, ceiling = _design(A, B, C, G, "output")
        except dp.DpdesignError as exc:
            print(f"{name:>28} no design: {str(exc)[:80]}")
            continue
        print(_output_row(name, d, Neighbouring(m=d.m, alpha=d.alpha), ceiling, t0))


if __name__ == "__main__":
    main()
