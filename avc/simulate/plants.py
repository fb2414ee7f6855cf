"""Sampled plants for the discrete loop: full-order HHT-alpha and exact ZOH state space.

Both advance by one sample ``ts`` with the inputs held (ZOH) and give the
outputs at a sample instant; :func:`avc.simulate.loop.simulate_loop` runs the
same loop around either.  Inputs and outputs are named; ``sensors`` are the
outputs that are electrode voltages (the only ones a controller may read).

References
----------
.. [1] Thesis, Section 2.4.2 (open-loop plant of Figure 35), Section 3.6.3.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from avc.cuf.solvers import factorize
from avc.errors import InvalidRequestError
from avc.simulate.hht import HHTIntegrator
from avc.simulate.modal import modal_reduction, zoh


@dataclass
class Ports:
    """Names of a plant's inputs and outputs; ``sensors``: outputs that are electrode voltages."""

    inputs: list
    outputs: list
    sensors: set = field(default_factory=set)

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
    def from_modal(cls, model, ts, ports: Ports):
        """Exact ZOH discretisation of a :class:`~avc.simulate.modal.ModalModel`."""
        A, B, C, D = model.state_matrices()
        Ad, Bd = zoh(A, B, ts)
        return cls(Ad, Bd, C, D, ts, ports)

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


class SecondOrderPlant:
    """``M x'' + D x' + K x = B w``, ``y = C x``: sparse, full order, HHT-alpha.

    Outputs on algebraic unknowns (sensor potentials) are evaluated from their
    constraint with the current inputs, ``x_a = K_aa^-1 (B_a w - K_ad x_d)``, so that
    a sample right after an input change sees it (as ``D w`` does in state space).

    Parameters
    ----------
    M, D, K : sparse (n, n)
    B : sparse or array (n, m)
    C : sparse or array (p, n)
    ts : float
        Sample time; the integrator step is ``ts / substeps``.
    alpha : float
        HHT-alpha parameter (0: Newmark).
    check_modes : int
        Modes of the reduction used by :meth:`linear_model` (the loop's stability check).
    """

    def __init__(self, M, D, K, B, C, ts, ports: Ports, alpha=0.0, substeps=1, check_modes=20):
        if int(substeps) < 1:
            raise InvalidRequestError(f"substeps must be >= 1, got {substeps}", key="substeps")
        self.substeps = int(substeps)
        self.ts, self.ports, self.check_modes = float(ts), ports, check_modes
        self.hht = HHTIntegrator(M, D, K, self.ts / self.substeps, alpha)
        n = self.hht.n
        self.B = sp.csr_matrix(B if sp.issparse(B) else np.asarray(B, float).reshape(n, -1))
        C = sp.csr_matrix(C)
        self._C_full = C
        self.C_eff, self.D_ft = self._output_maps(C)
        self._J = self.hht.acceleration_jump(self.B)
        self._model = None
        self.s = None

    def _output_maps(self, C):
        hht = self.hht
        al, d = np.flatnonzero(hht.algebraic), hht.differential
        C_eff = np.zeros((C.shape[0], hht.n))
        C_eff[:, d] = C[:, d].toarray()
        D_ft = np.zeros((C.shape[0], self.B.shape[1]))
        Ca = C[:, al].toarray()
        if al.size and np.any(Ca):
            Kaa = hht.K[al][:, al]
            Zt = factorize(Kaa.T, "the algebraic block of K").solve(Ca.T)   # (n_a, p) = K_aa^-T C_a^T
            C_eff[:, d] -= np.asarray((hht.K[al][:, d].T @ Zt).T)
            D_ft = np.asarray((self.B[al].T @ Zt).T)
        return C_eff, D_ft

    def reset(self, w0, x0=0.0, v0=0.0):
        self._w = np.array(w0, float)
        self.s = self.hht.consistent(x0, v0, self.B @ self._w)

    def output(self, w):
        return self.C_eff @ self.s.x + self.D_ft @ w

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

    def modal_model(self, n_modes=None):
        """Modal reduction (with static correction) of the same matrices."""
        h = self.hht
        return modal_reduction(h.M, h.D, h.K, self.B, self._C_full, n_modes or self.check_modes)

    def linear_model(self):
        """ZOH-exact sampled modal reduction, for the closed-loop stability check."""
        if self._model is None:
            self._model = StateSpacePlant.from_modal(self.modal_model(), self.ts, self.ports)
        return self._model
