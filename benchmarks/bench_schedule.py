"""How far the accuracy objective's geometric schedule is from the best schedule of any shape (initial-state neighbouring).

Per case: ``design_gains(..., neighbouring="initial_state", objective="accuracy", max_rate=CEILING)`` picks
gains and a schedule ``b_i(k) = c_i g_i^k`` (no noise before the first moved broadcast).  For the same
gains, eps_star and rate ceiling, a generic optimiser (scipy SLSQP) then chooses the first 30 scales
``b(k)`` freely and a geometric tail ``b(29) q^(k - 29)`` with ``q <= CEILING``, per agent class, to
minimise the same agreement offset ``sum_k u(k) b(k)^2`` under the same exact initial-state budget
``m max_j sum_k ||S Phi^k J e_j||_1 / b(k) <= eps_star``.  The column ``geo/opt`` is the geometric
schedule's offset over the optimiser's (1 = the geometric family is optimal; the goal is <= 1.05), ``worst
class`` the same ratio for the agent class where the two differ most.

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
from dpdesign.privacy.initial_state import initial_state_dynamics

#: Free steps of the generic schedule, the horizon of the sums, the rate ceiling shared by both.
FREE, HORIZON, CEILING, EPS_STAR = 30, 1500, 0.95, 1.0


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


def _optimal(a: np.ndarray, u: np.ndarray, start: int, m: float, eps: float, q_low: float, x0: np.ndarray, q0: float) -> float:
    """Least ``sum_t u_t b_t^2`` over free b(start..FREE-1) and a geometric tail of ratio q in [q_low, CEILING]."""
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
    bounds = [(None, None)] * (FREE - start) + [(np.log(q_low), np.log(CEILING))]
    res = scipy.optimize.minimize(cost, z0, method="SLSQP", bounds=bounds, constraints=[{"type": "ineq", "fun": budgets}],
                                  options={"maxiter": 500, "ftol": 1e-12})
    z = res.x if res.success and np.all(budgets(res.x) >= -1e-9 * eps) else z0
    return cost(z)


def _cases():
    ex = example1()
    yield "Example 1, Petersen", ex.A, ex.B, ex.C, ex.graph
    one = (np.eye(1), np.eye(1), np.eye(1))
    for name, G in (("path(10)", nx.path_graph(10)), ("ring(10)", nx.cycle_graph(10)), ("star(10)", nx.star_graph(9)),
                    ("Petersen", nx.petersen_graph())):
        yield f"first order, {name}", *one, G
    yield "double integrator, Petersen", np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[0.5], [1.0]]), np.eye(2), nx.petersen_graph()


def main() -> None:
    print(f"{'case':>28} {'classes':>7} {'geo offset':>11} {'opt offset':>11} {'geo/opt':>8} {'worst class':>11} {'s':>6}")
    for name, A, B, C, G in _cases():
        t0 = time.perf_counter()
        try:
            d = dp.design_gains(A, B, C, G, EPS_STAR, m=1.0, neighbouring="initial_state", c=None, objective="accuracy",
                                max_rate=CEILING)
        except dp.DpdesignError as exc:
            print(f"{name:>28} no design: {str(exc)[:80]}")
            continue
        dyn, idx = initial_state_dynamics(d.system, d.network, d.K, d.observer_gain)
        u = _step_weights(d, HORIZON)
        amp2 = (np.asarray(d.network.left_vector, float) * d.network.degrees) ** 2
        start = d.noise_start
        geo_total = opt_total = 0.0
        worst = 0.0
        for row in np.unique(idx):
            agents = np.flatnonzero(idx == row)
            i = int(agents[0])
            a = _responses(dyn, int(row), HORIZON)
            b_geo = d.noise_scale(HORIZON)[:, i]
            geo = float(np.sum(u * b_geo**2))
            opt = _optimal(a, u, start, d.m, EPS_STAR, max(float(dyn.radius[row]) + 1e-3, 1e-3), b_geo, float(d.g[i]))
            geo_total += geo * amp2[agents].sum()
            opt_total += min(opt, geo) * amp2[agents].sum()
            worst = max(worst, geo / min(opt, geo))
        print(f"{name:>28} {np.unique(idx).size:>7} {geo_total:>11.4g} {opt_total:>11.4g} {geo_total / opt_total:>8.4f} "
              f"{worst:>11.4f} {time.perf_counter() - t0:>6.1f}")


if __name__ == "__main__":
    main()
