"""Thread control, in one place: dense linear algebra on small matrices runs on one BLAS thread.

The design's eigen-decompositions and the analysis's SVDs are of matrices of a few hundred rows at
most: a second BLAS thread gains nothing there, and on a machine shared with other jobs the
threads wait for each other (an 80 x 80 SVD took 0.5 s with two OpenBLAS threads under load,
3 ms with one). :func:`one_blas_thread` limits BLAS to one thread inside a ``with`` block, through
threadpoolctl (which changes the limit of the BLAS libraries actually loaded, whatever they are).

References
----------
threadpoolctl documentation, ``threadpool_limits``.
"""

from __future__ import annotations

import contextlib


@contextlib.contextmanager
def one_blas_thread():
    """Run the block with one BLAS thread (the previous limits are restored afterwards)."""
    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=1, user_api="blas"):
        yield
