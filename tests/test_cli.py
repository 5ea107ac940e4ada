import json
import subprocess
import sys

import pytest

from dpdesign.cli import main


@pytest.mark.parametrize("argv, option", [(["demo", "--eps-star", "-1"], "--eps-star"), (["demo", "--trials", "0"], "--trials"),
                                          (["demo", "--eps-star", "nan"], "--eps-star"), (["example2", "--seed", "-3"], "--seed")])
def test_module_entry_point_errors_cleanly(argv, option):
    """Bad options fail before any output, with exit code 2 and the option's name."""
    out = subprocess.run([sys.executable, "-m", "dpdesign", *argv], capture_output=True, text=True)
    assert out.returncode == 2 and option in out.stderr and "Traceback" not in out.stderr
    assert out.stdout == ""


def test_example2_prints_a_verdict(capsys):
    assert main(["example2"]) == 0
    out = capsys.readouterr().out
    verdict = [line for line in out.splitlines() if line.startswith("Verdict:")]
    # Example 2's Lbar terms are small: the sound value (4.625) stays below the paper's claim (4.648)
    assert len(verdict) == 1 and "claim holds" in verdict[0] and "4.4" in verdict[0]


def test_demo_unwritable_figures_folder(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["demo", "--trials", "20", "--figures", str(blocker / "sub")]) == 2
    assert "--figures" in capsys.readouterr().err


def test_tradeoff_from_a_system_file(tmp_path, capsys):
    import networkx as nx
    import numpy as np

    from dpdesign.examples import example1

    ex = example1()
    path = tmp_path / "sys.npz"
    np.savez(path, A=ex.A, B=ex.B, C=ex.C, adjacency=nx.to_numpy_array(ex.graph))
    out = tmp_path / "t.json"
    assert main(["tradeoff", "--system", str(path), "--eps", "1:10:3", "--methods", "auto,riccati", "--json", str(out),
                 "--no-progress"]) == 0
    data = json.loads(out.read_text())
    assert set(data["rate"]["rate"]) == {"auto", "riccati"} and len(data["rate"]["eps_star"]) == 3
    amp = np.array(data["amplitude"]["amplitude"])
    # c * eps* is constant along each decay (epsilon is proportional to 1/c)
    assert np.allclose(amp * np.array(data["amplitude"]["eps_star"]), (amp * np.array(data["amplitude"]["eps_star"]))[:, :1])
    assert "auto rate" in capsys.readouterr().out


def test_tradeoff_bad_input_is_named(tmp_path, capsys):
    assert main(["tradeoff", "--eps", "5:1"]) == 2
    assert "--eps" in capsys.readouterr().err
    bad = tmp_path / "bad.npz"
    import numpy as np

    np.savez(bad, A=np.eye(2))
    assert main(["tradeoff", "--system", str(bad)]) == 2
    assert "missing ['B', 'C', 'adjacency']" in capsys.readouterr().err


def test_demo_takes_the_noise_amplitude_its_infeasible_message_names(capsys):
    """--eps-star 0.01 fails at c = 1.2 and names the c that would do; demo --c takes it, and --help states the defaults."""
    assert main(["demo", "--eps-star", "0.01", "--no-verify"]) == 2
    err = capsys.readouterr().err
    import re
    need = float(re.search(r"Raise c above ([0-9.]+)", err).group(1))
    assert main(["demo", "--eps-star", "0.01", "--c", f"{1.5 * need:g}", "--no-verify"]) == 0
    out = capsys.readouterr().out
    assert f"c={1.5 * need:g}" in out and "certified: yes" in out.split("2. design_gains")[1]
    with pytest.raises(SystemExit):
        main(["demo", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "--c" in help_text and "(default 1.2" in help_text and "simulation (default 0)" in help_text
