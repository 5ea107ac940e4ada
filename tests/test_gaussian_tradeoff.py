"""Trade-offs and the tradeoff command under Gaussian noise and repeated runs."""

import json

import numpy as np
import pytest
from scipy.stats import norm

import dpdesign as dp
from dpdesign.cli import main
from dpdesign.examples import example1
from dpdesign.privacy.gaussian import gaussian_mu
from dpdesign.tradeoff import AmplitudeTradeoff, RateTradeoff

DELTA = 1e-6


@pytest.fixture(scope="module")
def ex():
    return example1()


@pytest.fixture(scope="module")
def laplace_design(ex):
    """Riccati K, placed L, c free: the gains the amplitude sweeps keep."""
    return dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=None, m=ex.m, alpha=ex.alpha, method="riccati")


def _delta_of(eps: float, mu: float) -> float:
    """The Gaussian mechanism's exact delta at eps (Balle and Wang 2018, Theorem 8) from scipy's normal cdf alone."""
    return float(norm.cdf(mu / 2 - eps / mu) - np.exp(eps) * norm.cdf(-mu / 2 - eps / mu))


@pytest.mark.parametrize("runs", [1, 10])
def test_gaussian_amplitude_is_the_least_certified_c(ex, laplace_design, runs):
    """At the amplitude of the sweep, analyze certifies (eps*, delta) over R runs; at 0.99 of it, it does not.

    Checked three ways: analyze's conditions, dp.compose, and the delta of the composed
    mechanism (sensitivity mu sqrt(R)) from the normal cdf directly.
    """
    d = laplace_design
    eps = np.array([1.0, 5.0])
    decays = np.array([0.6, 0.9])
    at = dp.amplitude_tradeoff(d, eps, decays=decays, noise="gaussian", delta=DELTA, runs=runs)
    assert (at.noise, at.delta, at.runs) == ("gaussian", DELTA, runs)
    common = {"K": d.K, "L": d.L, "m": ex.m, "alpha": ex.alpha, "noise": "gaussian", "delta": DELTA, "runs": runs}
    for i, g in enumerate(decays):
        for j, e in enumerate(eps):
            c = float(at.amplitude[i, j])
            ok = dp.analyze(ex.A, ex.B, ex.C, ex.graph, g=g, c=c, eps_star=float(e), **common)
            assert ok.certified and dp.compose(ok, runs) <= e * (1 + 1e-9)
            assert _delta_of(float(e), ok.mu * np.sqrt(runs)) <= DELTA * (1 + 1e-6)
            short = dp.analyze(ex.A, ex.B, ex.C, ex.graph, g=g, c=0.99 * c, eps_star=float(e), **common)
            assert not short.certified and dp.compose(short, runs) > e
            assert _delta_of(float(e), short.mu * np.sqrt(runs)) > DELTA * 1.01
    # mu is proportional to 1/c: c times the largest (eps*, delta) sensitivity is constant along each decay
    product = at.amplitude * np.array([gaussian_mu(e, DELTA) for e in eps])[None, :]
    assert np.allclose(product, product[:, :1], rtol=1e-9)


def test_amplitude_mechanism_defaults_to_the_designs_own(ex, laplace_design):
    """A Gaussian design's sweep prices Gaussian noise at its delta and runs; Laplace over R runs is R times one run."""
    d = laplace_design
    one = dp.amplitude_tradeoff(d, [2.0], decays=[0.8])
    ten = dp.amplitude_tradeoff(d, [2.0], decays=[0.8], runs=10)
    assert one.noise == "laplace" and one.delta is None
    assert ten.amplitude[0, 0] == pytest.approx(10 * one.amplitude[0, 0], rel=1e-12)  # basic composition: R epsilon
    gauss = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=None, m=ex.m, alpha=ex.alpha, method="riccati",
                            noise="gaussian", delta=DELTA, runs=4)
    own = dp.amplitude_tradeoff(gauss, [2.0], decays=[0.8])
    explicit = dp.amplitude_tradeoff(d, [2.0], decays=[0.8], noise="gaussian", delta=DELTA, runs=4)
    assert (own.noise, own.delta, own.runs) == ("gaussian", DELTA, 4)
    assert own.amplitude[0, 0] == pytest.approx(explicit.amplitude[0, 0], rel=1e-12)  # same gains (Riccati K, placed L)
    record = own.to_dict()
    assert record["budget"] == "epsilon* at delta = 1e-06 over 4 runs on the same private data (Gaussian noise, (epsilon, delta)-DP)"
    json.dumps(record, allow_nan=False)


def test_gaussian_rate_tradeoff_matches_design_gains(ex):
    eps = [2.0, 8.0]
    opts = {"methods": "riccati", "c": 1.2, "m": ex.m, "alpha": ex.alpha}
    rt = dp.rate_tradeoff(ex.A, ex.B, ex.C, ex.graph, eps, noise="gaussian", delta=DELTA, **opts)
    assert (rt.noise, rt.delta, rt.runs) == ("gaussian", DELTA, 1) and rt.budget_label == "epsilon* at delta = 1e-06"
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 8.0, c=1.2, m=ex.m, alpha=ex.alpha, method="riccati", noise="gaussian", delta=DELTA)
    assert rt.rate["riccati"][1] == d.rate and d.noise == "gaussian" and d.epsilon <= 8.0 * (1 + 1e-9)
    record = rt.to_dict()
    assert (record["noise"], record["delta"], record["runs"]) == ("gaussian", DELTA, 1)
    json.dumps(record, allow_nan=False)


def test_laplace_runs_are_the_budget_split(ex):
    """Laplace over R runs at eps* is one run at eps*/R (basic composition): the same rates."""
    opts = {"methods": "riccati", "c": 1.2, "m": ex.m, "alpha": ex.alpha}
    ten = dp.rate_tradeoff(ex.A, ex.B, ex.C, ex.graph, [20.0, 80.0], runs=10, **opts)
    one = dp.rate_tradeoff(ex.A, ex.B, ex.C, ex.graph, [2.0, 8.0], **opts)
    assert np.array_equal(ten.rate["riccati"], one.rate["riccati"], equal_nan=True)
    assert np.any(np.isfinite(one.rate["riccati"])) and ten.budget_label == "epsilon* over 10 runs"


def test_gaussian_accuracy_tradeoff_is_the_rate_objective(ex):
    """Default objectives with Gaussian noise: the rate objective alone, each point a design_gains + accuracy call."""
    eps = np.array([2.0, 6.0])
    opts = {"methods": "riccati", "m": ex.m, "alpha": ex.alpha}
    at = dp.accuracy_tradeoff(ex.A, ex.B, ex.C, ex.graph, eps, noise="gaussian", delta=DELTA, **opts)
    assert set(at.rate) == {"riccati/rate"} and at.noise == "gaussian"
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 6.0, c=None, m=ex.m, alpha=ex.alpha, method="riccati", noise="gaussian", delta=DELTA)
    assert at.deviation["riccati/rate"][1] == pytest.approx(dp.accuracy(d, steps=1).deviation, rel=1e-12)
    assert np.all(at.epsilon["riccati/rate"] <= eps * (1 + 1e-9))
    # c free: g does not depend on eps*, c = mu_1 / mu*(eps*, delta), so the deviation goes like 1 / mu*^2
    mu_star = np.array([gaussian_mu(e, DELTA) for e in eps])
    dev = at.deviation["riccati/rate"]
    assert dev[0] / dev[1] == pytest.approx((mu_star[1] / mu_star[0]) ** 2, rel=1e-9)
    with pytest.raises(dp.DpdesignInputError, match="accuracy objective is Laplace-only"):
        at.ratio("riccati")


def _no_design(monkeypatch):
    """Any design the sweeps or the command line start fails the test: the options must be refused before it."""
    import dpdesign.design.api
    import dpdesign.tradeoff

    def design(*args, **kwargs):
        raise AssertionError("a design started before the options were refused")

    for module in (dpdesign.tradeoff, dpdesign.design.api):
        monkeypatch.setattr(module, "design_gains", design)


def test_gaussian_options_checked_before_any_design(ex, laplace_design, monkeypatch):
    args = (ex.A, ex.B, ex.C, ex.graph, [1.0])
    _no_design(monkeypatch)
    for sweep in (dp.rate_tradeoff, dp.accuracy_tradeoff):
        with pytest.raises(dp.DpdesignInputError, match="delta: expected None with noise='laplace'"):
            sweep(*args, delta=DELTA)
        with pytest.raises(dp.DpdesignInputError, match="delta: expected a probability"):
            sweep(*args, noise="gaussian")
        for bad in (0.0, 1.0, -1e-3, True, float("nan")):
            with pytest.raises(dp.DpdesignInputError, match="delta"):
                sweep(*args, noise="gaussian", delta=bad)
        for bad in (0, 2.0, True):
            with pytest.raises(dp.DpdesignInputError, match="runs"):
                sweep(*args, runs=bad)
        with pytest.raises(dp.DpdesignInputError, match="noise: expected one of"):
            sweep(*args, noise="uniform")
        with pytest.raises(dp.DpdesignInputError, match="Drop 'paper'"):
            sweep(*args, methods=("auto", "paper"), noise="gaussian", delta=DELTA)
    with pytest.raises(dp.DpdesignInputError, match=r"objectives=\('rate',\)"):
        dp.accuracy_tradeoff(*args, objectives=("rate", "accuracy"), noise="gaussian", delta=DELTA)
    with pytest.raises(dp.DpdesignInputError, match="max_rate"):
        dp.accuracy_tradeoff(*args, noise="gaussian", delta=DELTA, max_rate=0.9)
    with pytest.raises(dp.DpdesignInputError, match="delta: expected None with noise='laplace'"):
        dp.amplitude_tradeoff(laplace_design, [1.0], delta=DELTA)  # a Laplace design: delta needs noise='gaussian'
    with pytest.raises(dp.DpdesignInputError, match="delta: expected a probability"):
        dp.amplitude_tradeoff(laplace_design, [1.0], noise="gaussian")


def test_figures_name_the_mechanism():
    import matplotlib

    matplotlib.use("Agg")
    eps = np.array([1.0, 2.0])
    parts = {"auto": {k: np.array([0.5, 0.4]) for k in ("consensus", "observer", "noise")}}
    ax = RateTradeoff(eps, {"auto": np.array([0.5, 0.4])}, parts, {"auto": ("", "")}, "gaussian", DELTA, 10).plot()
    assert ax.get_xlabel() == "privacy budget epsilon* at delta = 1e-06 over 10 runs (Gaussian noise)"
    assert "Gaussian noise, (epsilon, delta)-DP" in " ".join(t.get_text() for t in ax.texts)
    amp = AmplitudeTradeoff(eps, np.array([0.9]), np.array([[2.0, 1.2]]), np.array([0.9]), "gaussian", DELTA, 1)
    ax = amp.plot()
    assert ax.get_xlabel() == "privacy budget epsilon* at delta = 1e-06 (Gaussian noise)"
    assert "mu*(epsilon*, delta)" in " ".join(" ".join(t.get_text().split()) for t in ax.texts)


# --------------------------------------------------------------------------- the command


def test_cli_gaussian_tradeoff(tmp_path, capsys, monkeypatch):
    """Text, JSON and figure name the mechanism (the figure is caught at savefig: its texts are read, not its pixels)."""
    from matplotlib.figure import Figure

    saved = []
    monkeypatch.setattr(Figure, "savefig", lambda self, path, **kw: saved.append((self, path)))
    out, fig = tmp_path / "t.json", tmp_path / "t.png"
    assert main(["tradeoff", "--noise", "gaussian", "--delta", "1e-6", "--eps", "2:8:2", "--methods", "riccati", "--no-progress",
                 "--json", str(out), "--figure", str(fig)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("budgets: epsilon* at delta = 1e-06 (Gaussian noise, (epsilon, delta)-DP)")
    assert "meeting epsilon* at delta = 1e-06 under Gaussian noise" in text
    (figure, path), = saved
    assert path == str(fig) and "epsilon* at delta = 1e-06: Gaussian noise" in figure.get_suptitle()
    drawn = [ax for ax in figure.axes if ax.axison]
    assert [ax.get_xlabel() for ax in drawn] == ["privacy budget epsilon* at delta = 1e-06 (Gaussian noise)"] * 2
    record = json.loads(out.read_text())
    for part in (record, record["rate"], record["amplitude"]):
        assert (part["noise"], part["delta"], part["runs"]) == ("gaussian", DELTA, 1)
    amp = np.array(record["amplitude"]["amplitude"])
    product = amp * np.array([gaussian_mu(e, DELTA) for e in record["amplitude"]["eps_star"]])
    assert np.allclose(product, product[:, :1], rtol=1e-9)


def test_cli_runs_are_stated(tmp_path, capsys):
    out = tmp_path / "t.json"
    assert main(["tradeoff", "--noise", "gaussian", "--delta", "1e-6", "--runs", "10", "--eps", "4:8:2", "--methods", "riccati",
                 "--c", "5", "--no-progress", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "budgets: epsilon* at delta = 1e-06 over 10 runs on the same private data" in text
    record = json.loads(out.read_text())
    assert record["runs"] == 10 and record["amplitude"]["runs"] == 10
    assert any(r is not None for r in record["rate"]["rate"]["riccati"])


@pytest.mark.parametrize("argv, option", [(["--delta", "1e-6"], "--delta"), (["--noise", "gaussian"], "--delta"),
                                          (["--noise", "gaussian", "--delta", "1e-6", "--methods", "auto,paper"], "--methods"),
                                          (["--noise", "gaussian", "--delta", "1e-6", "--accuracy", "--max-rate", "0.9"], "--max-rate")])
def test_cli_gaussian_options_refused_before_the_work(argv, option, capsys, monkeypatch):
    _no_design(monkeypatch)
    assert main(["tradeoff", *argv]) == 2
    err = capsys.readouterr().err
    assert option in err and "Traceback" not in err


@pytest.mark.parametrize("argv", [["--noise", "gaussian", "--delta", "0"], ["--noise", "gaussian", "--delta", "1"],
                                  ["--noise", "gaussian", "--delta", "2e0"], ["--runs", "0"], ["--noise", "uniform"]])
def test_cli_out_of_range_options_are_argparse_errors(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(["tradeoff", *argv])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert any(o in err for o in ("--delta", "--runs", "--noise"))
