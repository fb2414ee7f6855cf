"""Thread control in one place: the BLAS and OpenMP threads of sparse factorisations and solves.

SuperLU calls BLAS on every supernode and MKL PARDISO runs OpenMP threads; with the libraries'
default thread counts (one per core) a single sparse factorisation on a loaded 2-core machine can
run 20-30x slower than on one thread, because the threads spin against each other and against the
other processes.  avc therefore runs its sparse factorisations and solves on **one thread** unless
the user asks for more:

* the environment variable ``AVC_THREADS`` (a positive integer, or ``default`` for the libraries'
  own choice),
* the option ``avc --threads N`` of every command (it sets the same value), or
* :func:`set_threads` in a script.

:func:`limited` applies the count to every BLAS and OpenMP library loaded in the process
(through threadpoolctl) for the duration of a ``with`` block; nested blocks cost nothing, so the
heavy functions (factorisations, frequency sweeps, time integration, modal solves) each wear it and
a script never has to.  Dask workers of :mod:`avc.parallel` run their items under the same count.
"""

from __future__ import annotations

import os
import sys
import threading
from contextlib import contextmanager
from functools import wraps

from avc.errors import InvalidRequestError

#: Environment variable that sets the thread count (``default``: the libraries' own choice).
ENV = "AVC_THREADS"

_requested: int | None = None        # set_threads(); None: from the environment
_local = threading.local()          # .key: libraries limited by the innermost active block
_controller = {"key": None, "obj": None}


def _parse(value, source) -> int:
    text = str(value).strip().lower()
    if text in ("default", "auto", "0"):
        return 0
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 1:
        raise InvalidRequestError(f"expected a positive number of threads or 'default', got {value!r}",
                                  key=source)
    return n


def set_threads(n, source: str = "threads"):
    """Use ``n`` threads (a positive integer, or ``"default"``) in factorisations and solves;
    ``None`` returns to the environment variable ``AVC_THREADS`` (one thread when unset).
    Returns the previous setting (for a later ``set_threads(previous)``)."""
    global _requested
    previous = _requested
    _requested = None if n is None else _parse(n, source)
    return previous


def threads() -> int:
    """The thread count in force: 0 means the libraries' own default."""
    if _requested is not None:
        return _requested
    value = os.environ.get(ENV)
    return 1 if value is None or not value.strip() else _parse(value, ENV)


def _libraries_key() -> tuple:
    # the native libraries that own thread pools load with these modules; a controller built before
    # one of them was imported would not see its pool
    return tuple(name in sys.modules for name in ("numpy", "scipy.linalg", "scipy.sparse.linalg",
                                                  "avc.cuf.pardiso"))


def _get_controller():
    key = _libraries_key()
    if _controller["key"] != key:
        from threadpoolctl import ThreadpoolController
        _controller["obj"], _controller["key"] = ThreadpoolController(), key
    return _controller["obj"]


@contextmanager
def limited(n: int | None = None):
    """Run the block with ``n`` (default :func:`threads`) BLAS/OpenMP threads.

    Re-entrant: a nested block costs a dictionary look-up, unless a library with a thread pool
    was loaded since the outer block began; then the new pool is limited too.
    """
    n = threads() if n is None else n
    key = _libraries_key()
    outer = getattr(_local, "key", None)
    if n == 0 or outer == key:
        yield
        return
    _local.key = key
    try:
        with _get_controller().limit(limits=n):
            yield
    finally:
        _local.key = outer


def single(fn):
    """Decorator: run ``fn`` under :func:`limited`."""
    @wraps(fn)
    def wrapper(*args, **kwargs):
        with limited():
            return fn(*args, **kwargs)
    return wrapper
