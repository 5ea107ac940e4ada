import json
import subprocess
import sys

from dpdesign.cli import main


def test_help_documents_every_bench_option(capsys):
    try:
        main(["bench", "--help"])
    except SystemExit as exc:
        assert exc.code == 0
    out = capsys.readouterr().out
    for option in ("--systems", "--seed", "--n", "--agents", "--graph", "--observer", "--eps-star", "--c",
                   "--methods", "--verify", "--jobs", "--json", "--csv", "--no-progress"):
        assert option in out


def test_bench_reproducible_records(tmp_path):
    paths = [tmp_path / "a.json", tmp_path / "b.json"]
    for p in paths:
        assert main(["bench", "--systems", "3", "--seed", "4", "--no-progress", "--json", str(p)]) == 0
    a, b = (json.loads(p.read_text()) for p in paths)
    strip = lambda recs: [{k: v for k, v in r.items() if k != "seconds"} for r in recs]
    assert strip(a["records"]) == strip(b["records"])
    keys = {"n", "r", "q", "agents", "graph", "method", "success", "reason", "epsilon", "rate", "seconds"}
    assert keys <= set(a["records"][0])
    assert set(a["summary"]) == {"auto", "paper"}


def test_module_entry_point_errors_cleanly():
    out = subprocess.run([sys.executable, "-m", "dpdesign", "demo", "--eps-star", "-1", "--no-verify"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "eps_star" in out.stderr and "Traceback" not in out.stderr
