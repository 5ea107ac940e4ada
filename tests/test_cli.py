import json
import subprocess
import sys

from dpdesign.cli import main


def test_module_entry_point_errors_cleanly():
    out = subprocess.run([sys.executable, "-m", "dpdesign", "demo", "--eps-star", "-1", "--no-verify"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "eps_star" in out.stderr and "Traceback" not in out.stderr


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
