"""Trade-offs: rate, amplitude and the three-way accuracy curve; executors; door checks."""

import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import dpdesign as dp
from dpdesign.cli import main
from dpdesign.design.api import accuracy
from dpdesign.examples import example1
from dpdesign.tradeoff import MAX_POINTS


def test_amplitude_tradeoff_is_the_sound_hyperbola():
    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 2.0, c=1.0, m=ex.m, alpha=ex.alpha)
    eps = np.array([0.5, 1.0, 2.0, 8.0])
    at = dp.amplitude_tradeoff(d, eps, count=3)
    # epsilon is proportional to 1/c at fixed g: c * eps* is constant along each curve
    products = at.amplitude * at.eps_star[None, :]
    assert np.allclose(products, products[:, :1], rtol=1e-12)
    # slower decay needs less noise
    assert np.all(np.diff(at.amplitude[:, 0]) < 0)
    # the budget solver agrees: with c from the curve it needs exactly that decay (or less)
    g, c = at.decay[1], at.amplitude[1, 2]
    again = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, float(at.eps_star[2]), c=c * (1 + 1e-9), m=ex.m, alpha=ex.alpha,
                            K=d.K, L=d.L)
    assert np.max(again.g) <= g + 1e-9


def test_rate_tradeoff_auto_against_paper():
    ex = example1()
    eps = [1.0, 4.0, 16.0]
    rt = dp.rate_tradeoff(ex.A, ex.B, ex.C, ex.graph, eps, methods=("auto", "riccati"), c=1.0, m=ex.m, alpha=ex.alpha)
    assert set(rt.rate) == {"auto", "riccati"}
    for method, rate in rt.rate.items():
        ok = np.isfinite(rate)
        parts = np.vstack([rt.parts[method][k] for k in ("consensus", "observer", "noise")])
        assert np.allclose(rate[ok], parts[:, ok].max(axis=0))
        assert all(bool(r) != bool(o) for r, o in zip(rt.reasons[method], ok))
    # fixed gains (Riccati K, placed L): a larger budget can only allow a faster decay
    ric = rt.rate["riccati"][np.isfinite(rt.rate["riccati"])]
    assert np.all(np.diff(ric) <= 1e-12)
    both = np.isfinite(rt.rate["riccati"])
    assert np.all(rt.rate["auto"][both] <= rt.rate["riccati"][both] * (1 + 1e-6))
    missing = not all(np.all(np.isfinite(r)) for r in rt.rate.values())
    record = rt.to_dict()
    assert set(record) == {"noise", "delta", "runs", "budget", "eps_star", "rate", "parts", "reasons"} | ({"null_why"} if missing else set())
    assert (record["noise"], record["delta"], record["runs"]) == ("laplace", None, 1) and "Laplace" in record["budget"]


def test_tradeoff_bad_input():
    ex = example1()
    with pytest.raises(dp.DpdesignInputError, match="eps_stars"):
        dp.rate_tradeoff(ex.A, ex.B, ex.C, ex.graph, [1.0, -2.0])
    with pytest.raises(dp.DpdesignInputError, match="methods: expected one of"):
        dp.rate_tradeoff(ex.A, ex.B, ex.C, ex.graph, [1.0], methods=("auto", "fast"))
    with pytest.raises(dp.DpdesignInputError, match="design: expected a Design"):
        dp.amplitude_tradeoff({"K": ex.K}, [1.0])


# --------------------------------------------------------------------------- executors


def test_sweeps_on_an_executor_equal_the_serial_run():
    ex = example1()
    eps = [1.0, 4.0]
    opts = {"c": 1.0, "m": ex.m, "alpha": ex.alpha}
    with ThreadPoolExecutor(2) as pool:
        rt_pool = dp.rate_tradeoff(ex.A, ex.B, ex.C, ex.graph, eps, methods=("riccati", "lmi"), executor=pool, **opts)
        d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 2.0, method="riccati", **opts)
        at_pool = dp.amplitude_tradeoff(d, eps, count=3, executor=pool)
        acc_pool = dp.accuracy_tradeoff(ex.A, ex.B, ex.C, ex.graph, eps, methods="riccati", executor=pool, m=ex.m, alpha=ex.alpha)
    rt = dp.rate_tradeoff(ex.A, ex.B, ex.C, ex.graph, eps, methods=("riccati", "lmi"), **opts)
    same = lambda a, b: json.dumps(a.to_dict()) == json.dumps(b.to_dict())  # NaN points compare equal as text
    assert same(rt, rt_pool)
    assert same(dp.amplitude_tradeoff(d, eps, count=3), at_pool)
    acc = dp.accuracy_tradeoff(ex.A, ex.B, ex.C, ex.graph, eps, methods="riccati", m=ex.m, alpha=ex.alpha)
    assert same(acc, acc_pool)


# --------------------------------------------------------------------------- three-way


def test_accuracy_tradeoff_three_way():
    ex = example1()
    eps = np.array([1.0, 3.0, 9.0])
    at = dp.accuracy_tradeoff(ex.A, ex.B, ex.C, ex.graph, eps, methods=("riccati",), m=ex.m, alpha=ex.alpha, max_rate=0.95)
    assert set(at.rate) == {"riccati/rate", "riccati/accuracy"} and at.deviation_kind == "offset"
    ratio = at.ratio("riccati")
    assert np.all(np.isfinite(ratio)) and np.all(ratio >= 1 - 1e-12)
    assert np.all(at.rate["riccati/accuracy"] <= 0.95 + 1e-12)
    for key in at.epsilon:
        assert np.all(at.epsilon[key] <= eps * (1 + 1e-9))
    # each point is a design_gains + accuracy call: check one independently
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 3.0, c=None, m=ex.m, alpha=ex.alpha, method="riccati",
                        objective="accuracy", max_rate=0.95)
    assert at.deviation["riccati/accuracy"][1] == pytest.approx(accuracy(d, steps=1).deviation, rel=1e-12)
    # the deviation on the budget curve scales like 1/eps*^2 at fixed schedule shape (c ~ 1/eps*)
    dev = at.deviation["riccati/rate"]
    assert np.allclose(dev * eps**2, dev[0] * eps[0] ** 2, rtol=1e-6)
    json.dumps(at.to_dict())
    import matplotlib

    matplotlib.use("Agg")
    axes = at.plot()
    assert len(axes) == 3 and all(ax.get_lines() for ax in axes)


# --------------------------------------------------------------------------- door checks


@pytest.mark.parametrize("bad", [[], [[1.0, 2.0]], ["5"], [1.0, float("nan")], [True], [1 + 2j], np.ones(MAX_POINTS + 1)])
def test_eps_stars_checked_at_the_door(bad):
    ex = example1()
    with pytest.raises(dp.DpdesignInputError, match="eps_stars"):
        dp.rate_tradeoff(ex.A, ex.B, ex.C, ex.graph, bad)
    with pytest.raises(dp.DpdesignInputError, match="eps_stars"):
        dp.accuracy_tradeoff(ex.A, ex.B, ex.C, ex.graph, bad)


def test_methods_decays_count_checked_at_the_door():
    ex = example1()
    args = (ex.A, ex.B, ex.C, ex.graph, [1.0])
    for bad in ((), ("auto", "auto"), 5, ("fast",), [None]):
        with pytest.raises(dp.DpdesignInputError, match="methods"):
            dp.rate_tradeoff(*args, methods=bad)
    rt = dp.rate_tradeoff(ex.A, ex.B, ex.C, ex.graph, [2.0], methods="riccati", c=1.0, m=ex.m, alpha=ex.alpha)
    assert set(rt.rate) == {"riccati"}  # a bare string is one method, not its letters
    with pytest.raises(dp.DpdesignInputError, match="objectives"):
        dp.accuracy_tradeoff(*args, objectives=("speed",))
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 2.0, c=1.0, m=ex.m, alpha=ex.alpha, method="riccati")
    for bad in (0, -1, MAX_POINTS + 1, 2.5, True, "4"):
        with pytest.raises(dp.DpdesignInputError, match="count"):
            dp.amplitude_tradeoff(d, [1.0], count=bad)
    for bad in ([], ["0.9"], [0.9, 1.0], [[0.9]], [0.1], np.full(MAX_POINTS + 1, 0.95)):
        with pytest.raises(dp.DpdesignInputError, match="decays"):
            dp.amplitude_tradeoff(d, [1.0], decays=bad)


def _no_work(monkeypatch):
    """Make any design or trade-off sweep fail the test: a refusal at the door must come before the work."""
    import dpdesign.design.api
    import dpdesign.tradeoff

    def work(*args, **kwargs):
        raise AssertionError("the work started before the option was refused")

    for module, name in ((dpdesign.tradeoff, "rate_tradeoff"), (dpdesign.tradeoff, "amplitude_tradeoff"),
                         (dpdesign.tradeoff, "accuracy_tradeoff"), (dpdesign.design.api, "design_gains")):
        monkeypatch.setattr(module, name, work)


def test_cli_bounds_the_budget_count(capsys, monkeypatch):
    _no_work(monkeypatch)
    assert main(["tradeoff", "--eps", "0.5:20:100000"]) == 2
    assert "--eps" in capsys.readouterr().err
    for bad in ("0.5", "2:1", "0.5:20:1", "a:b", "0.5:20:3:4", "0.5:inf"):
        assert main(["tradeoff", "--eps", bad]) == 2
        assert "--eps" in capsys.readouterr().err


def test_cli_methods_option(capsys):
    assert main(["tradeoff", "--methods", "auto,foo"]) == 2
    assert "--methods" in capsys.readouterr().err


def test_cli_unwritable_outputs_fail_before_the_work(tmp_path, capsys, monkeypatch):
    _no_work(monkeypatch)
    for option in ("--json", "--figure"):
        assert main(["tradeoff", option, str(tmp_path / "missing" / "out.x")]) == 2
        assert option in capsys.readouterr().err
        assert main(["tradeoff", option, str(tmp_path)]) == 2  # a folder
        assert option in capsys.readouterr().err


def test_cli_corrupted_or_wrong_system_files(tmp_path, capsys):
    good = tmp_path / "good.npz"
    np.savez(good, A=np.eye(2), B=np.eye(2), C=np.eye(2)[:1], adjacency=np.ones((3, 3)) - np.eye(3))
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:60])
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"\x00\x01 not an archive at all" * 10)
    empty = tmp_path / "empty.npz"
    empty.write_bytes(b"")
    single = tmp_path / "single.npy"
    np.save(single, np.eye(2))
    partial = tmp_path / "partial.npz"
    np.savez(partial, A=np.eye(2))
    for path in (truncated, garbage, empty, single, partial, tmp_path / "absent.npz"):
        assert main(["tradeoff", "--system", str(path), "--eps", "1:2:2", "--methods", "riccati"]) == 2, path
        err = capsys.readouterr().err
        assert "--system" in err and "Traceback" not in err, err


def test_cli_accuracy_tradeoff(tmp_path, capsys):
    out, fig = tmp_path / "t.json", tmp_path / "t.png"
    code = main(["tradeoff", "--eps", "2:8:2", "--methods", "riccati", "--accuracy", "--max-rate", "0.95", "--no-progress",
                 "--json", str(out), "--figure", str(fig)])
    assert code == 0
    text = capsys.readouterr().out
    assert "riccati/accuracy" in text and fig.stat().st_size > 0
    record = json.loads(out.read_text())
    assert set(record) == {"noise", "delta", "runs", "budget", "rate", "amplitude", "accuracy"}
    assert (record["noise"], record["delta"], record["runs"]) == ("laplace", None, 1)
    dev = record["accuracy"]["deviation"]
    assert all(a <= r for a, r in zip(dev["riccati/accuracy"], dev["riccati/rate"]))


def test_cli_number_options(capsys):
    for argv, option in ((["--c", "0"], "--c"), (["--m", "-1"], "--m"), (["--alpha", "1.5"], "--alpha"),
                         (["--max-rate", "0.9"], "--max-rate"), (["--accuracy", "--max-rate", "2"], "--max-rate"),
                         (["--c", "nan"], "--c")):
        assert main(["tradeoff", *argv]) == 2
        assert option in capsys.readouterr().err


def test_tradeoff_figures_say_what_they_show():
    """Legends and labels match the data: no entry for data that is not drawn, missing budgets marked, a method
    without any design said so in one entry, and the amplitude legend names each decay once."""
    import matplotlib

    matplotlib.use("Agg")
    from dpdesign.tradeoff import AmplitudeTradeoff, RateTradeoff

    eps = np.array([1.0, 2.0, 5.0])
    rate = {"auto": np.array([np.nan, 0.9, 0.8]), "paper": np.full(3, np.nan)}
    parts = {"auto": {"consensus": np.array([np.nan, 0.7, 0.7]), "observer": np.array([np.nan, 0.5, 0.5]),
                      "noise": np.array([np.nan, 0.9, 0.6])},
             "paper": {k: np.full(3, np.nan) for k in ("consensus", "observer", "noise")}}
    reasons = {"auto": ("BudgetInfeasibleError: too small", "", ""), "paper": ("BudgetInfeasibleError: l_i >= 1",) * 3}
    ax = RateTradeoff(eps, rate, parts, reasons).plot()
    labels = [" ".join(t.get_text().split()) for t in ax.get_legend().get_texts()]  # labels are wrapped to the axes
    assert labels[0] == "auto: certified rate" and "no design at 1 budget(s)" in labels[-2]
    assert any(lab.startswith("paper: no design at any budget (BudgetInfeasibleError: l_i >= 1") for lab in labels)
    dashed = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
    assert len(dashed) == 1 and np.allclose(dashed[0].get_xdata(), [5.0])  # max g_i only where it is below the rate
    assert ax.get_xlabel() == "privacy budget epsilon* (Laplace noise)" and "against the privacy budget" in ax.get_title(loc="left")
    amp = AmplitudeTradeoff(eps, np.array([0.9, 0.95]), np.array([[3.0, 1.5, 0.6], [2.0, 1.0, 0.4]]), np.array([0.92, 0.95]))
    ax = amp.plot()
    labels = [" ".join(t.get_text().split()) for t in ax.get_legend().get_texts()]
    assert labels == ["g = 0.900 (rate 0.920, set by the gains)", "g = 0.950"]
    for line, row in zip(ax.get_lines(), amp.amplitude):
        assert np.allclose(line.get_ydata(), row)
