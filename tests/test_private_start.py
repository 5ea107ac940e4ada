"""The schedule that starts where the secret does: no noise on broadcasts no neighbouring pair can move.

Full-order observer: ``xhat_i(0)`` is the observer's data-independent start, so ``beta(0) = 0``
for every output pair (and ``dxh(0) = 0`` for every initial-state pair): dropping ``b_i(0)``
changes no epsilon, and the agreement offset, whose step-t term carries ``b_i(t)^2`` and
``S^-(t+1)`` on the unstable/marginal modes, drops its largest term, so it falls by at least
``g_i^2``.  The reduced observer broadcasts ``y(0)``: its schedule starts at k = 0.
"""

from __future__ import annotations

import numpy as np
import pytest

import dpdesign as dp
from dpdesign.cli import main
from dpdesign.examples import example1, example2


def _pair(ex, observer, **kw):
    return [dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, T=ex.T, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha,
                       observer=observer, schedule=s, **kw) for s in ("private_start", "paper")]


@pytest.mark.parametrize("observer", ["full", "reduced"])
@pytest.mark.parametrize("kw", [{}, {"max_onset": 4}, {"noise": "gaussian", "delta": 1e-6}])
def test_the_claim_is_the_same_for_both_schedules(observer, kw):
    ex = example1() if observer == "full" else example2()
    own, paper = _pair(ex, observer, **kw)
    assert np.array_equal(own.epsilon_i, paper.epsilon_i)
    start = 1 if observer == "full" else 0
    assert own.noise_start == start and paper.noise_start == 0
    table = own.noise_scale(5)
    assert table.shape == (5, ex.graph.number_of_nodes()) and np.all(table[:start] == 0)
    assert np.allclose(table[start:], ex.c[None] * ex.g[None] ** np.arange(start, 5)[:, None], rtol=1e-15)
    assert np.allclose(paper.noise_scale(5), ex.c[None] * ex.g[None] ** np.arange(5)[:, None], rtol=1e-15)


def test_example1_offset_falls_by_at_least_g_squared_and_no_claim_is_beaten(rng):
    """Example 1 at the same eps_star and c: the design's g is the same under both schedules, and the offset of the
    default schedule is at most max g_i^2 of the paper schedule's (Example 1's A has its unstable mode 1.2, so the
    ratio is about (g / 1.2)^2); verify finds no pair above the claim."""
    ex = example1()
    own = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=ex.c, m=ex.m, alpha=ex.alpha)
    paper = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=ex.c, m=ex.m, alpha=ex.alpha, schedule="paper")
    assert own.schedule == "private_start" and np.array_equal(own.g, paper.g) and np.array_equal(own.epsilon_i, paper.epsilon_i)
    ratio = dp.accuracy(own).offset.mean_square / dp.accuracy(paper).offset.mean_square
    assert ratio <= float(np.max(own.g)) ** 2
    # the paper's own gains and noise, with a closed form: the unstable mode 1.2 sees w(t) through S^-(t+1),
    # so dropping t = 0 scales each agent's share by (g_i / 1.2)^2
    given, given_paper = _pair(ex, "full")
    share = dp.accuracy(given).offset.mean_square / dp.accuracy(given_paper).offset.mean_square
    assert share <= float(np.max(ex.g / 1.2)) ** 2 * (1 + 1e-12) and share >= float(np.min(ex.g / 1.2)) ** 2 * (1 - 1e-12)
    report = dp.verify(own, trials=60, steps=60, rng=rng, audit_trials=2000)
    assert report.privacy.holds and report.privacy.sound_holds


def test_demo_takes_the_relation_and_the_schedule(capsys):
    from dpdesign import cli
    from dpdesign.privacy import neighbouring

    assert cli.NEIGHBOURINGS == neighbouring.NEIGHBOURINGS and cli.SCHEDULES == neighbouring.SCHEDULES
    assert main(["demo", "--neighbouring", "initial_state", "--schedule", "paper", "--eps-star", "3", "--c", "30", "--no-verify"]) == 0
    out = capsys.readouterr().out
    assert "initial state within l1 distance m" in out and "schedule='paper'" in out


def test_records_keep_the_schedule_and_old_records_load_as_the_paper_schedule():
    ex = example1()
    for schedule in ("private_start", "paper"):
        d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha, schedule=schedule)
        back = dp.load_design(d.to_dict())
        assert back.schedule == schedule and back.neighbouring == "output" and np.array_equal(back.noise_scale(4), d.noise_scale(4))
    old = {k: v for k, v in d.to_dict().items() if k not in ("schedule", "neighbouring")}
    assert dp.load_design(old).schedule == "paper"
