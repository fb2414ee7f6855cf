"""Closed-loop eigenvalue functions for CasADi, with exact first derivatives.

:func:`spectrum_callback` wraps ``z -> [f_1(lambda_1(z)), ..., f_m(lambda_m(z))]`` where
``M(z)`` is a closed-loop matrix (continuous or sampled, :mod:`avc.tuning.loops`), the
``lambda_i`` are eigenvalues picked by a rule (the one that participates most in a mode's states,
the rightmost one, the largest in modulus) and ``f_i`` is a damping ratio, a decay rate, a real
part or a modulus. The derivative of a simple eigenvalue is ``d lambda = w^H dM v / (w^H v)``
(left and right eigenvectors ``w``, ``v``), with ``dM`` the exact derivative of the matrix along
each variable; the chain rule through ``f`` is closed form. One eigen-decomposition serves the
values and the Jacobian of a point (cached).

References
----------
Wilkinson, J. H. (1965). The Algebraic Eigenvalue Problem, Section 2.8.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from avc.tuning.loops import participation


def value_and_grad(kind, lam, scale=1.0, ts=None):
    """``f(lambda)`` and ``(df/dRe, df/dIm)`` for ``kind`` in ``zeta``, ``decay``, ``real``, ``modulus``,
    ``logmod`` (``ln|lambda| / ts``)."""
    if kind == "modulus":
        r = abs(lam)
        return r / scale, (lam.real / r / scale, lam.imag / r / scale)
    if kind == "logmod":                    # ln|z| / ts: the decay of a sampled loop's pole z
        r2 = abs(lam) ** 2
        return np.log(abs(lam)) / ts / scale, (lam.real / r2 / ts / scale, lam.imag / r2 / ts / scale)
    s, ds = lam, 1.0
    if ts is not None:                      # a sampled loop's pole z: s = ln(z) / ts
        s, ds = np.log(lam) / ts, 1.0 / (ts * lam)
    sig, om = s.real, s.imag
    if kind == "zeta":
        r = abs(s)
        f, g = -sig / r, np.array([-om ** 2 / r ** 3, sig * om / r ** 3])
    elif kind == "decay":
        f, g = -sig, np.array([-1.0, 0.0])
    elif kind == "real":
        f, g = sig, np.array([1.0, 0.0])
    else:
        raise ValueError(kind)
    # chain through s(lambda) (holomorphic): dRe/dIm of f in terms of lambda's real/imag parts
    dre = g[0] * ds.real + g[1] * ds.imag if ts is not None else g[0]
    dim = -g[0] * ds.imag + g[1] * ds.real if ts is not None else g[1]
    return f / scale, (dre / scale, dim / scale)


class Spectrum:
    """Eigen-decomposition of ``M(z)`` with the picks and derivatives of :func:`spectrum_callback`.

    Parameters
    ----------
    matrix : callable
        ``z -> (M, [dM/dz_1, ...])``.
    outputs : list of (rule, kind, scale)
        ``rule`` is ``("block", start, stop)`` (most participating, assigned one eigenvalue per
        block, distinct), ``("rightmost",)``, ``("largest",)`` or ``("same", r)`` (the eigenvalue of
        output ``r``); ``kind`` as :func:`value_and_grad`.
    ts : float, optional
        Sampling time when ``M`` is a sampled loop's matrix and ``kind`` is ``zeta`` or ``decay``.
    """

    def __init__(self, matrix, outputs, ts=None):
        self.matrix, self.outputs, self.ts = matrix, outputs, ts
        self._key = None

    def evaluate(self, z):
        z = np.asarray(z, float).ravel()
        key = z.tobytes()
        if key == self._key:
            return self._val, self._jac
        M, dMs = self.matrix(z)
        lam, W, V = sla.eig(M, left=True, right=True)
        idx = self.pick(lam, W, V)
        vals, jac = np.zeros(len(idx)), np.zeros((len(idx), z.size))
        Wh, Vs = np.conj(W[:, idx]).T, V[:, idx]
        wv = np.sum(Wh * Vs.T, axis=1)
        # d lambda_r / d z_i = w_r^H dM_i v_r / (w_r^H v_r), real BLAS on the real dM_i
        dl = np.array([np.sum((Wh.real @ dM + 1j * (Wh.imag @ dM)) * Vs.T, axis=1) / wv for dM in dMs]).T
        for r, (j, (_rule, kind, scale)) in enumerate(zip(idx, self.outputs)):
            ts = self.ts if kind in ("zeta", "decay", "logmod") else None
            vals[r], (gre, gim) = value_and_grad(kind, lam[j], scale, ts)
            jac[r] = gre * dl[r].real + gim * dl[r].imag
        self._key, self._val, self._jac, self.last = key, vals, jac, (lam, W, V, idx)
        return vals, jac

    def pick(self, lam, W, V):
        from scipy.optimize import linear_sum_assignment
        out = [None] * len(self.outputs)
        blocks = [(r, rule) for r, (rule, _, _) in enumerate(self.outputs) if rule[0] == "block"]
        if blocks:
            P = np.abs(participation(W, V))
            cand = np.nonzero(lam.imag >= 0)[0]
            score = np.array([[P[rule[1]:rule[2], j].sum() for j in cand] for _, rule in blocks])
            rows, cols = linear_sum_assignment(-score)
            for r, c in zip(rows, cols):
                out[blocks[r][0]] = int(cand[c])
        for r, (rule, _, _) in enumerate(self.outputs):
            if rule[0] == "rightmost":
                out[r] = int(np.argmax(lam.real))
            elif rule[0] == "largest":
                out[r] = int(np.argmax(np.abs(lam)))
        for r, (rule, _, _) in enumerate(self.outputs):
            if rule[0] == "same":
                out[r] = out[rule[1]]
        return out


def spectrum_callback(name, spectrum: Spectrum, nz):
    """CasADi ``Callback`` of ``z -> spectrum.evaluate(z)[0]`` with its exact Jacobian."""
    return value_callback(name, spectrum.evaluate, len(spectrum.outputs), nz)


def value_callback(name, evaluate, n_out, nz):
    """CasADi ``Callback`` of ``z -> evaluate(z)[0]`` whose Jacobian is ``evaluate(z)[1]``
    (a second callback); ``evaluate`` returns ``(values (n_out,), jacobian (n_out, nz))``."""
    import casadi as ca

    class _Jac(ca.Callback):
        def __init__(self, jname, opts):
            ca.Callback.__init__(self)
            self.construct(jname, opts)

        def get_n_in(self):
            return 2

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(nz, 1) if i == 0 else ca.Sparsity.dense(n_out, 1)

        def get_sparsity_out(self, i):
            return ca.Sparsity.dense(n_out, nz)

        def eval(self, arg):
            return [ca.DM(evaluate(np.asarray(arg[0]))[1])]

    class _Cb(ca.Callback):
        def __init__(self):
            ca.Callback.__init__(self)
            self.construct(name, {})

        def get_n_in(self):
            return 1

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(nz, 1)

        def get_sparsity_out(self, i):
            return ca.Sparsity.dense(n_out, 1)

        def eval(self, arg):
            return [ca.DM(evaluate(np.asarray(arg[0]))[0])]

        def has_jacobian(self):
            return True

        def get_jacobian(self, jname, inames, onames, opts):
            self._jac = _Jac(jname, opts)
            return self._jac

    return _Cb()
