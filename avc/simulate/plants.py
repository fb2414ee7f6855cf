"""Sampled plants for the discrete loop: full-order HHT-alpha and exact ZOH state space.

Both are built from a :class:`~avc.systems.second_order.SecondOrderSystem` (for a piezo
structure, ``PiezoPlant(...).select(inputs, outputs)``: the free potentials kept as
algebraic unknowns), advance by one sample ``ts`` with the inputs held (ZOH) and give
the outputs at a sample instant; :func:`avc.simulate.loop.simulate_loop` runs the same
loop around either.  Inputs and outputs are named; ``sensors`` are the outputs that
are electrode voltages (the only ones a controller may read).

References
----------
.. [1] Thesis, Section 2.4.2 (open-loop plant of Figure 35), Section 3.6.3.
.. [2] C. F. Van Loan, "Computing integrals involving the matrix exponential",
   IEEE Trans. Autom. Control 23 (1978) 395-404 (ZOH).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from avc.cuf.solvers import factorize
from avc.errors import InvalidRequestError
from avc.simulate.hht import HHTIntegrator


def zoh(A, B, ts):
    """Exact ZOH discretisation ``(Ad, Bd)`` from the exponential of ``[[A, B], [0, 0]] ts``."""
    from scipy.linalg import expm
    n, m = A.shape[0], B.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = A, B
    E = expm(aug * ts)
    return E[:n, :n], E[:n, n:]


@dataclass
class Ports:
    """Names of a plant's inputs and outputs; ``sensors``: outputs that are electrode voltages."""

    inputs: list
    outputs: list
    sensors: set = field(default_factory=set)

    @classmethod
    def of(cls, system, sensors=()):
        """The ports of a SecondOrderSystem (its input and output names) with the named sensors."""
        sensors = set(sensors)
        missing = sensors.difference(system.outputs)
        if missing:
            raise InvalidRequestError(f"sensors {sorted(missing)} are not outputs of the system "
                                      f"({', '.join(system.outputs)})", key="sensor")
        return cls(list(system.inputs), list(system.outputs), sensors)

    def input_index(self, name) -> int:
        if name not in self.inputs:
            raise InvalidRequestError(f"the plant has no input {name!r}; inputs: {self.inputs}", key="actuator")
        return self.inputs.index(name)

    def sensor_index(self, name) -> int:
        if name not in self.sensors:
            raise InvalidRequestError(f"{name!r} is not a sensor electrode of the plant; sensors: "
                                      f"{sorted(self.sensors)}", key="sensor")
        return self.outputs.index(name)


class StateSpacePlant:
    """``z(k + 1) = Ad z(k) + Bd w(k)``, ``y(k) = C z(k) + D w(k)`` at sample time ``ts``."""

    def __init__(self, Ad, Bd, C, D, ts, ports: Ports):
        self.Ad, self.Bd, self.C, self.D = (np.atleast_2d(np.asarray(X, float)) for X in (Ad, Bd, C, D))
        self.ts, self.ports = float(ts), ports
        self.z = np.zeros(self.Ad.shape[0])

    @classmethod
    def from_statespace(cls, sys, ts, ports: Ports):
        """From a continuous ``control.StateSpace`` (discretised exactly by ZOH) or a discrete one at ``ts``."""
        A, B, C, D = (np.asarray(X, float) for X in (sys.A, sys.B, sys.C, sys.D))
        if sys.dt in (0, None):
            A, B = zoh(A, B, ts)
        elif not np.isclose(sys.dt, ts):
            raise InvalidRequestError(f"the state-space model is sampled at {sys.dt} s, not at {ts} s", key="dt")
        return cls(A, B, C, D, ts, ports)

    @classmethod
    def from_system(cls, system, ts, n_modes=40, sensors=()):
        """The fast path: the lowest ``n_modes`` modes of a SecondOrderSystem with static correction
        (:meth:`SecondOrderSystem.to_statespace`), discretised exactly by ZOH.

        The states are ``[eta, eta']`` of the mass-normalised modes ``system.modal(n_modes).Phi``.
        """
        return cls.from_statespace(system.to_statespace(n_modes), ts, Ports.of(system, sensors))

    def reset(self, w0, x0=0.0, v0=0.0):
        """Start from state ``x0`` (the whole state vector; ``v0`` must be 0)."""
        if np.any(np.asarray(v0) != 0):
            raise InvalidRequestError("a state-space plant takes its whole initial state in x0", key="v0")
        self.z = np.array(np.broadcast_to(np.asarray(x0, float), self.Ad.shape[:1]))

    def output(self, w):
        return self.C @ self.z + self.D @ w

    def advance(self, w):
        self.z = self.Ad @ self.z + self.Bd @ w

    @property
    def state(self):
        return self.z

    def linear_model(self):
        return self


def _check_rayleigh(system, rayleigh):
    """``rayleigh = (alpha_M, beta_K)`` if ``system.D`` is ``alpha_M M + beta_K K_dd`` (eq. 2.60)."""
    a_m, b_k = (float(c) for c in rayleigh)
    keep = np.zeros(system.n)
    keep[system.massive] = 1.0
    P = sp.diags(keep)
    R = system.D - (a_m * system.M + b_k * (P @ system.K @ P))
    if system.D_lowrank is not None or abs(R).max() > 1e-9 * max(abs(system.D).max(), 1e-300):
        raise InvalidRequestError(f"the system's damping is not Rayleigh ({a_m:g}, {b_k:g}) on K_uu",
                                  key="rayleigh")
    return a_m, b_k


class SecondOrderPlant:
    """A SecondOrderSystem ``M q'' + D q' + K q = B w``, ``y = C_d q + C_v q' + F w``: full order, HHT-alpha.

    Outputs on algebraic unknowns (sensor potentials) are evaluated from their
    constraint with the current inputs, ``q_a = K_aa^-1 (B_a w - K_ad q_d)``, so that
    a sample right after an input change sees it (as ``D w`` does in state space).

    Parameters
    ----------
    system : SecondOrderSystem
        Sparse, algebraic unknowns allowed (zero rows of M and D); no low-rank damping.
    ts : float
        Sample time; the integrator step is ``ts / substeps``.
    sensors : sequence of str
        Outputs that are sensor electrodes.
    alpha : float
        HHT-alpha parameter (0: Newmark).
    rayleigh : (float, float), optional
        The system's damping is ``alpha_M M + beta_K K_uu`` (checked): the step then
        applies it with one sparse product fewer.
    check_modes : int
        Modes of the reduction used by :meth:`linear_model` (the loop's stability check).
    """

    def __init__(self, system, ts, sensors=(), alpha=0.0, substeps=1, rayleigh=None, check_modes=20):
        if int(substeps) < 1:
            raise InvalidRequestError(f"substeps must be >= 1, got {substeps}", key="substeps")
        if system.D_lowrank is not None:
            raise InvalidRequestError("the time integration needs a sparse damping matrix (no modal "
                                      "low-rank term); use Rayleigh damping", key="damping")
        self.system, self.substeps = system, int(substeps)
        self.ts, self.ports, self.check_modes = float(ts), Ports.of(system, sensors), check_modes
        D = system.D if rayleigh is None else _check_rayleigh(system, rayleigh)
        self.hht = HHTIntegrator(system.M, D, system.K, self.ts / self.substeps, alpha)
        self.B = sp.csr_matrix(system.B)
        self.C_eff, self.D_ft = self._output_maps(system.C_d)
        self.C_v = system.C_v if system.C_v.nnz else None
        self._J = self.hht.acceleration_jump(self.B)
        self._model = None
        self.s = None

    def _output_maps(self, C):
        hht = self.hht
        al, d = np.flatnonzero(hht.algebraic), hht.differential
        C_eff = np.zeros((C.shape[0], hht.n))
        C_eff[:, d] = C[:, d].toarray()
        D_ft = self.system.F.copy()
        Ca = C[:, al].toarray()
        if al.size and np.any(Ca):
            Kaa = hht.K[al][:, al]
            Zt = factorize(Kaa.T, "the algebraic block of K").solve(Ca.T)   # (n_a, p) = K_aa^-T C_a^T
            C_eff[:, d] -= np.asarray((hht.K[al][:, d].T @ Zt).T)
            D_ft += np.asarray((self.B[al].T @ Zt).T)
        return C_eff, D_ft

    def reset(self, w0, x0=0.0, v0=0.0):
        self._w = np.array(w0, float)
        self.s = self.hht.consistent(x0, v0, self.B @ self._w)

    def output(self, w):
        y = self.C_eff @ self.s.x + self.D_ft @ w
        if self.C_v is not None:
            y += self.C_v @ self.s.v
        return y

    def advance(self, w):
        """One sample with ``w`` held; a change of ``w`` at the sample instant updates the acceleration."""
        dw = w - self._w
        if np.any(dw):
            self.s.a += self._J @ dw
            self._w = np.array(w, float)
        f = self.B @ w
        for _ in range(self.substeps):
            self.hht.step(self.s, f)

    @property
    def state(self):
        return self.s.x

    def linear_model(self):
        """ZOH-exact sampled modal reduction (``check_modes`` modes), for the closed-loop stability check."""
        if self._model is None:
            self._model = StateSpacePlant.from_system(self.system, self.ts, self.check_modes,
                                                      self.ports.sensors)
        return self._model
