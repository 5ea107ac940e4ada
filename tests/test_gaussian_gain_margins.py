"""The strict margin of the bounded-real Riccati equation, against real pairs where the smallest one is not enough.

With large ``||As||`` and ``||Bs||`` (a plant whose eigenvalues are small but whose matrices are
not: strongly non-normal), the Riccati solution with ``Cs'Cs + 1e-7 I`` satisfies the matrix
inequality only to about ``-1e-8``, below the check's rounding margin (which grows with
``||As||^2 ||P|| ||Bs||^2``), so every certificate near the peak gain failed and the bound fell
back on a gamma 16 times the peak: 820 against a worst pair of 122.7 at r = 0.998.  A larger
strict margin (each candidate verified as before) restores a certificate near the peak.  The
tests compare the bound with pairs found from the difference equations alone (every periodic
vertex pattern, and the best-response ascent): never below them, and close to them.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import dpdesign.privacy.gaussian_gain as gaussian_gain
from dpdesign.analysis.pairs.gaussian_ascent import ascend_along
from dpdesign.privacy.dynamics import DifferenceDynamics
from dpdesign.privacy.gaussian_gain import gain_bound, l2_certificate, scaled_system

#: One degree of a c-free design of the benchmark class (full observer, two outputs), rounded to 6 digits.
F_WIDE = np.array([[0.89998, 1.291639, -1.420824], [0.480059, 0.907736, -0.918748], [0.953257, 1.554428, -1.672628]])
G_WIDE = np.array([[-2.474655, 1.517557], [-0.598771, 0.288909], [-2.027495, 1.235044]])
G_DECAY, ALPHA = 0.501, 0.5


def _dense_peak(As, Bs, Cs, Ds) -> float:
    """The largest singular value of the transfer matrix on 20,001 frequencies (a lower bound on the l2 gain)."""
    n = As.shape[0]
    z = np.exp(1j * np.linspace(0.0, np.pi, 20_001))[:, None, None]
    T = Cs[None] @ np.linalg.solve(z * np.eye(n)[None] - As[None], np.broadcast_to(Bs, (z.shape[0],) + Bs.shape).astype(complex))
    return float(np.max(np.linalg.svd(T + Ds[None], compute_uv=False)))


def _periodic_mu(F, G, g: float, alpha: float, period: int) -> float:
    """The largest mu (m = c = 1, E = 0, nothing released) of every vertex pattern of one period, to r^K < 1e-6.

    ``x(k+1) = F x(k) + G dy(k)``, ``dy(k) = alpha^k v(k)``, ``mu^2 = sum_k ||x(k)||^2 g^-2k``, in the scaled
    state ``g^-k x(k)``; every pattern at once.
    """
    n, q = G.shape
    r = alpha / g
    K = int(np.ceil(np.log(1e-6) / np.log(r)))
    units = np.concatenate([np.eye(q), -np.eye(q)])
    pats = np.array([units[list(c)] for c in itertools.product(range(2 * q), repeat=period)])
    x = np.zeros((pats.shape[0], n))
    total = np.zeros(pats.shape[0])
    for k in range(K):
        total += np.einsum("pi,pi->p", x, x)
        x = (x @ F.T + (pats[:, k % period] * r**k) @ G.T) / g
    return float(np.sqrt(np.max(total)))


def _best_pair(F, G, g: float, alpha: float, rng) -> float:
    periodic = max(_periodic_mu(F, G, g, alpha, p) for p in range(1, 5))
    dyn = DifferenceDynamics(F[None], G[None], np.zeros_like(G)[None], released=False)
    return max(periodic, ascend_along(dyn, [0], g, alpha, rng=rng))


def test_a_certificate_near_the_peak_gain_passes_where_the_least_strict_margin_fails(monkeypatch):
    system = scaled_system(F_WIDE, G_WIDE, np.zeros_like(G_WIDE), G_DECAY, False)
    peak = _dense_peak(*system)
    assert min(cert.gamma for cert in l2_certificate(*system)) <= 1.001 * peak
    monkeypatch.setattr(gaussian_gain, "_EPS_RICCATI", gaussian_gain._EPS_RICCATI[:1])
    assert min(cert.gamma for cert in l2_certificate(*system)) > 2.0 * peak  # what the least margin alone gave


def test_the_bound_meets_the_worst_pair_of_a_wide_plant_at_slow_fade(rng):
    pair = _best_pair(F_WIDE, G_WIDE, G_DECAY, ALPHA, rng)
    bound = gain_bound(F_WIDE, G_WIDE, np.zeros_like(G_WIDE), False, G_DECAY, ALPHA).value
    assert pair <= bound * (1 + 1e-9)
    assert pair >= 0.98 * bound


@pytest.mark.parametrize("seed", [41, 42, 43])
def test_non_normal_plants_keep_the_bound_above_every_pair_and_near_the_best(seed):
    """Small eigenvalues, large entries (similarities of condition 46 to 25,000: the check's margin is large)."""
    rng = np.random.default_rng(seed)
    S = rng.standard_normal((3, 3)) @ np.diag([1.0, 5.0, 30.0])
    F = S @ np.diag(rng.uniform(-0.4, 0.4, 3)) @ np.linalg.inv(S)
    G = rng.standard_normal((3, 2)) * 2.0
    g, alpha = 0.501, 0.5
    pair = _best_pair(F, G, g, alpha, rng)
    bound = gain_bound(F, G, np.zeros_like(G), False, g, alpha).value
    assert pair <= bound * (1 + 1e-9)
    assert pair >= 0.97 * bound
