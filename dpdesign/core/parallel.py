"""Running independent tasks on any executor, with randomness that does not depend on it.

dpdesign splits Monte Carlo trials, benchmark systems and trade-off points into tasks.
Each task gets its own child of ``numpy.random.SeedSequence(seed).spawn(n)``, so a
result is the same whether the tasks run serially, in a ``ProcessPoolExecutor``, under
``mpi4py.futures.MPIPoolExecutor`` or on a Dask cluster.  Only ``submit`` is used, so
any :class:`concurrent.futures.Executor` fits; a raw ``dask.distributed.Client`` is
turned into its compliant executor (``client.get_executor()``), because the futures a
``Client`` returns are not accepted by ``concurrent.futures.wait``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any, TypeVar

import numpy as np

from dpdesign.core.errors import DpdesignInputError, explain

__all__ = ["as_executor", "run_tasks", "spawn_seeds"]

T = TypeVar("T")


def as_executor(executor: Any) -> Any | None:
    """Return None (serial, in process) or an object with a ``submit`` method.

    Parameters
    ----------
    executor : None, a :class:`concurrent.futures.Executor` (or anything with ``submit``),
        or a ``dask.distributed.Client``.

    Raises
    ------
    DpdesignInputError
        When ``executor`` is none of these.
    """
    if executor is None:
        return None
    if type(executor).__name__ == "Client" and hasattr(executor, "get_executor"):
        return executor.get_executor()
    if callable(getattr(executor, "submit", None)):
        return executor
    raise DpdesignInputError(
        explain("executor", "None, a concurrent.futures.Executor or a dask.distributed.Client", type(executor).__name__,
                "Pass e.g. concurrent.futures.ProcessPoolExecutor(2), or dask.distributed.Client(address).")
    )


def run_tasks(fn: Callable[..., T], arguments: Iterable[Sequence[Any]], executor: Any = None) -> list[T]:
    """``[fn(*args) for args in arguments]``, in order, serially or on ``executor``.

    ``fn`` and its arguments must be picklable for a process or cluster executor
    (module-level functions, arrays, frozen dataclasses).
    """
    pool = as_executor(executor)
    arguments = list(arguments)
    if pool is None:
        return [fn(*args) for args in arguments]
    futures = []
    for args in arguments:
        future = pool.submit(fn, *args)
        if not callable(getattr(future, "result", None)):
            raise DpdesignInputError(explain(
                "executor", "an executor whose submit returns a future (an object with a result() method)",
                f"{type(pool).__name__}.submit returned {type(future).__name__}",
                "Pass a concurrent.futures.Executor (e.g. ThreadPoolExecutor(2)) or a dask.distributed.Client."))
        futures.append(future)
    return [future.result() for future in futures]


def spawn_seeds(rng: Any, n: int) -> list[np.random.SeedSequence]:
    """``n`` independent child seeds of the user's seed (None, int, SeedSequence or Generator).

    A Generator contributes one draw of entropy, so passing the same Generator state
    gives the same children.
    """
    if isinstance(rng, np.random.SeedSequence):
        root = rng
    elif isinstance(rng, np.random.Generator):
        root = np.random.SeedSequence(int(rng.integers(2**63)))
    elif rng is None or (isinstance(rng, (int, np.integer)) and not isinstance(rng, bool) and rng >= 0):
        root = np.random.SeedSequence(rng)
    else:
        raise DpdesignInputError(explain("rng", "None, a non-negative int, a SeedSequence or a numpy Generator", repr(rng)[:60],
                                         "Pass rng=0 or rng=np.random.default_rng(0)."))
    return root.spawn(int(n))
