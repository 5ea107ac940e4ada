"""The accuracy schedule on scalar agents, against the argmin of its cost written in closed form.

For a scalar agent ``x(k+1) = a x(k) + b u(k)`` with the full-order observer, the difference dynamics
of an agent of degree d are ``f_d = a - l c - d b k`` and (f_d > 0, an all-positive response) both
sound bounds equal Corollary 5's eq. (20) at c = 1: ``eps_1(g) = m l g / ((g - f_d)(g - alpha))``.
The noise an agent broadcasts enters the agreement through ``G = b k``; its unit deviation is
``2 G^2 / (1 - a^2) / (1 - g^2)`` summed over time (|a| < 1), ``2 G^2 / (a^2 - g^2)`` as the limit
offset (a > 1), or ``2 G^2 sum_{s<T} a^(2(T-1-s)) g^(2s)`` at step T.  The schedule must minimise
``eps_1(g)^2 phi(g)`` per degree on ``[max(f_d, alpha) + G_MARGIN, min(max_rate, 1))`` and price
``c = eps_1(g) / eps_star``; the references below are a dense grid of those closed forms.
"""

from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.budget.offset_schedule import accuracy_schedule
from dpdesign.budget.decay import G_MARGIN
from dpdesign.core.linalg import ALMOST_ONE
from dpdesign.model.network.graph import as_network
from dpdesign.privacy import Neighbouring
from dpdesign.privacy.dynamics import gain_privacy

B, C, K, L, M, ALPHA, EPS = 1.0, 1.0, 0.1, 0.3, 1.0, 0.5, 2.0

# a warning here would reach the user of design_gains(objective="accuracy") (an overflow, an ignored solver option)
pytestmark = pytest.mark.filterwarnings("error")


def scalar_case(a, graph):
    system = dp.as_system(np.array([[a]]), np.array([[B]]), np.array([[C]]))
    network = as_network(graph)
    obs = SimpleNamespace(observer="full", L=np.array([[L]]), coordinates=None)
    return system, network, gain_privacy(system, network, np.array([[K]]), obs)


def eps1(g, f):
    return M * L * g / ((g - f) * (g - ALPHA))


def schedule(a, graph, **kw):
    system, network, priv = scalar_case(a, graph)
    kw.setdefault("bound", "triangle")
    return accuracy_schedule(priv, "full", EPS, Neighbouring(M, ALPHA), np.zeros(network.N), system=system, K=np.array([[K]]),
                             network=network, **kw)


def grid_argmin(cost, f, hi=ALMOST_ONE):
    x = np.linspace(max(f, ALPHA) + G_MARGIN, hi, 400_001)
    values = cost(x)
    return x[np.argmin(values)], float(np.min(values))


def assert_minimises(g, cost, f, hi=ALMOST_ONE):
    """g is the grid's argmin to the grid's resolution, and no grid point costs less than g (beyond the Brent tolerance)."""
    x_best, v_best = grid_argmin(cost, f, hi)
    assert float(cost(np.array([g]))[0]) <= v_best * (1 + 1e-9)
    assert abs(g - x_best) <= 1e-4


@pytest.mark.parametrize("a", [0.9, 0.6])
def test_energy_schedule_minimises_eq_20_squared_times_the_energy(a):
    f = a - L * C - 2 * B * K  # a cycle: every agent has degree 2
    g, c = schedule(a, nx.cycle_graph(5))
    assert np.all(g == g[0])
    phi = lambda x: 2 * (B * K) ** 2 / (1 - a * a) / (1 - x * x)
    assert_minimises(g[0], lambda x: eps1(x, f) ** 2 * phi(x), f)
    np.testing.assert_allclose(c, eps1(g, f) / EPS, rtol=1e-12)


def test_each_degree_class_takes_its_own_decay():
    """A path: degrees 1 and 2, two values of f_d, two minimisers; agents of one degree share theirs."""
    a = 0.9
    g, c = schedule(a, nx.path_graph(4))
    phi = lambda x: 2 * (B * K) ** 2 / (1 - a * a) / (1 - x * x)
    for agents, d in (([0, 3], 1), ([1, 2], 2)):
        f = a - L * C - d * B * K
        assert g[agents[0]] == g[agents[1]]
        assert_minimises(g[agents[0]], lambda x, f=f: eps1(x, f) ** 2 * phi(x), f)
        np.testing.assert_allclose(c[agents], eps1(g[agents], f) / EPS, rtol=1e-12)
    assert abs(g[0] - g[1]) > 1e-3


def test_offset_schedule_minimises_eq_20_squared_times_the_limit_offset():
    """a = 1.05: the agreement drifts; the measure is the mean-square offset of its limit, 2 G^2 / (a^2 - g^2)."""
    a = 1.05
    f = a - L * C - 2 * B * K
    g, c = schedule(a, nx.cycle_graph(5))
    assert_minimises(g[0], lambda x: eps1(x, f) ** 2 * 2 * (B * K) ** 2 / (a * a - x * x), f)
    np.testing.assert_allclose(c, eps1(g, f) / EPS, rtol=1e-12)


def test_horizon_schedule_minimises_the_deviation_at_that_step():
    a, T = 0.9, 10
    f = a - L * C - 2 * B * K
    g, _ = schedule(a, nx.cycle_graph(5), horizon=T)
    s = np.arange(T)
    msd = lambda x: 2 * (B * K) ** 2 * np.sum(a ** (2 * (T - 1 - s))[None] * np.asarray(x)[:, None] ** (2 * s)[None], axis=1)
    assert_minimises(g[0], lambda x: eps1(x, f) ** 2 * msd(x), f)


def test_rate_ceiling_binds_below_the_free_minimiser_and_is_refused_below_the_domain():
    a = 0.9
    f = a - L * C - 2 * B * K
    free, _ = schedule(a, nx.cycle_graph(5))
    assert free[0] > 0.6
    g, c = schedule(a, nx.cycle_graph(5), max_rate=0.6)  # the cost falls all the way up to the free minimiser
    np.testing.assert_allclose(g, 0.6, rtol=1e-12)
    np.testing.assert_allclose(c, eps1(0.6, f) / EPS, rtol=1e-12)
    with pytest.raises(dp.InfeasibleDesignError) as err:
        schedule(a, nx.cycle_graph(5), max_rate=0.45)
    assert str(err.value) == (f"max_rate: expected a rate ceiling at or above the gains' rate 0 and the accountant's lower limit "
                              f"{ALPHA + G_MARGIN:.6g}; found 0.45. Raise max_rate, or let the rate objective pick the fastest "
                              "schedule.")


def test_vertex_pricing_keeps_the_triangle_search_where_the_bounds_agree():
    """A positive scalar response: the vertex bound equals the triangle bound, so the vertex-priced schedule is the
    triangle-searched one, with the same amplitudes."""
    a = 0.9
    g_t, c_t = schedule(a, nx.cycle_graph(5))
    g_v, c_v = schedule(a, nx.cycle_graph(5), bound=None)
    np.testing.assert_allclose(g_v, g_t, rtol=1e-12)
    np.testing.assert_allclose(c_v, c_t, rtol=1e-9)


def test_schedule_refuses_mismatched_inputs_naming_them():
    system, network, priv = scalar_case(0.9, nx.cycle_graph(5))
    nb = Neighbouring(M, ALPHA)
    with pytest.raises(dp.DpdesignInputError) as err:
        accuracy_schedule(priv, "reduced", EPS, nb, np.zeros(5), system=system, K=np.array([[K]]), network=network)
    assert str(err.value) == ("coords: expected the reduced coordinates exactly when observer='reduced'; found "
                              "observer='reduced', coords None. Pass obs.coordinates of the observer gain.")
    with pytest.raises(dp.DpdesignInputError) as err:
        accuracy_schedule(priv, "full", EPS, nb, np.zeros(4), system=system, K=np.array([[K]]), network=network)
    assert str(err.value) == ("priv, floor: expected one entry per agent (N = 5); found 5 and 4. Build them from the same "
                              "network.")
