"""The sampled controller of the simulations: low-pass filter, PD law, saturation.

At sample ``k`` (time ``k Ts``) the controller holds the filtered errors of
the previous samples and produces the command ``u(k)``; the actuator voltage
is ``V(k) = sat(u(k) + d(k))`` (``d`` is the disturbance voltage), held over
``[k Ts, (k + 1) Ts)``.  The error is ``e = -y`` (regulation to zero, the sign
convention of :mod:`avc.tuning.pd`: ``u = -C y``).

* Filter (eq. 3.15 discretised by ZOH, eq. 3.16):
  ``e_f(k) = (1 - a) e(k - 1) + a e_f(k - 1)``, ``a = exp(-omega_c Ts)``; at
  2 kHz and 20 us, ``a = 0.7777`` and ``1 - a = 0.2223`` (the printed 0.78 and
  0.22).
* PD law ``"thesis"`` (eq. 3.17 as printed):
  ``u(k) = Kp e_f(k - 1) + Kd (e_f(k - 2) - e_f(k - 1)) / Ts``, i.e.
  ``C(z) = Kp z^-1 - Kd (1 - z^-1) z^-1 / Ts``: a one-sample delay on both
  terms and a backward difference of the *opposite* sign, so that at low
  frequency it acts as ``Kp - Kd s`` (negative derivative gain) delayed by
  about 1.5 samples.
* PD law ``"backward"`` (textbook): ``u(k) = Kp e_f(k) + Kd (e_f(k) -
  e_f(k - 1)) / Ts``, i.e. ``C(z) = Kp + Kd (1 - z^-1) / Ts``, ``~ Kp + Kd s``.
* Saturation at the op-amp rails (the TL074 of Section 3.6.1 on +-12 V
  supplies) clips the sum of command and disturbance.

References
----------
.. [1] Thesis, Section 3.6.3, eqs. 3.15-3.17; Section 3.6.1 (+-12 V supplies).
.. [2] K. J. Astrom, B. Wittenmark, Computer-Controlled Systems, 3rd ed.,
   1997, Section 8.3 (backward-difference PID).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from avc.errors import InvalidRequestError

LAWS = ("thesis", "backward")


def lowpass_zoh(cutoff_hz: float, ts: float) -> tuple[float, float]:
    """ZOH discretisation ``b / (z - a)`` of ``omega_c / (s + omega_c)`` (eq. 3.16): ``(a, b)``."""
    a = math.exp(-2 * math.pi * cutoff_hz * ts)
    return a, 1.0 - a


@dataclass
class DiscretePD:
    """Filtered, sampled PD controller with saturation (eqs. 3.15-3.17).

    Parameters
    ----------
    kp, kd : float
        Gains (V/V and V s/V).
    ts : float
        Sample time (s).
    law : {"thesis", "backward"}
        Eq. 3.17 as printed, or the textbook backward difference.
    cutoff_hz : float
        Low-pass corner (2 kHz in the thesis); ``None`` for no filter, which leaves the
        one-sample delay ``e_f(k) = e(k - 1)``.
    rails : (float, float)
        Op-amp output limits (V).
    """

    kp: float
    kd: float
    ts: float
    law: str = "thesis"
    cutoff_hz: float | None = 2000.0
    rails: tuple = (-12.0, 12.0)

    def __post_init__(self):
        if not (math.isfinite(self.ts) and self.ts > 0):
            raise InvalidRequestError(f"the sample time must be positive, got {self.ts!r}", key="dt")
        if self.law not in LAWS:
            raise InvalidRequestError(f"unknown PD law {self.law!r}; expected one of {LAWS}", key="law")
        if self.cutoff_hz is not None and not 0 < self.cutoff_hz < 0.5 / self.ts:
            raise InvalidRequestError(
                f"time step {self.ts:g} s is too large for the {self.cutoff_hz:g} Hz low-pass filter: its "
                f"corner must lie below the Nyquist frequency {0.5 / self.ts:g} Hz", key="dt")
        lo, hi = self.rails
        if not lo < hi:
            raise InvalidRequestError(f"rails must be (low, high) with low < high, got {self.rails!r}",
                                      key="rails")
        self.a, self.b = lowpass_zoh(self.cutoff_hz, self.ts) if self.cutoff_hz else (0.0, 1.0)
        self.reset()

    def reset(self):
        """Zero initial conditions (the loop starts at rest)."""
        self._e_prev = 0.0      # e(k - 1)
        self._ef = [0.0, 0.0]   # e_f(k - 1), e_f(k - 2)

    def command(self) -> float:
        """Filter update and command ``u(k)`` from the errors up to ``k - 1``."""
        ef1, ef2 = self._ef
        if self.cutoff_hz:
            ef0 = self.a * ef1 + self.b * self._e_prev
        else:
            ef0 = self._e_prev
        self._ef = [ef0, ef1]
        if self.law == "thesis":
            return self.kp * ef1 + self.kd * (ef2 - ef1) / self.ts
        return self.kp * ef0 + self.kd * (ef0 - ef1) / self.ts

    def measure(self, y: float):
        """Store the sensor sample ``y(k)`` (error ``e(k) = -y(k)``)."""
        self._e_prev = -float(y)

    def saturate(self, v: float) -> float:
        lo, hi = self.rails
        return min(max(v, lo), hi)

    def transfer_function(self):
        """``U(z) / Y(z) = -C(z) G_f(z)`` as a python-control discrete transfer function."""
        import control
        z = control.TransferFunction.z
        z = control.TransferFunction(z.num, z.den, self.ts)
        gf = self.b / (z - self.a) if self.cutoff_hz else 1 / z
        kd = self.kd / self.ts
        c = (self.kp / z - kd * (1 - 1 / z) / z) if self.law == "thesis" else (self.kp + kd * (1 - 1 / z))
        return control.minreal(-c * gf, verbose=False)
