"""Any controller ``C(s)`` run in the sampled loop: Tustin's rule and one sample of computation delay.

:class:`SampledController` is the digital implementation of a controller of
:mod:`avc.tuning.controllers` at the sample time ``ts``: the realisation of ``C(s)`` discretised by
Tustin's rule (:func:`avc.tuning.loops.tustin`; an ideal PD by the backward difference), the command computed from the sensor samples up to
the previous one, the actuator voltage ``sat(u + d)`` at the rails. It has the interface of
``avc.simulate.DiscretePD`` (``ts``, ``reset``, ``measure``, ``command``, ``saturate``,
``transfer_function``), so ``avc.simulate.simulate_loop`` runs it as it runs the thesis's PD law,
and the design's sampled loop (:func:`avc.tuning.loops.sampled_matrix`) is exactly this one.

:func:`sampled_radius` is the largest closed-loop ``|z|`` of the linear sampled loop around a
discrete plant ``x+ = Ad x + Bd w``, ``y = C x + D w(k - 1)`` (the semantics of
``avc.simulate.simulate_loop``).

References
----------
Franklin, Powell, Workman (1998), Digital Control of Dynamic Systems, Section 6.3 (Tustin);
thesis Section 3.6.3 (the 20 us loop), Section 3.6.1 (+-12 V).
"""

from __future__ import annotations

import numpy as np

from avc.errors import InvalidRequestError
from avc.tuning.loops import sampled_matrix, tustin


class SampledController:
    """``controller`` at sample time ``ts`` (module docstring)."""

    law = "tustin"
    cutoff_hz = None

    def __init__(self, controller, ts, rails=(-12.0, 12.0)):
        if not ts > 0:
            raise InvalidRequestError(f"the sample time must be positive, got {ts!r}", key="dt")
        self.controller, self.ts, self.rails = controller, float(ts), tuple(rails)
        self.Ad, self.Bd, self.Cd, Dd = discretise(controller, self.ts)
        self.Dd = float(np.ravel(Dd)[0])
        self.kp = float(getattr(controller, "kp", np.nan))
        self.kd = float(getattr(controller, "kd", np.nan))
        self.reset()

    def reset(self):
        self.xi = np.zeros(self.Ad.shape[0])
        self._next = 0.0

    def command(self) -> float:
        """``u(k)``, computed at the previous sample."""
        return self._next

    def measure(self, y: float):
        """Take ``y(k)``: the next command is ``-(Cd xi + Dd y)``; the state advances."""
        y = float(y)
        self._next = -float((self.Cd @ self.xi)[0]) - self.Dd * y if self.xi.size else -self.Dd * y
        self.xi = self.Ad @ self.xi + self.Bd[:, 0] * y

    def saturate(self, v: float) -> float:
        lo, hi = self.rails
        return min(max(v, lo), hi)

    def transfer_function(self):
        """``U(z) / Y(z) = -z^-1 C_d(z)`` as a python-control discrete transfer function."""
        import control
        cd = control.ss(self.Ad, self.Bd, self.Cd, self.Dd, self.ts) if self.xi.size else \
            control.ss([], [], [], [[self.Dd]], self.ts)
        z = control.tf([1.0, 0.0], [1.0], self.ts)
        return control.minreal(-control.ss2tf(cd) / z, verbose=False)


def discretise(controller, ts):
    """``(Ad, Bd, Cd, Dd)``: Tustin's rule on the realisation of ``C(s)``; an ideal PD
    (``Kp + Kd s``, no realisation) by the backward difference ``Kp + Kd (1 - z^-1) / ts``."""
    if getattr(controller, "tau", 0.0) is None:
        kp, kd = controller.kp, controller.kd
        return np.zeros((1, 1)), np.ones((1, 1)), np.array([[-kd / ts]]), np.array([[kp + kd / ts]])
    return tustin(controller.realisation(), ts)


def sampled_radius(Ad, Bd, C, D, controller, ts):
    """``(max |z|, f_hz)`` of the linear sampled loop of ``controller`` around the discrete plant."""
    K = discretise(controller, ts)
    M = sampled_matrix((np.asarray(Ad, float), np.asarray(Bd, float).reshape(-1, 1),
                        np.asarray(C, float).reshape(1, -1), float(D)), K)
    lam = np.linalg.eigvals(M)
    j = int(np.argmax(np.abs(lam)))
    return float(abs(lam[j])), float(abs(np.angle(lam[j])) / (2 * np.pi * ts))
