"""One helper for every sweep: dask.distributed, local by default, a cluster on request.

    from avc.parallel import sweep
    results = sweep(f1_of_thickness, [0.9e-3, 1.0e-3, 1.1e-3], n_workers=2)

``sweep`` maps a picklable function over items and returns the results in
the items' order, with a progress bar (tqdm) while they arrive, by the rule of
:mod:`avc.progress` (``progress=None``: when stderr is a terminal; ``AVC_QUIET=1``
silences it).  With
``scheduler="tcp://host:8786"`` it runs on that cluster; otherwise it starts a
local cluster of ``n_workers`` processes (one thread each: the FEM's sparse
solvers and BLAS are not thread-parallel in a useful way on 2 cores) and
shuts it down afterwards.  Every item runs with the caller's BLAS thread count
(:func:`avc.threads.threads`: one unless the user asked for more).  ``n_workers=0`` runs in this process (debugging).
A failed item raises a :class:`SweepError` naming it, after the others were
cancelled; it is also a :class:`~avc.errors.UserError` or a
:class:`~avc.errors.NumericalError` when the item failed with one, so the
CLI reports it with the right exit status.
"""

from __future__ import annotations

import os

from avc.errors import AvcError, NumericalError, UserError
from avc.threads import limited, threads


class SweepError(AvcError):
    """An item of a sweep failed."""


class SweepUserError(SweepError, UserError):
    """An item of a sweep failed on bad input."""


class SweepNumericalError(SweepError, NumericalError):
    """An item of a sweep failed numerically."""


def sweep(fn, items, *, scheduler: str | None = None, n_workers: int | None = None,
          progress: bool | None = None, desc: str = "sweep") -> list:
    """``[fn(item) for item in items]`` through dask.distributed (see the module docstring)."""
    items = list(items)
    n_threads = threads()
    if n_workers == 0 and scheduler is None:
        return [_call(fn, i, item, n_threads) for i, item in enumerate(_progress(items, progress, desc))]
    from dask.distributed import Client, LocalCluster, as_completed
    cluster = None
    if scheduler is None:
        n = n_workers or max(1, min(len(items), os.cpu_count() or 1))
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=40)
    client = Client(scheduler if scheduler else cluster)
    try:
        futures = [client.submit(_call, fn, i, item, n_threads, pure=False) for i, item in enumerate(items)]
        index = {f.key: i for i, f in enumerate(futures)}
        results = [None] * len(items)
        done = as_completed(futures)
        for fut in _progress(done, progress, desc, total=len(items)):
            if fut.status == "error":
                exc = fut.exception()
                for other in futures:
                    other.cancel()
                raise exc
            results[index[fut.key]] = fut.result()
        return results
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _call(fn, i, item, n_threads=1):
    """``fn(item)`` with the caller's thread count (:mod:`avc.threads`), the failure named."""
    try:
        with limited(n_threads):
            return fn(item)
    except Exception as exc:      # noqa: BLE001 - re-raised with the failing item named
        kind = (SweepUserError if isinstance(exc, UserError) else
                SweepNumericalError if isinstance(exc, NumericalError) else SweepError)
        raise kind(f"sweep item {i} ({item!r}) failed: {type(exc).__name__}: {exc}") from exc


def _progress(iterable, progress, desc, total=None):
    from avc.progress import bar
    return bar(iterable, desc=desc, total=total, unit="item", progress=progress, leave=False)
