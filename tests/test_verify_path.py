"""Following a design through verify: its type is checked once, and its protocol matrices are never rebuilt."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import dpdesign as dp
import dpdesign.analysis.audit  # noqa: F401  (loaded before the counters are installed: every caller is counted)
import dpdesign.analysis.simulation.api  # noqa: F401
import dpdesign.analysis.verification.api  # noqa: F401
import dpdesign.design.result as result
import dpdesign.model.protocol as protocol
from dpdesign.examples import example1
from dpdesign.model.protocol import HoldsProtocol, ProtocolSource, build_protocol_matrices, protocol_matrices

#: The simulator checks its own argument at its own door (simulate is public); it is counted apart.
SIMULATOR = "dpdesign.analysis.simulation.api"


@pytest.fixture(scope="module")
def small():
    ex = example1()
    return dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha, method="riccati")


def _counting(monkeypatch, name: str, real, counts: dict) -> None:
    """Replace ``name`` in every loaded dpdesign module that bound it, counting calls per module."""
    for modname, module in list(sys.modules.items()):
        if modname.startswith("dpdesign") and getattr(module, name, None) is real:
            def counted(*args, _where=modname, **kwargs):
                counts[_where] = counts.get(_where, 0) + 1
                return real(*args, **kwargs)

            monkeypatch.setattr(module, name, counted)
    assert counts == {}


@pytest.mark.parametrize("audit_trials", [0, 400])
def test_one_verify_checks_the_design_once_and_builds_no_matrices(monkeypatch, small, audit_trials):
    checks, builds, reads = {}, {}, {}
    _counting(monkeypatch, "check_design", result.check_design, checks)
    _counting(monkeypatch, "build_protocol_matrices", protocol.build_protocol_matrices, builds)
    _counting(monkeypatch, "protocol_matrices", protocol.protocol_matrices, reads)
    report = dp.verify(small, trials=20, steps=30, rng=0, audit_trials=audit_trials, progress=False)
    assert report.privacy.holds
    outside = {k: v for k, v in checks.items() if k != SIMULATOR}
    assert outside == {"dpdesign.analysis.verification.api": 1}, outside
    assert builds == {}, builds  # the frozen design carries its matrices from construction
    # the verifier, the pair search and the audit read design.protocol; only the simulator asks protocol_matrices (held ones)
    assert set(reads) <= {SIMULATOR}, reads


def test_the_design_holds_its_protocol_matrices_built_from_what_it_says(small):
    """The held matrices equal a build from a plain object with the design's five attributes (the model layer's Protocol)."""

    class Plain:
        system, observer, coordinates, K, L = small.system, small.observer, small.coordinates, small.K, small.L

    assert isinstance(small, HoldsProtocol) and not isinstance(Plain(), HoldsProtocol)
    fresh: ProtocolSource = Plain()
    built = build_protocol_matrices(fresh)
    assert protocol_matrices(small) is small.protocol
    for name in ("A", "B", "C", "K", "L", "F"):
        np.testing.assert_array_equal(getattr(small.protocol, name), getattr(built, name))
    A, B, C = small.system.A, small.system.B, small.system.C
    np.testing.assert_allclose(small.protocol.F, A - np.asarray(small.L) @ C, rtol=0, atol=0)
    assert small.protocol.reduced is False and small.protocol.p == small.system.n


def test_a_reduced_design_holds_the_matrices_of_its_coordinates():
    ex = dp.examples.example2()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha, observer="reduced", T=ex.T)
    co = d.coordinates
    P = d.protocol
    assert P.reduced and P.p == co.p
    np.testing.assert_array_equal(P.C, np.hstack([np.zeros((co.q, co.p)), np.eye(co.q)]))
    np.testing.assert_allclose(P.F, co.A11 - np.asarray(d.L) @ co.A21, rtol=0, atol=0)
