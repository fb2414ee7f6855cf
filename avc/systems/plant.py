"""The plant of a piezoelectric structure: voltages and base motion in, sensors and probes out.

:class:`PiezoPlant` keeps the free potentials in the system as algebraic unknowns
(the implicit, sparse form), and also gives the thesis's condensed form
(eq. 2.72) with its blocks G_act (eq. 3.1), G_sen (eq. 2.59) and G_sel:

    G_g(s) = G_sel G_sen (s^2 M + s D_cond + K_cond)^-1 G_act   (+ G_sel G_feed)

Inputs: the voltages of the driven electrodes (V), then optionally the base
(clamp) acceleration along one axis (m/s^2).  With base motion the displacements
are relative to the moving base: a rigid translation strains nothing, so the base
enters as the inertia load ``-M r a_b`` with ``r`` the unit translation.
Signal names: inputs ``<electrode>`` (V) and ``base_a<axis>``; outputs
``<electrode>`` (V, the open-circuit electrodes), then for each probe
``<probe>_ux``, ``_uy``, ``_uz`` (m, relative to the base) and ``<probe>_vx``,
``_vy``, ``_vz`` (m/s).

References
----------
Thesis eqs. 2.58-2.59 (condensation), 2.60 (damping), 2.70-2.72 (plant and global
transfer function), 3.1 (actuator gain); Chopra, *Dynamics of Structures* (2012),
Sec. 9.4 (support excitation).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from avc.errors import InvalidRequestError
from avc.systems.condensation import ExplicitCondensation, ImplicitCondensation, _input_matrix, partition
from avc.systems.damping import modal_damping, rayleigh
from avc.systems.second_order import SecondOrderSystem

AXES = "xyz"


class PiezoPlant:
    """Plant of a piezoelectric :class:`~avc.cuf.structure.Structure`.

    Parameters
    ----------
    structure : Structure
    inputs : list of str, optional
        Driven electrodes (default: the actuators).
    base : ``"x"``, ``"y"`` or ``"z"``, optional
        Add the base acceleration along this axis as the last input.
    electrodes : str
        Electrical condition of the other electrodes (``open``, ``short``, ``thesis``).
    rayleigh : (alpha, beta), optional
        Rayleigh damping (thesis eq. 2.60, Table 11).
    stiffness : ``"K_uu"`` or ``"K_cond"``
        Reading of the Rayleigh stiffness term (:mod:`avc.systems.damping`).
    zeta : float or array, optional
        Modal damping ratios instead of Rayleigh damping (first ``len(zeta)`` modes,
        or ``n_damped`` modes for one ratio).
    """

    def __init__(self, structure, inputs=None, base=None, electrodes="open", rayleigh=None,
                 stiffness="K_uu", zeta=None, n_damped=None):
        if base is not None and base not in AXES:
            raise InvalidRequestError(f"base axis {base!r}: expected x, y or z", key="base")
        if rayleigh is not None and zeta is not None:
            raise InvalidRequestError("give Rayleigh or modal damping, not both", key="damping")
        self.structure = structure
        self.part = part = partition(structure, inputs, electrodes)
        self.base = base
        self.damping = dict(rayleigh=rayleigh, stiffness=stiffness, zeta=zeta, n_damped=n_damped)
        self.idx = np.concatenate([part.u, part.p])
        self.nu = len(part.u)
        self.sensors = list(part.outputs)
        self.implicit = ImplicitCondensation(part)
        self.system = self._damp(self._build())

    # -- the uncondensed system ----------------------------------------------------------
    def _r(self) -> np.ndarray:
        """Unit base translation on the free displacements u."""
        dm = self.structure.dofmap
        r_full = np.zeros(dm.n_dofs)
        r_full[dm.dof_field == AXES.index(self.base)] = 1.0
        T = self.part.setup.T
        return (T.T @ r_full)[self.part.u]

    def _inputs(self):
        B = -_input_matrix(self.part, self.idx)
        names = list(self.part.inputs)
        if self.base is not None:
            Muu = self.part.M[self.part.u][:, self.part.u]
            b = np.zeros(len(self.idx))
            b[:self.nu] = -(Muu @ self._r())
            B = np.column_stack([B, b])
            names.append(f"base_a{self.base}")
        return B, names

    def _outputs(self):
        n = len(self.idx)
        rows_d, rows_v, names = [], [], []
        for s in self.sensors:
            rows_d.append(sp.csr_matrix(([1.0], ([0], [self.nu + self.part.outputs[s]])), shape=(1, n)))
            rows_v.append(sp.csr_matrix((1, n)))
            names.append(s)
        T = self.part.setup.T
        zero = sp.csr_matrix((3, n))
        for name, P in self.structure.probes.items():
            Pq = sp.csr_matrix((P[:3] @ T)[:, self.idx])
            rows_d += [Pq, zero]
            rows_v += [zero, Pq]
            names += [f"{name}_u{a}" for a in AXES] + [f"{name}_v{a}" for a in AXES]
        return sp.vstack(rows_d).tocsr(), sp.vstack(rows_v).tocsr(), names

    def _build(self) -> SecondOrderSystem:
        K = self.part.K[self.idx][:, self.idx]
        M = self.part.M[self.idx][:, self.idx]
        B, inputs = self._inputs()
        C_d, C_v, outputs = self._outputs()
        return SecondOrderSystem(M, None, K, B, C_d, C_v, inputs=inputs, outputs=outputs)

    def _damp(self, sys, K_uu=None):
        d = self.damping
        if d["rayleigh"] is not None:
            alpha, beta = d["rayleigh"]
            if K_uu is None:
                return rayleigh(sys, alpha, beta, d["stiffness"])
            K = K_uu if d["stiffness"] == "K_uu" else sys.K
            return sys.with_damping(alpha * sys.M + beta * K, name=f"rayleigh {d['stiffness']} "
                                    f"(alpha={alpha:g}, beta={beta:g})")
        if d["zeta"] is not None:
            return modal_damping(sys, d["zeta"], d["n_damped"])
        return sys

    # -- the thesis's blocks ---------------------------------------------------------------
    @property
    def G_act(self) -> np.ndarray:
        """Forces on u for 1 V on each driven electrode (eq. 3.1), (n_u, n_inputs)."""
        return self.implicit.G_act

    @property
    def G_sen(self) -> np.ndarray:
        """Free potentials per unit displacement, ``-K_pp^-1 K_pu`` (eq. 2.59), dense (n_p, n_u)."""
        Kpu = self.implicit.A[self.nu:, :self.nu]
        return -self.implicit.lu_pp.solve(Kpu.toarray())

    @property
    def G_sel(self) -> np.ndarray:
        """Selection of the sensor potentials among the free potentials, (n_sensors, n_p)."""
        S = np.zeros((len(self.sensors), len(self.part.p)))
        for i, s in enumerate(self.sensors):
            S[i, self.part.outputs[s]] = 1.0
        return S

    def condensed(self) -> SecondOrderSystem:
        """The explicitly condensed system of eq. 2.72: volts (and base) in, sensor volts out.

        Dense K_cond (small models only, :class:`ExplicitCondensation`); the same damping.
        """
        ex = ExplicitCondensation(self.part)
        B = ex.G_act
        if self.base is not None:
            B = np.column_stack([B, -(ex.M @ self._r())])
        S = self.G_sel
        C = S @ ex.G_sen
        F = np.zeros((len(self.sensors), B.shape[1]))
        F[:, :ex.G_feed.shape[1]] = S @ ex.G_feed
        sys = SecondOrderSystem(sp.csr_matrix(ex.M), None, sp.csr_matrix(ex.K_cond), B, C_d=C, F=F,
                                inputs=self.system.inputs, outputs=list(self.sensors))
        K_uu = self.part.K[self.part.u][:, self.part.u]
        return self._damp(sys, K_uu)

    def G_g(self, omega, method: str = "exact", **kw):
        """Global transfer function (eq. 2.72) from the electrode voltages to the sensor voltages,
        as a ``control.FrequencyResponseData`` at ``omega`` (rad/s)."""
        return self.select(self.part.inputs, self.sensors).frequency_response(omega, method, **kw)

    def select(self, inputs=None, outputs=None) -> SecondOrderSystem:
        """The plant's system restricted to the named inputs and outputs."""
        sys = self.system
        ii = _positions(sys.inputs, inputs, "input")
        oo = _positions(sys.outputs, outputs, "output")
        return SecondOrderSystem(sys.M, sys.D, sys.K, sys.B[:, ii], sys.C_d[oo], sys.C_v[oo], sys.F[np.ix_(oo, ii)],
                                 sys.D_lowrank, [sys.inputs[i] for i in ii], [sys.outputs[o] for o in oo],
                                 sys.damping_name)


def _positions(names, wanted, what):
    if wanted is None:
        return list(range(len(names)))
    out = []
    for w in wanted:
        matches = [i for i, n in enumerate(names) if n == w] or \
            [i for i, n in enumerate(names) if n.startswith(f"{w}_")]
        if not matches:
            raise InvalidRequestError(f"no {what} {w!r}; the plant has {', '.join(names)}", key=what)
        out.extend(matches)
    return out
