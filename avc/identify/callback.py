"""CasADi functions evaluated by numpy code (``casadi.Callback``).

Imported only when a fit runs (it imports casadi).  The refinement's
residual, gradient and Gauss-Newton Hessian are whole-array numpy
expressions; wrapping them as CasADi functions lets IPOPT (through
``casadi.nlpsol``) call them without a symbolic graph whose construction
would grow with the number of frequency points.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


class NumpyFunction(ca.Callback):
    """A CasADi function ``fn(*inputs) -> outputs`` over dense column inputs.

    Parameters
    ----------
    name : str
    fn : callable
        Takes one 1-D numpy array per input, returns one array per output
        (the output's non-zeros in column-major order, or a dense array of the
        output's shape).
    sizes_in : sequence of int
        Length of each input.
    sparsity_out : sequence of casadi.Sparsity
        Pattern of each output.
    """

    def __init__(self, name, fn, sizes_in, sparsity_out):
        ca.Callback.__init__(self)
        self._fn, self._sizes_in, self._sparsity_out = fn, list(sizes_in), list(sparsity_out)
        self.construct(name, {})

    def get_n_in(self):
        return len(self._sizes_in)

    def get_n_out(self):
        return len(self._sparsity_out)

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self._sizes_in[i], 1)

    def get_sparsity_out(self, i):
        return self._sparsity_out[i]

    def has_eval_buffer(self):
        return True

    def eval_buffer(self, args, results):
        """Evaluate on CasADi's own memory; a missing input is zero, a missing output unwanted."""
        values = self._fn(*[np.zeros(n) if a is None else np.frombuffer(a, dtype=float)
                            for a, n in zip(args, self._sizes_in)])
        for out, value in zip(results, values):
            if out is not None:
                np.frombuffer(out, dtype=float)[:] = np.ravel(value, order="F")
        return 0


def upper_nonzeros(n):
    """Function returning the upper-triangle non-zeros of an n x n matrix in CasADi's order.

    CasADi stores ``Sparsity.upper(n)`` column by column: column ``j`` holds
    rows ``0..j``, i.e. row ``j`` of the transpose's lower triangle.
    """
    rows, cols = np.tril_indices(n)
    return lambda matrix: matrix.T[rows, cols]
