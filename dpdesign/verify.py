"""Verifier: confirms a Design by simulation and by exact losses of adjacent pairs.

It never re-derives the design.  Consensus comes from :func:`~dpdesign.simulate.simulate`;
privacy from the protocol's own observer update run twice on adjacent outputs with
the same broadcasts, whose loss ``sum_k ||beta(k)||_1 / b(k)`` is exact for that pair
(the sup of the Laplace log-likelihood ratio).  The statistical audit (threshold events
with Clopper-Pearson bounds, as in DP-Sniper and StatDP) can only find violations.

References
----------
Zong et al., Theorems ``consen1``, ``mscr1``, ``DP1``, ``DP2``; Bichsel et al., S&P 2021;
Ding et al., CCS 2018.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import stats

from .simulate import ProtocolMatrices, estimate, observer_step, protocol_matrices, simulate
from .linalg import spectral_radius
from .validation import as_rng

__all__ = ["ConsensusCheck", "PrivacyCheck", "VerificationReport", "verify", "verification_steps", "pair_loss", "worst_pair", "audit"]


@dataclass(frozen=True)
class ConsensusCheck:
    """Monte Carlo consensus evidence.

    ``ms_error[k]`` = mean over runs of ``sum_i ||x_i(k) - mean_j x_j(k)||^2``;
    ``empirical_rate`` is ``exp(slope / 2)`` of ``log ms_error`` fitted on the second half,
    with a bootstrap 95% interval over runs; ``as_share`` is the share of runs whose
    final consensus error is below ``tolerance`` (almost-sure evidence).
    """

    holds: bool
    ms_error: np.ndarray
    observer_error: np.ndarray
    empirical_rate: float
    rate_interval: tuple[float, float]
    theoretical_rate: float
    as_share: float
    tolerance: float


@dataclass(frozen=True)
class PrivacyCheck:
    """Exact pair losses against the claim, and the statistical audit's lower bound."""

    holds: bool
    claimed_epsilon: float
    paper_pair_loss: float
    worst_loss: float
    worst_agent: int
    worst_pair: np.ndarray = field(repr=False)
    audit_lower: float
    audit_step: int


@dataclass(frozen=True)
class VerificationReport:
    """Result of :func:`verify`; ``holds`` is consensus and privacy together."""

    holds: bool
    consensus: ConsensusCheck
    privacy: PrivacyCheck
    trials: int
    steps: int
    simulation: object = field(repr=False, default=None)
    audit_samples: tuple = field(repr=False, default=())

    def report(self) -> str:
        c, p = self.consensus, self.privacy
        lo, hi = c.rate_interval
        lines = [
            f"verification over {self.trials} runs x {self.steps} steps: {'HOLDS' if self.holds else 'FAILS'}",
            f"  consensus: {'holds' if c.holds else 'FAILS'}; empirical ms rate {c.empirical_rate:.4f} "
            f"(95% CI {lo:.4f}..{hi:.4f}) vs Theorem mscr1 {c.theoretical_rate:.4f}; "
            f"{100 * c.as_share:.1f}% of runs below {c.tolerance:g} at the end",
            f"  privacy:   {'holds' if p.holds else 'VIOLATED'}; claimed epsilon {p.claimed_epsilon:.5g}; "
            f"paper's pair (y1' = y1 + m alpha^k) loses {p.paper_pair_loss:.5g}; "
            f"worst pair found loses {p.worst_loss:.5g} (agent {p.worst_agent}); audit lower bound {p.audit_lower:.4g} at k = {p.audit_step}",
        ]
        if not p.holds:
            lines.append(f"  violating pair (agent {p.worst_agent}), dy(k) for the first steps: {np.round(p.worst_pair[:6], 5).tolist()}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        def clean(obj):
            if isinstance(obj, np.ndarray):
                return obj.tolist()
            if isinstance(obj, dict):
                return {k: clean(v) for k, v in obj.items()}
            if isinstance(obj, (tuple, list)):
                return [clean(v) for v in obj]
            if isinstance(obj, (np.floating, np.integer, np.bool_)):
                return obj.item()
            return obj

        return {"holds": self.holds, "trials": self.trials, "steps": self.steps,
                "consensus": clean(asdict(self.consensus)), "privacy": clean(asdict(self.privacy))}

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    def save_figures(self, folder: str) -> list[str]:
        """Write the paper's figures (observation and consensus errors, histograms, rate fit) as PNG."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from . import plots

        os.makedirs(folder, exist_ok=True)
        paths = []
        for name, draw in (("observation_errors", lambda ax: plots.plot_observer_errors(self, ax=ax)),
                           ("consensus_errors", lambda ax: plots.plot_consensus_errors(self, ax=ax)),
                           ("rate_fit", lambda ax: plots.plot_rate_fit(self, ax=ax)),
                           ("theta_histograms", lambda ax: plots.plot_histograms(self, ax=ax))):
            fig, ax = plt.subplots(figsize=(5, 3.2))
            draw(ax)
            fig.tight_layout()
            path = os.path.join(folder, f"{name}.png")
            fig.savefig(path, dpi=110)
            plt.close(fig)
            paths.append(path)
        return paths


# --------------------------------------------------------------------------- exact pair losses


def _pair_losses(design, P: ProtocolMatrices, agent: int, dy: np.ndarray, horizon: int) -> np.ndarray:
    """Exact losses of a batch of adjacent pairs for one agent, by running its observer.

    ``dy`` is (R, H, q): output differences for the first H steps (zero afterwards).
    Both copies of the agent see the same broadcasts of the neighbours, which cancel
    exactly, as the definition requires, so the loss is
    ``sum_k ||xhat_y(k) - xhat_y'(k)||_1 / b(k)``.  The observer is affine, so that
    difference does not depend on y or on the neighbours: it is the estimate of one
    copy run on the output dy with silent neighbours (the copy under y = 0 stays at 0).
    Subtracting two trajectories driven by a random y would leave a 1e-16 rounding
    residue that ``1 / b(k) = g^-k / c`` blows up over long horizons (1e60 was seen at
    k = 5000).
    """
    R, H, q = dy.shape
    d = design.network.degrees[agent]
    c, g = design.c[agent], design.g[agent]
    x1 = np.zeros((R, P.p))
    zero = np.zeros((R, q))
    loss = np.zeros(R)
    for k in range(horizon):
        dk = dy[:, k] if k < H else zero
        dk1 = dy[:, k + 1] if k + 1 < H else zero
        beta = estimate(P, x1, dk)
        loss += np.sum(np.abs(beta), axis=1) / (c * g**k)
        x1 = observer_step(P, x1, dk, dk1, (-d * beta) @ P.K.T)
    return loss


def _horizon(design, agent: int) -> int:
    """Steps after which the remaining terms are below 1e-12 of the first (b decays like g^k).

    Capped at 5000 steps and where g^k leaves the normal float range; a truncated loss is
    a lower bound of the exact loss, so the check against the claim stays valid.
    """
    P = protocol_matrices(design)
    g = design.g[agent]
    rho = max(spectral_radius(_difference_matrix(design, P, agent)), design.alpha)
    ratio = max(rho / g, 1e-3)
    wanted = np.ceil(np.log(1e-12) / np.log(ratio)) if ratio < 1 else 5000
    # b(k) = c g^k must stay a normal float: past g^k ~ 1e-300 the terms are 0/0.
    representable = np.floor(690.0 / -np.log(g))
    return int(min(5000, representable, max(60, wanted)))


def _difference_matrix(design, P: ProtocolMatrices, agent: int) -> np.ndarray:
    d = design.network.degrees[agent]
    if not P.reduced:
        return P.A - P.L @ P.C - d * P.B @ P.K
    p = P.p
    A11, A21, B1, B2 = P.A[:p, :p], P.A[p:, :p], P.B[:p], P.B[p:]
    return A11 - P.L @ A21 - d * (B1 - P.L @ B2) @ P.K[:, :p]


def pair_loss(design, agent: int, dy: np.ndarray) -> float:
    """Exact privacy loss of one adjacent pair: agent ``agent``'s outputs differ by ``dy`` (H, q)."""
    P = protocol_matrices(design)
    dy = np.asarray(dy, float)
    return float(_pair_losses(design, P, agent, dy[None], max(_horizon(design, agent), dy.shape[0] + 1))[0])


def worst_pair(design, agent: int, *, rng=None, candidates: int = 256, sweeps: int = 2) -> tuple[float, np.ndarray]:
    """Adversarial search over vertices of the l1 balls ``||dy(k)||_1 <= m alpha^k``.

    The loss is convex in dy, so its maximum over the product of l1 balls is at a
    vertex ``dy(k) = +-m alpha^k e_j``.  Random vertices, then coordinate ascent over the
    steps (2q choices per step).  Returns the best loss found and its dy (H, q).
    """
    gen = as_rng(rng)
    P = protocol_matrices(design)
    q = P.C.shape[0]
    H = int(min(60, max(10, np.ceil(np.log(1e-12) / np.log(design.alpha / design.g[agent])))))
    horizon = max(_horizon(design, agent), H + 1)
    env = design.m * design.alpha ** np.arange(H)
    options = np.concatenate([np.eye(q), -np.eye(q)])  # (2q, q)
    choice = gen.integers(0, 2 * q, size=(candidates, H))
    choice[0] = 0  # the paper's pair: +m alpha^k on the first output
    for j in range(min(2 * q, candidates - 1)):
        choice[1 + j] = j
    dy = options[choice] * env[None, :, None]
    losses = _pair_losses(design, P, agent, dy, horizon)
    best = int(np.argmax(losses))
    best_choice, best_loss = choice[best].copy(), float(losses[best])
    for _ in range(sweeps):
        for k in range(H):
            trial = np.repeat(best_choice[None], 2 * q, axis=0)
            trial[:, k] = np.arange(2 * q)
            vals = _pair_losses(design, P, agent, options[trial] * env[None, :, None], horizon)
            j = int(np.argmax(vals))
            if vals[j] > best_loss:
                best_loss, best_choice = float(vals[j]), trial[j]
    return best_loss, options[best_choice] * env[:, None]


# --------------------------------------------------------------------------- statistical audit


def _clopper_pearson(k: np.ndarray, n: int, conf: float) -> tuple[np.ndarray, np.ndarray]:
    a = 1 - conf
    lo = np.where(k > 0, stats.beta.ppf(a, k, n - k + 1), 0.0)
    hi = np.where(k < n, stats.beta.ppf(1 - a, k + 1, n - k), 1.0)
    return lo, hi


def audit(design, *, agent: int = 0, trials: int = 2000, step: int | None = None, rng=None, confidence: float = 0.95) -> tuple[float, int, tuple]:
    """Lower confidence bound on epsilon from broadcast samples of ``theta_agent^a(step)``.

    The mechanism runs on an exogenous output trajectory y and on y' with agent's
    first output shifted by ``m alpha^k``.  Half the samples choose a threshold event,
    the other half bound ``log P_y(E) - log P_y'(E)`` with Clopper-Pearson intervals
    (confidence split between the two), both directions tried.
    """
    gen = as_rng(rng)
    N, q = design.network.N, design.system.q
    steps = 8 if step is None else step + 1
    k_star = min(2, steps - 1) if step is None else step
    base = gen.standard_normal((steps + 1, N, q))
    shift = np.zeros((steps + 1, N, q))
    shift[:, agent, 0] = design.m * design.alpha ** np.arange(steps + 1)
    s1 = simulate(design, steps=steps, trials=trials, rng=gen, outputs=base)
    s2 = simulate(design, steps=steps, trials=trials, rng=gen, outputs=base + shift)
    a, b = s1.theta[k_star, agent, :, 0], s2.theta[k_star, agent, :, 0]
    half = trials // 2
    per = (1 - confidence) / 2
    best, best_t, best_sign = -np.inf, 0.0, 1.0
    for sign in (1.0, -1.0):
        for thr in np.quantile(np.r_[a[:half], b[:half]], np.linspace(0.02, 0.98, 49)):
            k1, k2 = np.sum(sign * a[:half] > sign * thr), np.sum(sign * b[:half] > sign * thr)
            for x1, x2 in ((k1, k2), (k2, k1)):
                val = np.log((x1 + 1) / (x2 + 1))
                if val > best:
                    best, best_t, best_sign = val, thr, sign
    lower = 0.0
    for x, y in ((a[half:], b[half:]), (b[half:], a[half:])):
        n = x.size
        k1 = np.sum(best_sign * x > best_sign * best_t)
        k2 = np.sum(best_sign * y > best_sign * best_t)
        p1_lo, _ = _clopper_pearson(np.array(k1), n, 1 - per)
        _, p2_hi = _clopper_pearson(np.array(k2), n, 1 - per)
        if p1_lo > 0:
            lower = max(lower, float(np.log(p1_lo / p2_hi)))
    return lower, k_star, (a, b)


# --------------------------------------------------------------------------- verify


def _fit_rate(trials_err: np.ndarray, rng: np.random.Generator) -> tuple[float, tuple[float, float]]:
    """Log-linear fit of the mean-square error over the second half of its decay.

    The window ends where the mean-square error is smallest: with an unstable A the
    agreement value grows like rho(A)^k and the disagreement, a difference of large
    numbers, hits a rounding floor that then grows with it (seen: 1e-20 at k = 60 on
    Example 1, rising at 1.2 per step after it), which is not the protocol's rate.
    """
    ms_all = np.mean(trials_err, axis=1)
    end = int(np.argmin(np.where(np.isfinite(ms_all), ms_all, np.inf)))
    if end < 20:
        end = trials_err.shape[0] - 1
    k = np.arange(end // 2, end + 1)

    def rate(sample: np.ndarray) -> float:
        ms = np.mean(sample[k], axis=1)
        return float(np.exp(np.polyfit(k, np.log(np.maximum(ms, 1e-300)), 1)[0] / 2))

    est = rate(trials_err)
    boots = [rate(trials_err[:, rng.integers(0, trials_err.shape[1], trials_err.shape[1])]) for _ in range(200)]
    return est, (float(np.quantile(boots, 0.025)), float(np.quantile(boots, 0.975)))


def verification_steps(rate: float) -> int:
    """Default Monte Carlo horizon: long enough for rate^k to fall by 1e-8 (60 to 5000 steps).

    A slow design (rate 0.95) is still in its transient after 60 steps, and the
    almost-sure test (final error below 1e-3 of the initial) would fail for that reason.
    """
    return int(min(5000, max(60, np.ceil(np.log(1e-8) / np.log(min(max(rate, 1e-3), 1 - 1e-9))))))


def verify(design, *, trials: int = 500, steps: int | None = None, rng=None, tolerance: float | None = None,
           search_agents: int = 2, audit_trials: int | None = None, progress: bool | None = None) -> VerificationReport:
    """Check a Design: consensus by Monte Carlo, privacy by exact pair losses and an audit.

    Parameters
    ----------
    trials, steps : Monte Carlo size; steps None picks :func:`verification_steps` of the design's rate.
    rng : None, int or Generator; everything is reproducible from it.
    tolerance : almost-sure threshold on the final consensus error (default: 1e-3 of the initial).
    search_agents : agents searched for a worst pair (largest claimed epsilon_i first, plus agent 0).
    progress : tqdm bar; default on only when stderr is a terminal.
    """
    gen = as_rng(rng)
    if progress is None:
        progress = sys.stderr.isatty()
    if steps is None:
        steps = verification_steps(design.rate)
    sim = simulate(design, steps=steps, trials=trials, rng=gen, record="stats", progress=progress)
    est, interval = _fit_rate(sim.consensus_trials, gen)
    tol = 1e-3 * float(sim.consensus_ms[0]) if tolerance is None else tolerance
    share = float(np.mean(sim.consensus_final < tol))
    finite = bool(np.all(np.isfinite(sim.consensus_ms)))
    cons = ConsensusCheck(finite and sim.consensus_ms[-1] < sim.consensus_ms[0] and est < 1 and share > 0.95,
                          sim.consensus_ms, sim.observer_ms, est, interval, design.rate, share, tol)
    P = protocol_matrices(design)
    q = P.C.shape[0]
    H = 60
    paper_dy = np.zeros((H, q))
    paper_dy[:, 0] = design.m * design.alpha ** np.arange(H)
    paper_loss = pair_loss(design, 0, paper_dy)
    order = list(dict.fromkeys([int(np.argmax(design.epsilon_i)), 0]))[: max(1, search_agents)]
    holds = paper_loss <= design.epsilon_i[0] * (1 + 1e-9)
    found = []  # (loss - claim, loss, agent, dy): the pair closest to (or furthest past) its agent's claim
    for agent in order:
        loss, dy = worst_pair(design, agent, rng=gen)
        holds = holds and loss <= design.epsilon_i[agent] * (1 + 1e-9)
        found.append((loss - design.epsilon_i[agent], loss, agent, dy))
    _, worst, worst_agent, worst_dy = max(found, key=lambda f: f[0])
    lower, k_star, samples = audit(design, trials=audit_trials or max(trials, 1000), rng=gen)
    holds = bool(holds and lower <= design.epsilon)
    priv = PrivacyCheck(holds, design.epsilon, paper_loss, float(worst), worst_agent, worst_dy, lower, k_star)
    return VerificationReport(bool(cons.holds and priv.holds), cons, priv, trials, steps, sim, samples)
