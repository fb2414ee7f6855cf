"""Robust frequency-response evaluation of SISO loops.

:class:`LoopResponse` wraps a loop ``L`` given as a python-control
``TransferFunction``, ``StateSpace`` or ``FrequencyResponseData``, or as any
object that follows the *frequency-response protocol* (see
``docs/control.md``):

* ``frequency_response(omega) -> complex array`` (omega in rad/s), or
  ``__call__(s) -> complex`` evaluated at ``s = j omega``;
* optionally ``poles() -> complex array`` (open-loop poles, used for the
  Nyquist count and to refine the grid around resonances).

High-order lightly damped loops are never evaluated through polynomials:
state-space loops go through an eigen-decomposition (modal form, O(n) per
frequency) or, if the eigenvectors are ill-conditioned, through a complex
Schur form (back-substitution, unitary and therefore backward stable);
transfer functions are evaluated in pole-zero-gain form.

References
----------
Laub, A. J. (1981). Efficient multivariable frequency response computations.
IEEE Trans. Automatic Control 26(2), 407-408 (Hessenberg/Schur evaluation).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from avc.errors import InvalidRequestError

#: eigenvector condition number above which the Schur form is used instead
_MAX_EIGVEC_COND = 1e8


class LoopResponse:
    """Frequency response, poles and closed-loop matrix of a SISO loop.

    Parameters
    ----------
    system : control.LTI or protocol object
        The open loop ``L``.
    open_loop_unstable_poles : int, optional
        Number of open-loop poles in the right half-plane when they cannot be
        computed (frequency data, protocol objects without ``poles()``).
    """

    def __init__(self, system, open_loop_unstable_poles=None):
        import control
        self.system = system
        self.kind = None
        self.ss = None            # (A, B, C, D) when a realisation is available
        self.omega_data = None    # FRD frequencies
        self.notes = []
        self.proper = True
        self.zeros = np.empty(0, complex)
        self._p_user = open_loop_unstable_poles
        if isinstance(system, control.FrequencyResponseData):
            self._init_frd(system)
        elif isinstance(system, control.TransferFunction):
            self._check_siso(system)
            self._init_tf(system)
        elif isinstance(system, control.StateSpace):
            self._check_siso(system)
            self._init_ss(np.asarray(system.A, float), np.asarray(system.B, float),
                          np.asarray(system.C, float), np.asarray(system.D, float))
        elif hasattr(system, "frequency_response") or callable(system):
            self.kind = "protocol"
            self.poles = self._protocol_poles(system)
        else:
            raise InvalidRequestError(
                f"cannot analyse a {type(system).__name__}: expected a python-control system "
                "or an object with frequency_response(omega)")

    # -- construction -----------------------------------------------------
    @staticmethod
    def _check_siso(system):
        if system.ninputs != 1 or system.noutputs != 1:
            raise InvalidRequestError(
                f"the loop must be SISO; got {system.noutputs} outputs x {system.ninputs} inputs")

    def _init_frd(self, frd):
        self._check_siso(frd)
        self.kind = "frd"
        self.omega_data = np.asarray(frd.omega, float)
        data = np.asarray(frd.frdata if hasattr(frd, "frdata") else frd.fresp)
        self.data = data[0, 0].astype(complex)
        self.poles = np.empty(0, complex)

    def _init_tf(self, tf):
        import control
        num = np.trim_zeros(np.atleast_1d(np.asarray(tf.num[0][0], float)), "f")
        den = np.trim_zeros(np.atleast_1d(np.asarray(tf.den[0][0], float)), "f")
        if num.size == 0:
            num = np.zeros(1)
        self.kind = "tf"
        self.proper = num.size <= den.size
        self.zeros = np.roots(num) if num.size > 1 else np.empty(0, complex)
        self.poles = np.roots(den) if den.size > 1 else np.empty(0, complex)
        self.gain = num[0] / den[0]
        if self.proper:
            s = control.tf2ss(tf)
            self.ss = tuple(np.asarray(m, float) for m in (s.A, s.B, s.C, s.D))

    def _init_ss(self, A, B, C, D):
        self.kind = "ss"
        self.proper = True
        self.ss = (A, B, C, D)
        if A.size:   # diagonal similarity scaling: badly scaled realisations (companion forms)
            A, (d, _perm) = sla.matrix_balance(A, permute=False, separate=True)
            B, C = B / d[:, None], C * d[None, :]
        lam, V = np.linalg.eig(A) if A.size else (np.empty(0, complex), np.empty((0, 0)))
        self.poles = lam
        self.zeros = np.empty(0, complex)
        if A.size and np.linalg.cond(V) < _MAX_EIGVEC_COND:
            self._modal = (lam, C @ V, np.linalg.solve(V, B))
        else:
            T, Z = sla.schur(A.astype(complex), output="complex") if A.size else (A, A)
            self._modal = None
            self._schur = (T, C @ Z, Z.conj().T @ B)

    @staticmethod
    def _protocol_poles(system):
        poles = getattr(system, "poles", None)
        return np.asarray(poles(), complex).ravel() if callable(poles) else None

    # -- evaluation -------------------------------------------------------
    def __call__(self, omega):
        """Complex ``L(j omega)`` for an array of frequencies in rad/s."""
        w = np.atleast_1d(np.asarray(omega, float))
        if self.kind == "frd":
            return self._interp_frd(w)
        if self.kind == "tf":
            s = 1j * w[:, None]
            out = self.gain * np.prod(s - self.zeros[None, :], axis=1) / np.prod(
                s - self.poles[None, :], axis=1)
            return out
        if self.kind == "ss":
            return self._eval_ss(w)
        if hasattr(self.system, "frequency_response"):
            out = self.system.frequency_response(w)
        else:
            out = np.array([self.system(1j * x) for x in w])
        return np.asarray(out, complex).reshape(w.shape)

    def _eval_ss(self, w):
        D = float(self.ss[3].ravel()[0]) if self.ss[3].size else 0.0
        s = 1j * w
        if self._modal is not None:
            lam, cv, vb = self._modal
            if lam.size == 0:
                return np.full(w.shape, D, complex)
            r = (cv.ravel() * vb.ravel())[None, :]
            return np.sum(r / (s[:, None] - lam[None, :]), axis=1) + D
        T, cz, zb = self._schur
        n = T.shape[0]
        X = np.zeros((n, w.size), complex)
        for i in range(n - 1, -1, -1):
            rhs = zb[i, 0] + T[i, i + 1:] @ X[i + 1:]
            X[i] = rhs / (s - T[i, i])
        return (cz @ X).ravel() + D

    def _interp_frd(self, w):
        """Data where ``w`` hits a data frequency, else a cubic spline in log frequency."""
        from scipy.interpolate import CubicSpline
        wd, hd = self.omega_data, self.data
        i = np.clip(np.searchsorted(wd, w), 0, wd.size - 1)
        hit = wd[i] == w
        out = np.empty(w.shape, complex)
        out[hit] = hd[i[hit]]
        if not np.all(hit):
            if not hasattr(self, "_cs"):
                pos = wd > 0
                self._cs = CubicSpline(np.log(wd[pos]), hd[pos])
            out[~hit] = self._cs(np.log(w[~hit]))
        return out

    # -- helpers ----------------------------------------------------------
    def open_loop_rhp(self):
        """Open-loop right-half-plane pole count and how it was obtained."""
        if self._p_user is not None:
            return int(self._p_user), "given"
        if self.poles is None or self.kind == "frd":
            return 0, "assumed"
        return int(np.sum(self.poles.real > 0)), "poles"

    def closed_loop_poles(self):
        """Eigenvalues of the unit negative feedback loop, or None without a realisation."""
        if self.ss is None:
            return None
        A, B, C, D = self.ss
        d = float(D.ravel()[0]) if D.size else 0.0
        if abs(1.0 + d) < 1e-12:
            raise InvalidRequestError("the loop has D = -1: unit feedback is ill-posed (1 + D = 0)")
        return np.linalg.eigvals(A - B @ C / (1.0 + d)) if A.size else np.empty(0, complex)

    def grid(self, points_per_decade=60, per_resonance=41):
        """Frequency grid refined around every lightly damped pole and zero.

        Logarithmic base grid spanning the poles and zeros (and the
        high-frequency gain crossover), plus ``per_resonance`` points spread
        over +-50 half-bandwidths ``|Re p|`` around every ``Im p``.  For
        frequency data, the data frequencies.
        """
        if self.kind == "frd":
            return self.omega_data[self.omega_data > 0]
        roots = np.concatenate([self.poles if self.poles is not None else [],
                                getattr(self, "zeros", np.empty(0))])
        mags = np.abs(roots[np.abs(roots) > 0])
        lo = mags.min() / 100 if mags.size else 1e-2
        hi = mags.max() * 100 if mags.size else 1e4
        hi = self._extend_high(hi)
        base = np.logspace(np.log10(lo), np.log10(hi),
                           int(np.ceil(points_per_decade * np.log10(hi / lo))) + 1)
        t = np.sinh(np.linspace(-np.arcsinh(50), np.arcsinh(50), per_resonance))
        extra = [abs(r.imag) + abs(r.real) * t for r in roots
                 if r.imag != 0 and abs(r.real) < 0.5 * abs(r.imag)]
        w = np.concatenate([base, *extra]) if extra else base
        return np.unique(w[(w >= lo) & (w <= hi)])

    def at_infinity(self):
        """``L(j inf)``: the feedthrough of a realisation, the gain of a biproper transfer function,
        0 for a strictly proper one; ``None`` for frequency data and protocol objects."""
        if self.kind == "ss":
            return complex(self.ss[3].ravel()[0]) if self.ss[3].size else 0j
        if self.kind == "tf" and self.proper:
            return complex(self.gain) if self.zeros.size == self.poles.size else 0j
        return None

    def settled(self, w, h) -> np.ndarray:
        """Where ``L`` equals its value at infinity to 1e-9 and ``w`` lies more than 1000 times above
        the fastest pole and zero: there the phase is rounding, not dynamics."""
        inf = self.at_infinity()
        roots = np.concatenate([self.poles if self.poles is not None else [], self.zeros])
        if inf is None or roots.size == 0:
            return np.zeros(np.shape(w), bool)
        fastest = np.max(np.abs(roots))
        return (np.asarray(w) > 1e3 * fastest) & (np.abs(h - inf) <= 1e-9 * np.maximum(np.abs(h), 1e-300))

    def _extend_high(self, hi):
        for _ in range(8):
            h = self(np.array([hi]))
            if abs(h[0]) < 1e-2 or self.settled(np.array([hi]), h)[0]:
                break
            if abs(self(np.array([10 * hi]))[0]) >= abs(self(np.array([hi]))[0]):
                break
            hi *= 10
        return hi
