"""PD controllers (ideal or with a derivative filter pole) and the disturbance loop.

``C(s) = Kp + Kd s / (tau s + 1)`` (``tau = None``: the ideal, non-causal
``Kp + Kd s`` of eq. 3.7), optionally followed by a pure delay.  The
disturbance ``d`` enters at the actuator voltage (Figure 68, eq. 3.9):

    y = G (d + u),   u = -C y.

References
----------
Thesis Section 2.3.4 (eqs. 2.80-2.84, DC gain change), Section 2.3.5.2
(eqs. 2.92-2.95, op-amp differentiator with filter capacitor ``C_F``),
Section 3.5 (eqs. 3.7-3.9).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avc.errors import InvalidRequestError
from avc.tuning.controllers import LTIController
from avc.tuning.plants import as_statespace


@dataclass(frozen=True)
class PDController(LTIController):
    """``Kp + Kd s / (tau s + 1)`` followed by a delay (seconds).

    ``tau=None`` is the ideal derivative.  ``delay`` is exact in :meth:`response` and a Pade
    approximant of order ``pade_order`` in state space and as a python-control transfer function
    (:class:`~avc.tuning.controllers.LTIController`: ``C * G``, ``control.feedback(G, C)``; the
    ideal derivative is an improper transfer function, which python-control cannot put in state
    space).
    """

    kp: float
    kd: float
    tau: float | None = None
    delay: float = 0.0
    pade_order: int = 3

    def __post_init__(self):
        if self.tau is not None and not self.tau > 0:
            raise InvalidRequestError(f"the derivative filter time constant must be > 0, got {self.tau}",
                                      key="tau")
        if self.delay < 0:
            raise InvalidRequestError(f"a delay must be >= 0 s, got {self.delay}", key="delay")

    @property
    def ideal(self) -> bool:
        return self.tau is None

    @classmethod
    def from_circuit(cls, r_p=None, r_in=10e3, r_d=None, c_d=None, c_f=None):
        """Gains of the op-amp stages of Section 2.3.5.2.

        Proportional stage (eq. 2.92): ``Kp = R_p / R_in``.  Differentiator
        with feedback ``R_d`` parallel to ``C_F`` and input capacitor ``C_d``:
        ``-s C_d R_d / (1 + s R_d C_F)``, so ``Kd = R_d C_d`` and
        ``tau = R_d C_F`` (eq. 2.95 as printed drops ``R_d`` from the
        numerator; this is the impedance-ratio form it is derived from).
        Table 19: ``R_p = 10 kOhm`` gives ``Kp = 1``, ``R_d = 100 kOhm``,
        ``C_d = 6.6 nF`` give ``Kd = 6.6e-4``.
        """
        kp = 0.0 if r_p is None else r_p / r_in
        kd = 0.0 if r_d is None or c_d is None else r_d * c_d
        tau = None if c_f is None or r_d is None else r_d * c_f
        return cls(kp, kd, tau)

    def law_name(self) -> str:
        return "PD" if self.kp != 0 else "D"

    def response(self, omega):
        """``C(j omega)`` including the exact delay (a complex array)."""
        s = 1j * np.asarray(omega, float)
        d = s if self.ideal else s / (self.tau * s + 1)
        return (self.kp + self.kd * d) * np.exp(-s * self.delay)

    def transfer_function(self):
        """``control.TransferFunction`` without the delay (improper when ideal)."""
        import control
        if self.ideal:
            return control.tf([self.kd, self.kp], [1.0])
        return control.tf([self.kp * self.tau + self.kd, self.kp], [self.tau, 1.0])

    @property
    def tf(self):
        """``control.TransferFunction`` of ``C(s)`` without the delay (as :meth:`transfer_function`)."""
        return self.transfer_function()

    def to_tf(self):
        return self.transfer_function()

    def sections(self):
        """``(d0, firsts, seconds)`` of :mod:`avc.tuning.controllers`: ``Kp + Kd / tau`` and the
        first-order section ``-(Kd / tau^2) / (s + 1 / tau)``."""
        if self.ideal:
            raise InvalidRequestError("an ideal derivative has no realisation; give a filter time constant tau")
        return self.kp + self.kd / self.tau, ((-self.kd / self.tau ** 2, 1.0 / self.tau),), ()

    def realisation(self):
        from avc.tuning.controllers import realisation
        return realisation(self.sections())

    def statespace(self):
        """``control.StateSpace`` of the realisable controller with its Pade delay."""
        import control
        if self.ideal:
            raise InvalidRequestError("an ideal derivative has no state-space realisation; "
                                      "give a filter time constant tau")
        c = control.tf2ss(self.transfer_function())
        return control.series(c, self.pade()) if self.delay > 0 else c

    def pade(self):
        """Pade approximant of the delay as a ``control.StateSpace`` (identity if none)."""
        import control
        if self.delay == 0:
            return control.ss([], [], [], [[1.0]])
        num, den = control.pade(self.delay, self.pade_order)
        return control.tf2ss(control.tf(num, den))


def _plant_ss(plant):
    p = as_statespace(plant)
    return [np.asarray(m, float) for m in (p.A, p.B, p.C, p.D)]


def closed_loop_matrices(plant, controller: PDController):
    """State-space ``(A, B, C, D)`` of ``d -> [y, u]`` with ``y = G(d+u)``, ``u = -C y``.

    States: plant, derivative filter (if any), Pade delay (if any).  For the
    ideal derivative the plant must have ``D = 0`` and ``C B = 0`` (relative
    degree >= 2), so that ``dy/dt = C A x`` without an algebraic loop.
    """
    A, B, C, D = _plant_ss(plant)
    if np.any(D != 0):
        raise InvalidRequestError("the plant has a feedthrough D != 0; a strictly proper plant is needed")
    n = A.shape[0]
    pd = controller
    if pd.ideal:
        if abs(float((C @ B)[0, 0])) > 1e-12 * np.linalg.norm(C) * np.linalg.norm(B):
            raise InvalidRequestError("an ideal derivative on a plant with relative degree 1 makes "
                                      "an algebraic loop; give a filter time constant tau")
        cu_x, cu_z, az = -(pd.kp * C + pd.kd * C @ A), np.zeros((1, 0)), np.zeros((0, 0))
        bz = np.zeros((0, 1))
    else:
        cu_x = -(pd.kp + pd.kd / pd.tau) * C
        cu_z = np.array([[pd.kd / pd.tau]])
        az, bz = np.array([[-1.0 / pd.tau]]), np.array([[1.0 / pd.tau]])
    dq = pd.pade()
    aq, bq, cq, dd = (np.asarray(m, float) for m in (dq.A, dq.B, dq.C, dq.D))
    nz, nq = az.shape[0], aq.shape[0]
    cu = np.hstack([cu_x, cu_z])                       # u_c = cu @ [x; z]
    top = np.hstack([A + B @ (dd * cu)[:, :n], (B @ (dd * cu))[:, n:], B @ cq])
    filt = np.hstack([bz @ C, az, np.zeros((nz, nq))])
    delay = np.hstack([bq @ cu, aq])
    Acl = np.vstack([top, filt, delay])
    Bcl = np.vstack([B, np.zeros((nz + nq, 1))])
    Ccl = np.vstack([np.hstack([C, np.zeros((1, nz + nq))]),
                     np.hstack([dd * cu, cq])])
    return Acl, Bcl, Ccl, np.zeros((2, 1))


def disturbance_response(plant, controller: PDController, t, amplitude=1.0):
    """Step disturbance of ``amplitude`` V at the actuator (eq. 3.9): ``(t, y, u)``.

    Exact zero-order-hold discretisation of the closed loop on the uniform
    time vector ``t``.
    """
    import scipy.linalg as sla
    A, B, C, _ = closed_loop_matrices(plant, controller)
    t = np.asarray(t, float)
    dt = t[1] - t[0]
    if not np.allclose(np.diff(t), dt, rtol=1e-9, atol=0):
        raise InvalidRequestError("the time vector must be uniformly spaced")
    n = A.shape[0]
    M = sla.expm(np.block([[A, B], [np.zeros((1, n + 1))]]) * dt)
    Phi, Gam = M[:n, :n], M[:n, n:] * amplitude
    X = np.zeros((n, t.size))
    for k in range(1, t.size):
        X[:, k] = Phi @ X[:, k - 1] + Gam[:, 0]
    out = C @ X
    return t, out[0], out[1]


def dc_gain_change(plant, controller: PDController) -> float:
    """Closed-loop over open-loop static disturbance gain, eqs. 2.80-2.84.

    ``1 / (1 + K_H Kp)`` for P and PD (eq. 2.82), 1 for a pure D (eq. 2.84).
    """
    import control
    kh = float(np.real(control.dcgain(plant)))
    return 1.0 / (1.0 + kh * controller.kp)
