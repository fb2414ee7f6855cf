"""Partial fractions of a transfer function into first- and second-order modes.

    H(s) = D + sum_i (a_i s + b_i) / (s^2 + 2 zeta_i w_i s + w_i^2) + sum_j c_j / (s + p_j)

The thesis writes each pair's term as ``r_i w_i^2 / (s^2 + 2 zeta_i w_i s +
w_i^2)`` with residue ``r_i = b_i / w_i^2`` (Table 13) and drops ``a_i s``.

References
----------
Thesis Section 3.4.1, eq. 3.4 and Table 13.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avc.errors import InvalidRequestError, NumericalError


@dataclass(frozen=True)
class Mode:
    """One term of the partial fractions.

    A pair (``real=False``): ``(a s + b) / (s^2 + 2 zeta wn s + wn^2)``.
    A real pole (``real=True``): ``b / (s + wn)`` (``a = zeta = 0``).
    """
    wn: float
    zeta: float
    a: float
    b: float
    real: bool = False

    @property
    def residue(self):
        """``r = b / wn^2`` for a pair (Table 13), ``b / wn`` (the DC gain) for a real pole."""
        return self.b / (self.wn if self.real else self.wn ** 2)

    def response(self, s):
        s = np.asarray(s, complex)
        if self.real:
            return self.b / (s + self.wn)
        return (self.a * s + self.b) / (s * s + 2 * self.zeta * self.wn * s + self.wn ** 2)


def _coefficients(tf, purpose):
    if tf.ninputs != 1 or tf.noutputs != 1:
        raise InvalidRequestError(f"{purpose} needs a SISO transfer function")
    num = np.trim_zeros(np.atleast_1d(np.asarray(tf.num[0][0], float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(tf.den[0][0], float)), "f")
    if num.size == 0:
        raise InvalidRequestError("the transfer function is zero")
    if num.size > den.size:
        raise InvalidRequestError(f"improper transfer function (more zeros than poles): "
                                  f"{purpose} cannot realise it")
    return num / den[0], den / den[0]


def check_stable_poles(poles, purpose):
    """Refuse poles on or right of the imaginary axis, naming them and ``purpose``."""
    poles = np.asarray(poles, complex)
    bad = poles[poles.real >= 0]
    if bad.size:
        raise InvalidRequestError(f"poles {np.round(bad, 6)} are not in the open left "
                                  f"half-plane: {purpose} cannot realise them")


def modal_decomposition(tf, rtol=1e-7, purpose="passive RLC modes"):
    """Split ``tf`` into ``(modes, direct)``, modes sorted by natural frequency.

    Raises
    ------
    InvalidRequestError
        Improper, unstable or marginally stable (``purpose`` cannot realise it).
    NumericalError
        Repeated poles, or partial fractions that do not reproduce ``tf``.
    """
    num, den = _coefficients(tf, purpose)
    direct = 0.0
    if num.size == den.size:
        direct = num[0]
        num = np.polysub(num, direct * den)
    poles = np.roots(den)
    check_stable_poles(poles, purpose)
    scale = np.max(np.abs(poles))
    gaps = np.abs(poles[:, None] - poles[None, :]) + np.eye(poles.size) * scale
    if poles.size > 1 and gaps.min() < 1e-6 * scale:
        raise NumericalError("repeated poles: the partial fractions have no simple form")
    dden = np.polyder(den)
    modes = []
    for p in poles:
        c = np.polyval(num, p) / np.polyval(dden, p)
        if abs(p.imag) <= 1e-9 * abs(p):
            modes.append(Mode(wn=-p.real, zeta=0.0, a=0.0, b=c.real, real=True))
        elif p.imag > 0:
            wn = abs(p)
            modes.append(Mode(wn=wn, zeta=-p.real / wn, a=2 * c.real,
                              b=-2 * (c * np.conj(p)).real))
    modes.sort(key=lambda m: m.wn)
    _check_reconstruction(num, den, direct, modes, poles, rtol)
    return tuple(modes), float(direct)


def modal_response(modes, direct, s):
    """``D + sum of the mode terms`` at complex frequencies ``s``."""
    return direct + sum(m.response(s) for m in modes)


def _check_reconstruction(num, den, direct, modes, poles, rtol):
    w = np.geomspace(np.abs(poles).min() / 10, np.abs(poles).max() * 10, 400)
    s = 1j * w
    ref = direct + np.polyval(num, s) / np.polyval(den, s)
    err = np.max(np.abs(modal_response(modes, direct, s) - ref)) / np.max(np.abs(ref))
    if err > rtol:
        raise NumericalError(f"partial fractions reproduce the transfer function only to "
                             f"{err:.2e} (relative); the poles are too ill-conditioned")
