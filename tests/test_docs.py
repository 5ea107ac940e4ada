"""The README's promises about commands and notebooks stay true, and the repository cites what it contains."""

import importlib.util
import json
import re
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]


def _tool(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _readme_commands() -> list[str]:
    block = re.search(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(), re.S).group(1)
    return [line for line in block.splitlines() if line and not line.startswith("#")]


def test_ci_runs_the_readme_test_command():
    install, tests = _readme_commands()[:2]
    assert install == "python -m pip install . && dpdesign demo"
    test_command = tests.split("&& ", 1)[1]
    assert test_command in (ROOT / ".ci" / "run").read_text()


def test_every_notebook_is_linked_and_carries_the_outputs_of_its_source():
    """Committed outputs come from one full run of the committed source (tools/run_notebooks.py)."""
    readme = (ROOT / "README.md").read_text()
    run_notebooks = _tool("run_notebooks")
    notebooks = sorted((ROOT / "notebooks").glob("*.ipynb"))
    assert len(notebooks) >= 3
    for path in notebooks:
        assert f"(notebooks/{path.name})" in readme, f"README does not link {path.name}"
        nb = json.loads(path.read_text())
        cells = nb["cells"]
        code = [c for c in cells if c["cell_type"] == "code"]
        assert sum(c["cell_type"] == "markdown" for c in cells) >= len(code) // 2, f"{path.name} needs prose between cells"
        stale = run_notebooks.problems(nb, path.name)
        assert not stale, "; ".join(stale) + ". Regenerate with: python tools/run_notebooks.py"


def test_notebooks_with_figures_commit_them():
    for path in sorted((ROOT / "notebooks").glob("0[1-3]_*.ipynb")):
        outputs = [o for c in json.loads(path.read_text())["cells"] for o in c.get("outputs", [])]
        assert any("image/png" in o.get("data", {}) for o in outputs), f"{path.name} has no committed figure"


def test_run_notebooks_detects_stale_outputs():
    run_notebooks = _tool("run_notebooks")
    source = "print(1)"
    cell = {"cell_type": "code", "execution_count": 1, "source": [source], "outputs": [{"output_type": "stream", "text": ["1\n"]}],
            "metadata": {"dpdesign": {"source_sha256": run_notebooks.source_hash(source)}}}
    assert run_notebooks.problems({"cells": [cell]}) == []
    edited = {**cell, "source": ["print(2)"]}
    assert "changed since" in run_notebooks.problems({"cells": [edited]})[0]
    skipped = {**cell, "execution_count": 2}
    assert "execution counts" in run_notebooks.problems({"cells": [skipped]})[0]


def test_no_raw_labels():
    """No raw LaTeX label and no reference outside the repository: python tools/rename_labels.py --check."""
    rename = _tool("rename_labels")
    found = [hit for f in rename.iter_files([ROOT / p for p in rename.DEFAULT_PATHS]) for hit in rename.check_file(f)]
    assert not found, "\n".join(found[:40]) + "\nFix with: python tools/rename_labels.py --rewrite"
