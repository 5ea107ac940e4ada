"""The rule over every way of calling design_gains: a certified, finite, sound design or a DpdesignError.

method x accountant x observer x (c given or None) x (K / L given or not), on random
systems whose matrices hypothesis draws itself (so a failure shrinks to a small system)
and on small connected graphs (hypothesis draws them derandomized, so the run is reproducible).
For each returned design, an adversarial adjacent pair
(the verifier's vertex search, independent of both accountants) must not beat the sound
epsilon of the attacked agent, and the claim must not be below the sound epsilon.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import dpdesign as dp
from dpdesign.analysis.pairs import worst_pair

from dpdesign.examples import example1, example2

from .strategies import connected_graphs, systems

GRAPHS = connected_graphs(agents=(4, 8))


def _sound_against_adversary(d: dp.Design) -> None:
    assert d.certified, d.failing
    assert np.all(np.isfinite(d.epsilon_i)) and np.all(np.isfinite(d.c)) and np.all(np.isfinite(d.g))
    assert d.epsilon <= d.eps_star * (1 + 1e-9)
    assert np.all(d.epsilon_i_tight <= d.epsilon_i * (1 + 1e-9)), "the claim is below the sound epsilon"
    for agent in {0, int(np.argmax(d.network.degrees))}:
        loss, _ = worst_pair(d, agent, rng=0)
        assert loss <= d.epsilon_i_tight[agent] * (1 + 1e-7), (agent, loss, d.epsilon_i_tight[agent])


#: Outcomes of the draws of the current run: "certified" and "refused".
OUTCOMES: dict[str, int] = {}
#: Of the 12 derandomized draws, this many must be certified (11 are today): a design_gains that
#: refused everything would pass the rule vacuously.
CERTIFIED_FLOOR = 8


@settings(max_examples=12, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(system=systems(), graph=GRAPHS, method=st.sampled_from(["auto", "paper", "riccati", "lmi"]),
       accountant=st.sampled_from([None, "tight", "paper"]), observer=st.sampled_from(["full", "reduced"]),
       c=st.one_of(st.none(), st.floats(1.0, 30.0)), keep=st.sampled_from(["none", "K", "L", "both"]))
def every_call_is_certified_sound_or_refused(system, graph, method, accountant, observer, c, keep):
    A, B, C = system
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            base = dp.design_gains(A, B, C, graph, 20.0, observer=observer, c=10.0, method="lmi")
        except dp.DpdesignError:
            base = None
        kwargs = {}
        if base is not None and keep in ("K", "both"):
            kwargs["K"] = base.K
        if base is not None and keep in ("L", "both"):
            kwargs["L"] = base.L
        if kwargs and observer == "reduced":
            kwargs["T"] = base.T
        try:
            d = dp.design_gains(A, B, C, graph, 5.0, observer=observer, c=c, method=method, accountant=accountant, **kwargs)
        except dp.DpdesignError as exc:
            assert str(exc)
            OUTCOMES["refused"] = OUTCOMES.get("refused", 0) + 1
            return
    expected = {"tight": "sound"}.get(accountant, accountant) or ("paper" if method == "paper" else "sound")
    assert d.accountant == expected
    for name, value in kwargs.items():
        assert np.allclose(getattr(d, name), value)
    _sound_against_adversary(d)
    OUTCOMES["certified"] = OUTCOMES.get("certified", 0) + 1


@pytest.mark.slow
def test_every_call_is_certified_sound_or_refused():
    """The rule over the drawn calls, with a floor on how many of them are certified."""
    OUTCOMES.clear()
    every_call_is_certified_sound_or_refused()
    print(f"test_properties outcomes: {OUTCOMES}")
    assert OUTCOMES.get("certified", 0) >= CERTIFIED_FLOOR, OUTCOMES


@pytest.mark.parametrize("which, method, accountant", [(2, "auto", None), (2, "paper", None), (2, "riccati", "tight"),
                                                       (2, "lmi", None), (1, "lmi", None)])
def test_fixed_calls_are_certified_and_sound(which, method, accountant):
    """Fast representative of the rule: the paper's examples (Example 1 full order, Example 2
    reduced order), each method, certified and not beaten by an adversarial pair."""
    ex = example1() if which == 1 else example2()
    observer = "full" if which == 1 else "reduced"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, observer=observer, c=None, m=ex.m, alpha=ex.alpha, method=method,
                            accountant=accountant)
    assert d.accountant == ({"tight": "sound"}.get(accountant, accountant) or ("paper" if method == "paper" else "sound"))
    _sound_against_adversary(d)
