"""The switching rates against brute-force products and the closed-form rates of their Stein certificates.

A Stein solution of ``(F/r)' P (F/r) - P = -I`` gives ``F' P F = r^2 (P - I) < r^2 P``, so its
re-checked rate is at most r; the switched Stein equation ``P = I + sum_d F_d' P F_d / r^2`` (solvable
for ``r^2 > rho(sum_d F_d' (x) F_d')``) gives the same for every F_d at once.  The certified rate can
only be lower than the best of these, and never below the joint spectral radius' lower bound.
Products and their radii are enumerated here with itertools, independently of the module.
"""

import dataclasses
import functools
import itertools
from types import SimpleNamespace

import numpy as np
import pytest

import dpdesign as dp
from dpdesign.privacy import Neighbouring, full_order_dynamics, switching_bound, switching_epsilon
from dpdesign.privacy import switching as switching_module
from dpdesign.privacy.switching import class_epsilon
from dpdesign.privacy.switching_rates import _c2, degree_products, degree_sequences, product_rates, switching_privacy

# a non-normal plant: ||A - LC||_2 is about twice its spectral radius, so P = I certifies little
A = np.array([[0.5, 2.0, 0.0], [0.0, 0.4, 1.5], [0.1, 0.0, 0.45]])
B = np.array([[0.0], [0.3], [1.0]])
C = np.array([[1.0, 0.0, 0.0]])
OBS = SimpleNamespace(observer="full", L=np.zeros((3, 1)), coordinates=None)


K = np.array([[0.05, 0.1, 0.08]])


@functools.lru_cache(maxsize=None)
def switched_privacy():
    """Degrees 1 and 2 for one agent (the certificate does not depend on g; built once)."""
    return switching_privacy(dp.as_system(A, B, C), np.array([[1.0], [2.0]]), K, OBS)


def radius(M):
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def products(F, p):
    out = []
    for seq in itertools.product(range(len(F)), repeat=p):
        P = np.eye(F.shape[1])
        for j in seq:
            P = F[j] @ P
        out.append(P)
    return out


def test_degree_sequences_and_products_enumerate_every_word():
    F = np.random.default_rng(5).normal(size=(3, 2, 2))
    seqs = degree_sequences(3, 4)
    assert [tuple(s) for s in seqs] == list(itertools.product(range(3), repeat=4))
    np.testing.assert_allclose(degree_products(F, 4), products(F, 4), rtol=1e-13, atol=1e-15)
    assert degree_sequences(3, 0).shape == (1, 0) and np.allclose(degree_products(F, 0), np.eye(2))


def test_product_rates_are_the_brute_force_bounds():
    """lower = max over lengths p <= 4 of max rho(product)^(1/p); upper = min over p <= 8 of max ||product||_2^(1/p),
    and with R the same in the norm ||R x||_2."""
    F = full_order_dynamics(A, B, C, K, OBS.L, np.array([1.0, 2.0])).F
    lower, upper = product_rates(F)
    assert lower == pytest.approx(max(max(radius(P) for P in products(F, p)) ** (1 / p) for p in range(1, 5)), rel=1e-12)
    assert upper == pytest.approx(min(max(np.linalg.norm(P, 2) for P in products(F, p)) ** (1 / p) for p in range(1, 9)), rel=1e-12)
    R = np.diag([1.0, 3.0, 9.0])
    Ri = np.linalg.inv(R)
    _, upper_R = product_rates(F, R)
    in_R = min(max(np.linalg.norm(R @ P @ Ri, 2) for P in products(F, p)) ** (1 / p) for p in range(1, 9))
    assert upper_R == pytest.approx(min(upper, in_R), rel=1e-12)


def test_identical_dynamics_are_certified_within_the_first_stein_rate():
    """K = 0: every degree has the same F, and the Stein solution at r = 1.02 rho(F) certifies rate <= r
    (P = I would give ||F||_2, twice rho)."""
    priv = switching_privacy(dp.as_system(A, B, C), np.array([[1.0], [2.0]]), np.zeros((1, 3)), OBS)
    (cl,) = priv.classes
    F = A - OBS.L @ C
    assert np.linalg.norm(F, 2) > 1.8 * radius(F)
    assert radius(F) * (1 - 1e-12) <= cl.rate_lower <= cl.rate_lyapunov <= 1.02 * radius(F) * (1 + 1e-9)


def test_switched_dynamics_are_certified_within_the_switched_stein_rate():
    (cl,) = switched_privacy().classes
    F = full_order_dynamics(A, B, C, K, OBS.L, np.array([1.0, 2.0])).F
    switched = radius(sum(np.kron(f.T, f.T) for f in F)) ** 0.5
    assert max(radius(f) for f in F) * (1 - 1e-12) <= cl.rate_lower <= cl.rate_lyapunov <= 1.001 * switched * (1 + 1e-9)
    assert cl.rate_lyapunov < 0.9 * min(np.linalg.norm(f, 2) for f in F)


def test_c2_is_the_largest_l1_norm_on_the_ellipsoid():
    """c2 = max ||x||_1 over x' P x <= 1: no sampled boundary point exceeds it, and x = P^-1 s / sqrt(s' P^-1 s) for
    the best sign vector s reaches it."""
    gen = np.random.default_rng(11)
    X = gen.normal(size=(4, 4))
    P = X @ X.T + 0.5 * np.eye(4)
    c2 = _c2(P)
    Z = gen.normal(size=(20000, 4))
    Z /= np.sqrt(np.einsum("ki,ij,kj->k", Z, P, Z))[:, None]
    assert np.abs(Z).sum(axis=1).max() <= c2
    Pi = np.linalg.inv(P)
    best = max((np.array(s) for s in itertools.product((1.0, -1.0), repeat=4)), key=lambda s: s @ Pi @ s)
    x = Pi @ best / np.sqrt(best @ Pi @ best)
    assert x @ P @ x == pytest.approx(1.0, rel=1e-12) and np.abs(x).sum() == pytest.approx(c2, rel=1e-8)


def test_class_epsilon_is_computed_once_per_class_and_decay(monkeypatch):
    """The budget solve repeats g's: the second ask of the same (class, g, neighbouring, bound) is a cache hit."""
    cl = dataclasses.replace(switched_privacy().classes[0])  # a class object no earlier call has cached
    calls = []
    real = switching_module._unit_uncached

    def counting(*args):
        calls.append(args[1])
        return real(*args)

    monkeypatch.setattr(switching_module, "_unit_uncached", counting)
    nb = Neighbouring(1.0, 0.5)
    g = 0.9731  # a decay no other test asks for
    first = class_epsilon(cl, g, nb, "triangle")
    assert class_epsilon(cl, g, nb, "triangle") == first and calls == [g]
    class_epsilon(cl, g, Neighbouring(2.0, 0.5), "triangle")
    assert calls == [g, g]


def test_switching_accountant_refuses_a_general_envelope_with_the_fix():
    priv = switched_privacy()
    h = lambda k: 0.5 ** np.asarray(k, float)
    with pytest.raises(dp.DpdesignInputError) as err:
        switching_epsilon(priv, [1.0], [0.95], Neighbouring(1.0, 0.5, h=h, h_constant=1.0))
    assert str(err.value) == ("neighbouring.h: expected the default envelope alpha^k for switching graphs; found a general "
                              "envelope. Bound the envelope by h_constant alpha^k and scale m by h_constant.")


def test_switching_triangle_bound_searches_one_input_and_is_never_below_the_vertex_bound():
    (cl,) = switched_privacy().classes
    nb = Neighbouring(1.0, 0.5)
    g = 0.5 * (cl.rate_lyapunov + 1.0)
    tri = switching_bound(cl, g, nb, bound="triangle")
    ver = switching_bound(cl, g, nb)
    assert tri.sizes == (1,) and len(ver.sizes) > 1
    assert ver.lower <= ver.value <= tri.value * (1 + 1e-12)


def test_a_degree_that_never_switches_is_certified_within_the_first_stein_rate():
    """One degree only (no switched Stein equation to fall back on): the Stein solution at 1.02 rho(F) certifies it."""
    priv = switching_privacy(dp.as_system(A, B, C), np.array([[2.0], [2.0]]), K, OBS)
    (cl,) = priv.classes
    F = A - OBS.L @ C - 2.0 * B @ K
    assert cl.fixed and np.linalg.norm(F, 2) > 1.5 * radius(F)
    assert cl.rate_lyapunov <= 1.02 * radius(F) * (1 + 1e-9)


def test_switching_bound_is_inf_from_g_equal_1_with_the_reason():
    (cl,) = switched_privacy().classes
    for g in (1.0, 1.5):
        sb = switching_bound(cl, g, Neighbouring(1.0, 0.5))
        assert sb.value == np.inf and "below 1" in sb.reason


@pytest.mark.parametrize("table", [np.array([[1.0, -1.0]]), np.array([1.0, 2.0]), np.zeros((0, 2)), np.array([[1.0, np.nan]])])
def test_degree_table_refusal_names_it_and_the_fix(table):
    with pytest.raises(dp.DpdesignInputError) as err:
        switching_privacy(dp.as_system(A, B, C), table, K, OBS)
    message = str(err.value)
    assert message.startswith("degree_table: expected a finite nonnegative (s, N) in-degree table; found ")
    assert message.endswith(". Pass SwitchingNetwork.degree_table.")
