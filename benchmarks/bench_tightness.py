"""How far each sound bound sits above the worst adjacent pair, on random ``method="auto"`` designs.

For each design (``dpdesign.bench.random_case`` systems, eps* = 5, c = 10, m = 1,
alpha = 0.5, one output or two) and the agent with the largest claimed epsilon:

* ``triangle`` and ``vertex``: the two sound bounds (``dpdesign.privacy.BOUNDS``);
* ``best pair``: the largest loss of an adjacent pair found, each candidate pair's loss
  computed here by simulating the estimate difference (independent of the accountant):
  the vertex bound's own best sequence, extended greedily to a long horizon and improved
  by coordinate ascent over every step.

The gap of a bound is ``bound / best pair - 1`` (an upper estimate of its true gap).  The
noise amplitude each bound needs for the same eps* is proportional to its epsilon, so
``c_vertex / c_triangle = vertex / triangle``.  Times are per evaluation of one (degree,
g), on cached impulse norms.

Run: ``python benchmarks/bench_tightness.py [--designs 20] [--outputs 1|2]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import dpdesign
from dpdesign.bench import random_case
from dpdesign.privacy import Neighbouring, ExponentialSchedule, gain_privacy, tight_epsilon
from dpdesign.privacy.vertex import vertex_bound


def pair_losses(F: np.ndarray, G: np.ndarray, E: np.ndarray, released: bool, dy: np.ndarray, g: float, steps: int) -> np.ndarray:
    """Losses (c = 1) of pairs dy (P, K, q): x(k+1) = F x + G dy(k) + E dy(k+1), beta = [x; dy]."""
    P, K, q = dy.shape
    x = np.zeros((P, F.shape[0]))
    total = np.zeros(P)
    zero = np.zeros((P, q))
    for k in range(steps):
        d_k = dy[:, k] if k < K else zero
        total += g**-k * (np.abs(x).sum(1) + (np.abs(d_k).sum(1) if released else 0.0))
        d_next = dy[:, k + 1] if k + 1 < K else zero
        x = x @ F.T + d_k @ G.T + d_next @ E.T
    return total


def best_pair(F, G, E, released, g, alpha, outputs, signs, steps_in, steps_out) -> float:
    """Coordinate ascent over a vertex sequence of steps_in inputs, from the vertex bound's sequence."""
    q = G.shape[1]
    env = alpha ** np.arange(steps_in)
    dy = np.zeros((1, steps_in, q))
    dy[0, np.arange(len(outputs)), outputs] = signs * env[: len(outputs)]
    best = pair_losses(F, G, E, released, dy, g, steps_out)[0]
    for _ in range(2):
        improved = False
        for s in range(steps_in):
            trials = np.repeat(dy, 2 * q, axis=0)
            trials[:, s] = 0.0
            for c in range(2 * q):
                trials[c, s, c % q] = (1.0 if c < q else -1.0) * env[s]
            vals = pair_losses(F, G, E, released, trials, g, steps_out)
            k = int(np.argmax(vals))
            if vals[k] > best * (1 + 1e-12):
                best, dy, improved = float(vals[k]), trials[k : k + 1].copy(), True
        if not improved:
            break
    return float(best)


def one_design(seed: int, outputs: int) -> dict | None:
    rng = np.random.default_rng([11, seed])
    A, B, C, G = random_case(rng)
    if C.shape[0] != outputs:
        if A.shape[0] <= outputs:
            return None
        C = rng.standard_normal((outputs, A.shape[0]))
    try:
        d = dpdesign.design_gains(A, B, C, G, 5.0, c=10.0, m=1.0, alpha=0.5)
    except dpdesign.DpdesignError:
        return None
    priv = gain_privacy(d.system, d.network, d.K, d.observer_gain)
    relation = Neighbouring(1.0, 0.5)
    norms = priv.norms
    i = int(np.argmax(d.epsilon_i_tight))
    j, g = int(priv.idx[i]), float(d.g[i])
    sched = ExponentialSchedule(np.ones(1), np.array([g]))
    out = {"seed": seed, "n": A.shape[0], "g": g, "rho": float(norms.radius()[j])}
    for bound in ("triangle", "vertex"):
        tight_epsilon(norms, [j], sched, relation, bound=bound)  # warm the cached norms
        t0 = time.perf_counter()
        reps = 3
        for _ in range(reps):
            out[bound] = float(tight_epsilon(norms, [j], sched, relation, bound=bound)[0])
        out[bound + "_s"] = (time.perf_counter() - t0) / reps
    vb = vertex_bound(norms, j, g, relation)
    dyn = norms.dyn
    steps_in = min(200, max(3 * vb.J, 40))
    steps_out = min(20000, vb.H + steps_in + int(np.ceil(np.log(1e-9) / np.log(max(out["rho"], 1e-3) / g))))
    out["pair"] = best_pair(dyn.F[j], dyn.G[j], dyn.E[j], dyn.released, g, 0.5, vb.outputs, vb.signs, steps_in, steps_out)
    out["J"], out["exact"] = vb.J, vb.exact
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--designs", type=int, default=20)
    parser.add_argument("--outputs", type=int, default=1)
    args = parser.parse_args()
    rows, seed = [], 0
    while len(rows) < args.designs and seed < 10 * args.designs:
        row = one_design(seed, args.outputs)
        seed += 1
        if row is not None:
            rows.append(row)
            print(f"seed {row['seed']:3d}  n {row['n']}  g {row['g']:.4f}  rho {row['rho']:.4f}  pair {row['pair']:.5g}  "
                  f"vertex {row['vertex']:.5g}  triangle {row['triangle']:.5g}  J {row['J']}  exact {row['exact']}", flush=True)
    pair = np.array([r["pair"] for r in rows])
    print(f"\n{len(rows)} designs, {args.outputs} output(s): gap = bound / best pair - 1")
    print(f"{'bound':>9} {'median':>8} {'p90':>8} {'max':>8} {'ms/eval':>8} {'c / c_triangle':>15}")
    tri = np.array([r["triangle"] for r in rows])
    for bound in ("triangle", "vertex"):
        val = np.array([r[bound] for r in rows])
        gap = val / pair - 1.0
        ms = 1e3 * np.median([r[bound + "_s"] for r in rows])
        print(f"{bound:>9} {np.median(gap):8.2%} {np.quantile(gap, 0.9):8.2%} {np.max(gap):8.2%} {ms:8.2f} {np.median(val / tri):15.3f}")


if __name__ == "__main__":
    main()
