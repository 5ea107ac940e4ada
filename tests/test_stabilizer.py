"""noisy_stabilizer: Corollary 2 (noisy observer-based stabilisation, full order) and its reduced-order twin.

References: eigenvalues of matrices the test builds itself, python-control's dlqr, a scalar
closed form derived by hand, and Monte Carlo of the stabiliser's own simulator.
"""

import control
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.examples import example2

A = np.array([[1.2, 0.0], [0.0, 0.5]])
B = np.eye(2)
C = np.array([[1.0, 0.0]])
T2 = example2().T  # [[1, 1], [1, 0]]: C T^-1 = [0 1]


def _rho(M):
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def test_full_order_radii_rate_and_default_gains():
    s = dp.noisy_stabilizer(A, B, C, c=1.0, g=0.9)
    K_lqr, _, _ = control.dlqr(A, B, np.eye(2), np.eye(2))
    assert np.allclose(s.K, K_lqr, atol=1e-8)
    assert s.controller_radius == pytest.approx(_rho(A - B @ s.K), abs=1e-12)
    assert s.observer_radius == pytest.approx(_rho(A - s.L @ C), abs=1e-12)
    assert s.rate == pytest.approx(max(_rho(A - B @ s.K), _rho(A - s.L @ C), 0.9), abs=1e-12)
    assert all(cond.holds for cond in s.conditions) and len(s.conditions) == 3
    assert "rate" in s.report()


def test_reduced_order_radii_in_the_users_coordinates():
    K = np.array([[0.8, 0.3], [0.0, 0.2]])
    s = dp.noisy_stabilizer(A, B, C, c=0.5, g=0.95, observer="reduced", K=K, L=[[0.03]], T=T2)
    Tinv = np.linalg.inv(T2)
    Abar, Bbar = T2 @ A @ Tinv, T2 @ B
    assert s.controller_radius == pytest.approx(_rho(Abar - Bbar @ K), abs=1e-12)
    assert s.observer_radius == pytest.approx(abs(Abar[0, 0] - 0.03 * Abar[1, 0]), abs=1e-12)
    assert s.rate == pytest.approx(0.95)
    # designed gains in dpdesign's own coordinates
    d = dp.noisy_stabilizer(A, B, C, c=0.5, g=0.6, observer="reduced")
    Ab = d.T @ A @ np.linalg.inv(d.T)
    assert d.controller_radius == pytest.approx(_rho(Ab - d.T @ B @ d.K), abs=1e-12) and d.controller_radius < 1
    assert d.rate == pytest.approx(max(d.controller_radius, d.observer_radius, 0.6))


def test_scalar_mean_square_closed_form():
    """n = 1: x+ = (a - k) x + k e - k eta, e+ = (a - l) e.  With x(0) = 0 also e(0) = 0, so
    E x(k)^2 = 2 c^2 k^2 sum_{t<k} (a - k)^(2(k-1-t)) g^2t = 2 c^2 k^2 (M^2k - g^2k) / (M^2 - g^2), M = a - k."""
    a, kk, ell, c, g = 1.5, 0.9, 1.2, 0.7, 0.8
    s = dp.noisy_stabilizer([[a]], [[1.0]], [[1.0]], c=c, g=g, K=[[kk]], L=[[ell]])
    M = a - kk
    k = np.arange(31)
    assert np.allclose(s.noise_ms(30), 2 * c**2 * kk**2 * (M ** (2 * k) - g ** (2 * k)) / (M**2 - g**2), rtol=1e-12)
    # the noiseless part from x0 = 1: z = (M^k) + coupling through e; check k = 1 by hand: x(1) = M + k * 1
    assert s.mean_square(1, x0=[1.0])[1] == pytest.approx((M + kk) ** 2 + 2 * c**2 * kk**2, rel=1e-12)


@pytest.mark.parametrize("observer", ["full", "reduced"])
def test_mean_square_and_almost_sure_stabilisation_by_simulation(observer):
    kw = dict(observer="reduced", T=T2, K=[[0.8, 0.3], [0.0, 0.2]], L=[[0.03]]) if observer == "reduced" else {}
    s = dp.noisy_stabilizer(A, B, C, c=1.0, g=0.9, **kw)
    x0 = [1.0, -1.0]
    run = s.simulate(steps=300, trials=3000, rng=7, x0=x0)
    exact = s.mean_square(300, x0=x0)
    for k in (5, 20, 60):
        v = np.sum(run.x[k] ** 2, axis=1)
        assert abs(v.mean() - exact[k]) <= 4 * v.std(ddof=1) / np.sqrt(v.size), (k, exact[k], v.mean())
    # mean square: the exact trajectory falls at the certified rate
    assert exact[300] < 1e3 * s.rate ** (2 * 300) * 300**2
    # almost surely: every run goes to zero, and the running maximum over trials falls
    norms = np.linalg.norm(run.x, axis=2)
    assert np.max(norms[-1]) < 1e-8
    tail_sup = np.maximum.accumulate(np.max(norms, axis=1)[::-1])[::-1]
    assert tail_sup[100] < 1e-3 * tail_sup[0]


def test_bad_input():
    with pytest.raises(dp.DpdesignInputError, match="g"):
        dp.noisy_stabilizer(A, B, C, c=1.0, g=1.0)
    with pytest.raises(dp.DpdesignInputError, match="c"):
        dp.noisy_stabilizer(A, B, C, c=0.0, g=0.5)
    with pytest.raises(dp.DpdesignInputError, match="observer"):
        dp.noisy_stabilizer(A, B, C, c=1.0, g=0.5, observer="half")
    with pytest.raises(dp.DpdesignInputError, match="T"):
        dp.noisy_stabilizer(A, B, C, c=1.0, g=0.5, T=T2)
    with pytest.raises(dp.DpdesignInputError, match="T"):
        dp.noisy_stabilizer(A, B, C, c=1.0, g=0.5, observer="reduced", L=[[0.03]])
    with pytest.raises(dp.InfeasibleDesignError, match="K"):
        dp.noisy_stabilizer(A, B, C, c=1.0, g=0.5, K=np.zeros((2, 2)))
    with pytest.raises(dp.DpdesignInputError, match="K"):
        dp.noisy_stabilizer(A, B, C, c=1.0, g=0.5, K=np.zeros((3, 2)))
    s = dp.noisy_stabilizer(A, B, C, c=1.0, g=0.5)
    for bad in (0, -3, 1.5, True):
        with pytest.raises(dp.DpdesignInputError, match="steps"):
            s.noise_ms(bad)
    with pytest.raises(dp.DpdesignInputError, match="trials"):
        s.simulate(steps=5, trials=0)
    with pytest.raises(dp.DpdesignInputError, match="x0"):
        s.mean_square(5, x0=[1.0, 2.0, 3.0])
