#!/usr/bin/env python
"""Execute the notebooks in place so that their committed outputs are today's.

    python tools/run_notebooks.py                 # run every notebooks/*.ipynb, write outputs in place
    python tools/run_notebooks.py notebooks/01_full_order_example1.ipynb
    python tools/run_notebooks.py --check         # exit 1 if some notebook's outputs are missing or stale

Each code cell is run top to bottom in a fresh kernel (nbclient), with the repository on
``PYTHONPATH``; the SHA-256 of each code cell's source is stored in the cell's metadata
(``dpdesign.source_sha256``) so a test can tell that the committed outputs were produced
by the source that is committed (``--check``; ``tests/test_docs.py`` does the same).
Timing metadata is not recorded, so a re-run changes a file only where an output changed.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KEY = "dpdesign"


def source_hash(source: str) -> str:
    """SHA-256 of a cell's source, as stored in its metadata."""
    return hashlib.sha256(source.encode("utf-8")).hexdigest()


def problems(nb: dict, name: str = "notebook") -> list[str]:
    """Why a notebook's committed outputs are not those of a full run of its current source ([] if they are).

    Parameters
    ----------
    nb : dict
        The notebook as JSON (``json.load`` or ``nbformat.read``).
    name : str
        Used in the messages.

    Returns
    -------
    list of str
    """
    found = []
    code = [c for c in nb.get("cells", []) if c.get("cell_type") == "code"]
    counts = [c.get("execution_count") for c in code]
    if counts != list(range(1, len(code) + 1)):
        found.append(f"{name}: execution counts {counts} are not 1..{len(code)} in order (not one full run)")
    for k, cell in enumerate(code):
        source = "".join(cell.get("source", []))
        stored = cell.get("metadata", {}).get(KEY, {}).get("source_sha256")
        if stored != source_hash(source):
            found.append(f"{name}: code cell {k + 1} changed since its outputs were made")
        for out in cell.get("outputs", []):
            if out.get("output_type") == "error":
                found.append(f"{name}: code cell {k + 1} ends in {out.get('ename')}")
    if not any(c.get("outputs") for c in code):
        found.append(f"{name}: no outputs committed")
    return found


def run(path: Path, timeout: int = 900) -> float:
    """Execute one notebook in place; returns the seconds it took."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    env_path = os.environ.get("PYTHONPATH", "")
    os.environ["PYTHONPATH"] = str(ROOT) + (os.pathsep + env_path if env_path else "")
    os.environ.setdefault("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    start = time.perf_counter()
    client = NotebookClient(nb, timeout=timeout, kernel_name="python3", record_timing=False,
                            resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.metadata[KEY] = {"source_sha256": source_hash(cell.source)}
            cell.metadata.pop("execution", None)
    nb.metadata.pop("widgets", None)
    nbformat.write(nb, path)
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paths", nargs="*", help="notebooks (default: notebooks/*.ipynb)")
    parser.add_argument("--check", action="store_true", help="only check that the committed outputs are current")
    parser.add_argument("--timeout", type=int, default=900, help="seconds per cell (default 900)")
    args = parser.parse_args(argv)
    paths = [Path(p) for p in args.paths] or sorted((ROOT / "notebooks").glob("*.ipynb"))
    if args.check:
        import json

        found = [msg for p in paths for msg in problems(json.loads(p.read_text(encoding="utf-8")), p.name)]
        print("\n".join(found) or f"{len(paths)} notebooks carry the outputs of their current source")
        return 1 if found else 0
    for p in paths:
        print(f"{p.name}: ran in {run(p, args.timeout):.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
