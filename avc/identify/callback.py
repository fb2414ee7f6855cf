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


class IterationMonitor(ca.Callback):
    """IPOPT iteration callback: keeps the best feasible iterate and may stop the solve.

    CasADi calls it after every iteration with the solver's outputs (``x``,
    ``f``, ``g``, ...).  It keeps the lowest objective among the iterates
    that satisfy the constraints (to ``1e-8``), with its history over those
    feasible iterates, and asks IPOPT to stop (``User_Requested_Stop``) when
    ``stop(monitor)`` returns True after a feasible iterate.

    Parameters
    ----------
    n_x, n_g : int
        Numbers of variables and constraints of the NLP.
    """

    def __init__(self, n_x, n_g):
        ca.Callback.__init__(self)
        self._n = {"x": n_x, "lam_x": n_x, "g": n_g, "lam_g": n_g, "f": 1}
        self.construct("tfest_monitor", {})
        self.reset()

    def reset(self, lbg=None, ubg=None, stop=None):
        """Forget the last solve; ``stop`` decides after each iteration."""
        n_g = self._n["g"]
        self._lbg = np.full(n_g, -np.inf) if lbg is None else np.asarray(lbg, float)
        self._ubg = np.full(n_g, np.inf) if ubg is None else np.asarray(ubg, float)
        self._stop = stop
        self.best_f, self.best_x, self.history, self.stopped = np.inf, None, [], False

    def decreased(self, window):
        """Relative decrease of the best objective over the last ``window`` iterations."""
        h = self.history
        if len(h) <= window or not np.isfinite(h[-window - 1]):
            return np.inf
        return (h[-window - 1] - h[-1]) / max(abs(h[-1]), 1e-300)

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = self._n.get(ca.nlpsol_out(i))
        return ca.Sparsity(0, 0) if n is None else ca.Sparsity.dense(n, 1)

    def has_eval_buffer(self):
        return True

    def eval_buffer(self, args, results):
        """Record the iterate (``args``: x, f, g, ...); ``results[0]`` non-zero stops IPOPT."""
        f = float(np.frombuffer(args[1], dtype=float)[0])
        g = np.frombuffer(args[2], dtype=float) if self._lbg.size else self._lbg
        tol = 1e-8 * np.maximum(1.0, np.abs(g))
        stop = False
        if np.isfinite(f) and np.all(g >= self._lbg - tol) and np.all(g <= self._ubg + tol):
            if f < self.best_f:
                self.best_f, self.best_x = f, np.frombuffer(args[0], dtype=float).copy()
            self.history.append(self.best_f)
            stop = self.stopped = bool(self._stop is not None and self._stop(self))
        np.frombuffer(results[0], dtype=float)[:] = float(stop)
        return 0
