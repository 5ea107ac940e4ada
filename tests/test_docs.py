"""The README's promises about commands and notebooks stay true."""

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _readme_commands() -> list[str]:
    block = re.search(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(), re.S).group(1)
    return [line for line in block.splitlines() if line and not line.startswith("#")]


def test_ci_runs_the_readme_test_command():
    install, tests = _readme_commands()[:2]
    assert install == "python -m pip install . && dpdesign demo"
    test_command = tests.split("&& ", 1)[1]
    assert test_command in (ROOT / ".ci" / "run").read_text()


def test_every_notebook_is_linked_and_stripped():
    readme = (ROOT / "README.md").read_text()
    notebooks = sorted((ROOT / "notebooks").glob("*.ipynb"))
    assert len(notebooks) >= 3
    for path in notebooks:
        assert f"(notebooks/{path.name})" in readme, f"README does not link {path.name}"
        cells = json.loads(path.read_text())["cells"]
        code = [c for c in cells if c["cell_type"] == "code"]
        assert all(not c.get("outputs") for c in code), f"{path.name} has committed outputs"
        assert sum(c["cell_type"] == "markdown" for c in cells) >= len(code) // 2, f"{path.name} needs prose between cells"
