"""The comparison table, its record, figure and command, and the one-shot perturbation of higher-order plants.

References: Nozari et al.'s F = 1 on every graph; the one-shot perturbation's closed forms
(F = 1 for a diagonal plant with B = I; for the double integrator with equal scales, worked by
hand: ``S = Gamma^-1 A^2 = [[1, 2], [-1, -1]]``, ``||S||_1 = 3``, ``A^-2 Gamma = [[-1, -2], [1, 1]]``,
trace of its Gram matrix 7, so F = 9 * 7 / 2 = 31.5 before the scales are tuned).
"""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import networkx as nx  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from dpdesign.baselines.comparison import compare, standard_graphs  # noqa: E402
from dpdesign.baselines.oneshot import one_shot, unstable_projector  # noqa: E402
from dpdesign.cli import main  # noqa: E402
from dpdesign.core.errors import DpdesignInputError  # noqa: E402

BASELINE_METHODS = ("huang2012", "nozari2017", "stepsize", "mo_murray2017")


def test_standard_graphs_are_the_promised_ones_and_reproducible():
    graphs = standard_graphs()
    assert list(graphs) == ["petersen", "ring10", "path10", "star10", "complete10", "random50"]
    assert all(g.number_of_nodes() == 10 for name, g in graphs.items() if name != "random50")
    assert graphs["random50"].number_of_nodes() == 50 and nx.is_connected(graphs["random50"])
    assert nx.utils.graphs_equal(graphs["random50"], standard_graphs()["random50"])


def test_compare_table_record_and_figure():
    graphs = {"petersen": nx.petersen_graph(), "star10": nx.star_graph(9)}
    table = compare(graphs, [0.5, 2.0], methods=BASELINE_METHODS, audit_trials=400, rng=1)
    assert len(table) == 2 * 2 * 4
    for g in graphs:
        for eps in (0.5, 2.0):
            assert table.F("nozari2017", g, eps) == pytest.approx(1.0)
            assert table.F("mo_murray2017", g, eps) == 0.0
            assert table.F("huang2012", g, eps) >= 1.0 - 1e-9  # nothing in the Laplace family beats the one-shot
    assert table.audits_consistent
    mo = table.select(method="mo_murray2017")
    assert all(r.audit_lower > 3.0 and np.isinf(r.epsilon) for r in mo)
    record = json.loads(json.dumps(table.to_dict(), allow_nan=False))
    assert record["neighbouring"] == "initial_state" and len(record["rows"]) == len(table)
    assert "<table>" in table._repr_html_() and "huang2012" in table.to_text()
    assert "nozari2017 (first order): F petersen 1, star10 1" in table.summary()
    ax = table.plot()
    assert ax.get_yscale() == "log" and len(ax.get_xticks()) == 2
    plt.close(ax.figure)


def test_compare_refuses_unknown_methods():
    with pytest.raises(DpdesignInputError, match="methods"):
        compare({"p": nx.petersen_graph()}, [1.0], methods=["nozari"], audit_trials=0)


def test_cli_compare_writes_the_table(tmp_path, capsys):
    out = tmp_path / "table.json"
    code = main(["compare", "--graphs", "petersen,path10", "--eps", "1", "--methods", "huang2012,nozari2017",
                 "--audit-trials", "0", "--json", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "initial-state neighbouring" in text and "nozari2017" in text
    rows = json.loads(out.read_text())["rows"]
    assert {r["graph"] for r in rows} == {"petersen", "path10"} and len(rows) == 4


def test_cli_compare_names_a_bad_graph(capsys):
    assert main(["compare", "--graphs", "petersen,hypercube", "--audit-trials", "0"]) == 2
    assert "--graphs" in capsys.readouterr().err


def test_one_shot_of_a_diagonal_plant_with_full_input_reaches_F_one():
    shot = one_shot(np.diag([1.2, 0.5]), np.eye(2), eps_star=0.7, m=2.0, agents=10)
    assert shot.steps == 1 and shot.dimension == 1
    assert shot.F == pytest.approx(1.0, rel=1e-9)
    assert shot.epsilon == pytest.approx(0.7)


def test_one_shot_of_the_double_integrator_against_the_hand_worked_numbers():
    A, B = np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[0.0], [1.0]])
    shot = one_shot(A, B, eps_star=1.0, m=1.0, agents=10)
    assert shot.steps == 2 and shot.dimension == 2
    assert shot.F <= 31.5 + 1e-9  # tuned scales do no worse than equal ones
    # its epsilon, from the equations: the input shift that absorbs each vertex +-e_j
    S = np.linalg.solve(np.array([[1.0, 0.0], [1.0, 1.0]]), A @ A)
    assert np.max(np.abs(S).T @ (1.0 / shot.scale)) == pytest.approx(1.0)
    # and its F from the covariance of z = A^-2 Gamma mean(w), written out
    M = np.array([[-1.0, -2.0], [1.0, 1.0]])
    cov = 2.0 / 10 * M @ np.diag(shot.scale**2) @ M.T
    assert shot.F == pytest.approx(10 * np.trace(cov) / (2 * 2), rel=1e-9)


def test_unstable_projector_is_the_spectral_projector():
    A = np.array([[1.2, 0.3, 0.0], [0.0, 0.5, 0.1], [0.0, 0.0, 1.0]])
    P = unstable_projector(A)
    assert np.allclose(P @ P, P) and np.allclose(A @ P, P @ A)
    assert np.isclose(np.trace(P), 2.0)
    w, V = np.linalg.eig(A)
    keep = np.abs(w) >= 1
    expected = (V[:, keep] @ np.linalg.inv(V)[keep, :]).real
    assert np.allclose(P, expected)
