"""Import hygiene: what ``import dpdesign`` and ``dpdesign --help`` load, the layer contract, no import cycles.

Each check that loads modules runs in a fresh interpreter (``sys.modules`` of the test
process already holds everything), with this checkout first on ``sys.path``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Packages that cost seconds to import and that neither the package nor its command line needs up front.
HEAVY = ("control", "matplotlib", "clarabel")
LINT_IMPORTS = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))


def _run(args: list[str], *, path: Path = ROOT, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(path)}
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=300, check=False)


def _loaded_after(code: str) -> list[str]:
    """Top-level names of the modules loaded in a fresh interpreter after running ``code``."""
    probe = f"import json, sys\n{code}\nprint(json.dumps(sorted(sys.modules)))"
    done = _run([sys.executable, "-c", probe])
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def _heavy(modules: list[str]) -> list[str]:
    return [m for m in modules if m.split(".")[0] in HEAVY]


def test_the_probe_sees_this_checkout_and_the_heavy_packages():
    """The probe is not vacuous: it imports this checkout's dpdesign, and it does see a heavy package when one is loaded."""
    done = _run([sys.executable, "-c", "import dpdesign; print(dpdesign.__file__)"])
    assert Path(done.stdout.strip()).resolve() == ROOT / "dpdesign" / "__init__.py"
    assert "clarabel" in _heavy(_loaded_after("import clarabel"))


def test_import_dpdesign_loads_no_heavy_package():
    assert _heavy(_loaded_after("import dpdesign")) == []


def test_the_whole_public_api_loads_no_heavy_package():
    """Reading every public name imports the design, analysis and trade-off modules: still none of the three."""
    loaded = _loaded_after("import dpdesign\nfor name in dpdesign.__all__:\n    getattr(dpdesign, name)")
    assert _heavy(loaded) == []
    assert {"dpdesign.design.api", "dpdesign.analysis.verification", "dpdesign.tradeoff"} <= set(loaded)


def test_every_public_name_comes_from_the_module_that_defines_it():
    import dpdesign

    assert sorted(dpdesign._HOME) == sorted(dpdesign.__all__)
    for name in dpdesign.__all__:
        value = getattr(dpdesign, name)
        assert getattr(sys.modules[dpdesign._HOME[name]], name) is value
    declared = re.search(r'^version = "([^"]+)"', (ROOT / "pyproject.toml").read_text(), re.MULTILINE)
    assert declared is not None and dpdesign.__version__ == declared.group(1)
    with pytest.raises(AttributeError):
        dpdesign.no_such_name  # noqa: B018 - the attribute access is the test


@pytest.mark.parametrize("argv", [["--help"], ["demo", "--help"], ["tradeoff", "--help"], ["bench", "--help"], ["--version"]])
def test_help_builds_the_parser_without_the_design_stack(argv):
    """``dpdesign ... --help`` exits 0 having loaded no heavy package and no design, analysis or synthesis module."""
    code = f"import dpdesign.cli\ntry:\n    dpdesign.cli.main({argv!r})\nexcept SystemExit as exc:\n    assert exc.code in (0, None), exc.code"
    loaded = _loaded_after(code)
    assert _heavy(loaded) == []
    stack = [m for m in loaded if m.startswith(("dpdesign.design", "dpdesign.analysis", "dpdesign.synthesis", "scipy"))]
    assert stack == []


@pytest.mark.parametrize("argv", [["--help"], ["bench", "--help"], ["demo", "--help"]])
def test_python_m_dpdesign_help_under_importtime(argv):
    """The real entry point: exit 0, usage printed, and ``-X importtime`` (one line per module loaded) names no heavy
    package and not numpy: the parser (bench's included) is the standard library and dpdesign.core alone."""
    done = _run([sys.executable, "-X", "importtime", "-m", "dpdesign", *argv])
    assert done.returncode == 0, done.stderr
    assert "usage: dpdesign" in done.stdout and ("demo" in done.stdout or argv[0] != "--help")
    lines = [line for line in done.stderr.splitlines() if line.startswith("import time:")]
    names = [line.rsplit("|", 1)[1].strip() for line in lines[1:]]
    assert "dpdesign.cli" in names
    assert _heavy(names) == []
    assert [n for n in names if n.split(".")[0] == "numpy"] == []
    assert "numpy" in _loaded_after("import numpy")  # the probe would see it


def test_dir_of_the_package_is_its_public_names_and_subpackages():
    """``dir(dpdesign)``: ``__all__`` and the subpackages and public modules on disk, no helper (Any, importlib, ...)."""
    import dpdesign

    on_disk = {p.stem for p in (ROOT / "dpdesign").iterdir()
               if not p.name.startswith("_") and (p.suffix == ".py" or (p / "__init__.py").exists())}
    assert set(dir(dpdesign)) == set(dpdesign.__all__) | on_disk
    assert not {"Any", "TYPE_CHECKING", "annotations", "importlib"} & set(dir(dpdesign))
    for name in on_disk:  # every name dir lists can be read
        assert getattr(dpdesign, name).__name__ == f"dpdesign.{name}"


def test_bench_choices_at_the_door_are_the_bench_constants():
    """The command line's numpy-free copies of dpdesign.bench's METHODS and GRAPHS are the same tuples."""
    from dpdesign import bench, cli

    assert cli.BENCH_METHODS == bench.METHODS and cli.BENCH_GRAPHS == bench.GRAPHS


# --------------------------------------------------------------------------- the layer contract


def _lint(cwd: Path) -> subprocess.CompletedProcess:
    return _run([LINT_IMPORTS, "--no-cache"], path=cwd, cwd=cwd)


def test_layer_contract_holds_on_this_tree():
    done = _lint(ROOT)
    assert done.returncode == 0, done.stdout + done.stderr


def test_layer_contract_catches_an_upward_import_inside_a_function(tmp_path):
    """A function-level import from core up to analysis in a copy of the package breaks the contract, named."""
    shutil.copytree(ROOT / "dpdesign", tmp_path / "dpdesign", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    linalg = tmp_path / "dpdesign" / "core" / "linalg.py"
    linalg.write_text(linalg.read_text() + "\n\ndef _upward():\n    from dpdesign.analysis import simulation\n\n    return simulation\n")
    done = _lint(tmp_path)
    assert done.returncode != 0
    assert "dpdesign.core.linalg -> dpdesign.analysis.simulation" in done.stdout, done.stdout


# --------------------------------------------------------------------------- no import cycles


_CYCLES = """
import importlib.util, json
import grimp, networkx as nx
graph = grimp.build_graph("dpdesign", exclude_type_checking_imports=True, cache_dir=None)
edges = nx.DiGraph()
for module in graph.modules:
    edges.add_node(module)
    edges.add_edges_from((module, imported) for imported in graph.find_modules_directly_imported_by(module))
print(importlib.util.find_spec("dpdesign").origin)
print(json.dumps(sorted(sorted(scc) for scc in nx.strongly_connected_components(edges) if len(scc) >= 2)))
"""


def _cycles(path: Path) -> list[list[str]]:
    """Strongly connected sets of two or more dpdesign modules in the package under ``path`` (grimp reads function bodies)."""
    done = _run([sys.executable, "-c", _CYCLES], path=path, cwd=path)
    assert done.returncode == 0, done.stderr
    where, found = done.stdout.strip().splitlines()[-2:]
    assert Path(where).resolve() == (path / "dpdesign" / "__init__.py").resolve()
    return json.loads(found)


def test_no_import_cycle_between_dpdesign_modules():
    """No strongly connected set of two or more modules, counting imports inside functions (not ``if TYPE_CHECKING:``)."""
    cycles = _cycles(ROOT)
    assert cycles == [], cycles


def test_the_cycle_check_sees_a_cycle_through_a_function_level_import(tmp_path):
    """In a copy where core.errors imports core.validation inside a function (validation imports errors), that pair is found.

    An import under ``if TYPE_CHECKING:`` that would close another cycle is left out, as the contract says.
    """
    shutil.copytree(ROOT / "dpdesign", tmp_path / "dpdesign", ignore=shutil.ignore_patterns("__pycache__"))
    errors = tmp_path / "dpdesign" / "core" / "errors.py"
    errors.write_text(errors.read_text() + "\n\ndef _cyclic():\n    from dpdesign.core import validation\n\n    return validation\n")
    linalg = tmp_path / "dpdesign" / "core" / "linalg.py"
    linalg.write_text(linalg.read_text() + "\n\nfrom typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n    from dpdesign.core import validation\n")
    validation = tmp_path / "dpdesign" / "core" / "validation.py"
    validation.write_text(validation.read_text() + "\n\ndef _back():\n    from dpdesign.core import linalg\n\n    return linalg\n")
    found = [cycle for cycle in _cycles(tmp_path) if any(m.startswith("dpdesign.core.") for m in cycle)]
    assert found == [["dpdesign.core.errors", "dpdesign.core.validation"]]
