"""The loops a controller is checked in: continuous (with the loop delay), sampled, analog.

A plant (a ``control.StateSpace`` with one input, feedthrough allowed: the static part of the modes a
modal model truncates; its first output is the loop's sensor, any further ones are signals the
settling limit can name, :mod:`avc.tuning.settling`) is put in a real modal form whose 2 x 2 blocks are its modes
(:class:`ModalPlant`), so that every closed-loop eigenvalue can be attributed to the plant modes by
its participation factors. Around it, with ``u = -C y`` (:mod:`avc.tuning.controllers`):

* **continuous loop**: the plant behind the Pade approximant of the loop delay (at its input);
* **sampled loop** at ``ts``: the plant discretised exactly by zero-order hold, the controller by
  Tustin's rule, the command computed from the samples up to the previous one (one sample of
  computation delay), and the feedthrough seeing the previous input, as ``avc.simulate``'s loop
  runs (:func:`sampled_matrix`);
* **analog loop**: the plant in series with a given linear factor (the op-amp stages and the
  sensing chain, built by :func:`avc.api.analog_factor`), no delay.

The closed-loop matrix of ``y = C_p x + D_p u``, ``u = -(C_k x_k + D_k y)`` is, with
``E = 1 / (1 + D_p D_k)``::

    [[A_p - E D_k B_p C_p, -E B_p C_k],
     [E B_k C_p,           A_k - E D_p B_k C_k]].

References
----------
Perez-Arriaga, I. J., Verghese, G. C., Schweppe, F. C. (1982). Selective modal analysis with
applications to electric power systems. IEEE Trans. PAS 101(9) (participation factors).
Franklin, G. F., Powell, J. D., Workman, M. (1998). Digital Control of Dynamic Systems, 3rd ed.,
Sections 4.3 (ZOH) and 6.3 (Tustin). Thesis Section 3.6.3 (the sampled loop at 20 us).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from avc.errors import InvalidRequestError
from avc.tuning.controllers import pade_ss

#: A mode is "seen" by the actuator -> sensor pair when its resonant peak is at least this fraction
#: of the largest one (the thesis plate's torsion modes have exactly zero residue).
SEEN_FRACTION = 1e-2
#: A mode whose input and output coupling ``|B_b| |C_b|`` is below this fraction of the largest is
#: decoupled from the loop to rounding (uncontrollable or unobservable: a torsion mode of a symmetric
#: patch pair): its closed-loop eigenvalues are its open-loop ones in every loop, so it is left out.
DECOUPLED = 1e-12


class ModalPlant:
    """A stable plant (one input; the first output is the loop's sensor) in real modal form: one 2 x 2
    block per oscillatory mode.

    Attributes
    ----------
    A, B, C, D : arrays
        The actuator -> sensor plant.
    signals, Cz, Dz : list of str, arrays
        The further outputs' names and rows (:mod:`avc.tuning.settling`).
    blocks : list of (start, stop)
        State ranges of the modes, by increasing natural frequency; real poles are 1 x 1 blocks.
    wn, zeta : arrays
        Natural frequency (rad/s) and damping ratio of every block.
    peak : array
        The block's own resonant peak ``|C_b (j w_n - A_b)^-1 B_b|``.
    decoupled : list of complex
        Open-loop poles (upper half plane) of the modes left out: coupled to the loop below
        :data:`DECOUPLED` (their closed-loop poles are these, in every loop; ``G(s)`` is unchanged
        to rounding). The closed-loop matrices are smaller by two states each (the eigen-solves of
        the design cost the cube of their size).
    """

    def __init__(self, plant, name=""):
        import control
        from avc.tuning.plants import as_statespace, real_modal_form
        p = as_statespace(plant, outputs=True)
        A, B, C, D = (np.asarray(m, float) for m in (p.A, p.B, p.C, p.D))
        if np.any(np.linalg.eigvals(A).real >= 0):
            raise InvalidRequestError(f"the plant {name} is not stable; the design needs stable plants")
        dc = float(D[0, 0] - (C[:1] @ np.linalg.solve(A, B))[0, 0])
        if not dc > 0:
            raise InvalidRequestError(f"the plant {name} has the static gain {dc:.4g}: the loop u = -C y needs "
                                      "the loop plant, whose static gain is positive (multiply by -1: avc tune "
                                      "--gain -1, avc.api.loop_plant)")
        Am, Bm, Cm = real_modal_form(A, B, C)
        self.D = float(D[0, 0])
        self.name = name
        self.signals = list(p.output_labels[1:])
        blocks, i, n = [], 0, Am.shape[0]
        while i < n:
            k = 2 if i + 1 < n and abs(Am[i, i + 1]) > 0 else 1
            blocks.append((i, i + k))
            i += k
        # a mode stays when it couples the input to the sensor or to any further output
        coupling = np.array([[np.linalg.norm(Bm[a:b]) * np.linalg.norm(Cm[r, a:b]) for a, b in blocks]
                             for r in range(Cm.shape[0])])
        top = coupling.max(axis=1, keepdims=True)
        keep = np.any(coupling > DECOUPLED * np.where(top > 0, top, np.inf), axis=0)
        self.decoupled = [complex(np.linalg.eigvals(Am[a:b, a:b])[0]) for (a, b), k in zip(blocks, keep) if not k]
        self.decoupled = [p if p.imag >= 0 else p.conjugate() for p in self.decoupled]
        idx = np.concatenate([np.arange(a, b) for (a, b), k in zip(blocks, keep) if k])
        self.A, self.B, self.C = Am[np.ix_(idx, idx)], Bm[idx], Cm[:1, idx]
        self.Cz, self.Dz = Cm[1:, idx], D[1:, 0]       # the further outputs (signals)
        self.blocks, i = [], 0
        for (a, b), k in zip(blocks, keep):
            if k:
                self.blocks.append((i, i + b - a))
                i += b - a
        lam = [np.linalg.eigvals(self.A[a:b, a:b])[0] for a, b in self.blocks]
        self.wn = np.abs(lam)
        self.zeta = np.array([-x.real / abs(x) if abs(x) > 0 else 1.0 for x in lam])
        self.peak = np.array([abs((self.C[:, a:b] @ np.linalg.solve(1j * w * np.eye(b - a) - self.A[a:b, a:b],
                                                                      self.B[a:b]))[0, 0])
                              for (a, b), w in zip(self.blocks, self.wn)])
        self.ss = control.ss(self.A, self.B, self.C, self.D)

    def seen_modes(self):
        """Indices (into :attr:`blocks`) of the oscillatory modes the pair sees, by frequency."""
        osc = [i for i, (a, b) in enumerate(self.blocks) if b - a == 2]
        if not osc:
            return []
        top = max(self.peak[i] for i in osc)
        return [i for i in osc if self.peak[i] >= SEEN_FRACTION * top]

    def targets(self, modes):
        """Blocks of the seen modes numbered ``modes`` (1-based, in frequency order)."""
        seen = self.seen_modes()
        bad = [m for m in modes if not 1 <= int(m) <= len(seen)]
        if bad or not modes:
            raise InvalidRequestError(f"target modes {list(modes)}: the plant {self.name} has {len(seen)} modes "
                                      f"the actuator-sensor pair sees (at "
                                      + ", ".join(f"{w / 2 / np.pi:.1f}" for w in self.wn[seen]) + " Hz)",
                                      key="target_modes")
        return [seen[int(m) - 1] for m in modes]

    def response(self, omega):
        """``G(j omega)`` (modal, O(n) per frequency)."""
        from avc.analysis.response import LoopResponse
        if not hasattr(self, "_resp"):
            self._resp = LoopResponse(self.ss)
        return self._resp(np.asarray(omega, float))


def series_input(A, B, C, D, F):
    """The plant ``(A, B, C, D)`` driven through ``F = (Af, Bf, Cf, Df)``: states ``[plant, F]``."""
    Af, Bf, Cf, Df = F
    n, m = A.shape[0], Af.shape[0]
    As = np.block([[A, B @ Cf], [np.zeros((m, n)), Af]])
    Bs = np.vstack([B @ Df, Bf])
    Cs = np.hstack([C, D * Cf])
    return As, Bs, Cs, float(D * Df[0, 0])


def closed_loop(P, K):
    """Closed-loop matrix of the plant ``P = (A, B, C, D)`` (scalar D) and ``u = -K y``."""
    Ap, Bp, Cp, Dp = P
    Ak, Bk, Ck, Dk = K
    Dk = float(np.ravel(Dk)[0])
    E = 1.0 / (1.0 + Dp * Dk)
    n, m = Ap.shape[0], Ak.shape[0]
    M = np.empty((n + m, n + m))
    M[:n, :n] = Ap - E * Dk * (Bp @ Cp)
    M[:n, n:] = -E * (Bp @ Ck)
    M[n:, :n] = E * (Bk @ Cp)
    M[n:, n:] = Ak - E * Dp * (Bk @ Ck)
    return M


def zoh(A, B, ts):
    """Exact zero-order-hold discretisation ``(Phi, Gamma)``."""
    n = A.shape[0]
    M = sla.expm(np.block([[A, B], [np.zeros((B.shape[1], n + B.shape[1]))]]) * ts)
    return M[:n, :n], M[:n, n:]


def tustin(K, ts):
    """Tustin (bilinear) discretisation of ``(A, B, C, D)`` (scipy's convention)."""
    Ak, Bk, Ck, Dk = K
    n = Ak.shape[0]
    if n == 0:
        return Ak, Bk, Ck, np.atleast_2d(Dk)
    Minv = np.linalg.inv(np.eye(n) - 0.5 * ts * Ak)
    return (Minv @ (np.eye(n) + 0.5 * ts * Ak), ts * Minv @ Bk, Ck @ Minv,
            np.atleast_2d(Dk) + 0.5 * ts * Ck @ Minv @ Bk)


def sampled_matrix(Pd, Kd):
    """Closed-loop matrix of the sampled loop: plant ``x+ = Phi x + Gamma w``, ``y = C x + D q``
    with ``q = w(k-1)``; controller ``xi+ = Ad xi + Bd y``; command ``r(k+1) = -(Cd xi + Dd y)``;
    ``w = r + d``. States ``[x, q, xi, r]``."""
    Phi, Gam, C, D = Pd
    Ad, Bd, Cd, Dd = Kd
    Dd = float(np.ravel(Dd)[0])
    n, m = Phi.shape[0], Ad.shape[0]
    M = np.zeros((n + m + 2, n + m + 2))
    M[:n, :n], M[:n, -1:] = Phi, Gam
    M[n, -1] = 1.0
    M[n + 1:n + 1 + m, :n], M[n + 1:n + 1 + m, n] = Bd @ C, Bd[:, 0] * D
    M[n + 1:n + 1 + m, n + 1:n + 1 + m] = Ad
    M[-1, :n], M[-1, n], M[-1, n + 1:n + 1 + m] = -Dd * C[0], -Dd * D, -Cd[0]
    return M


def participation(W, V):
    """Participation factors ``p_ij = conj(w_ij) v_ij / (w_j^H v_j)`` (states x eigenvalues)."""
    P = np.conj(W) * V
    return P / np.sum(P, axis=0)


@dataclass
class Loops:
    """One plant in its three loops (see the module docstring)."""

    plant: ModalPlant
    delay: float
    pade_order: int
    ts: float | None
    analog: tuple | None            # (Af, Bf, Cf, Df) of the analog loop's factor

    def __post_init__(self):
        p = self.plant
        if self.analog is not None and not isinstance(self.analog, tuple):
            f = self.analog                          # a python-control LTI
            import control
            f = control.ss(f)
            self.analog = tuple(np.asarray(m, float) for m in (f.A, f.B, f.C, f.D))
        self.continuous = series_input(p.A, p.B, p.C, p.D, pade_ss(self.delay, self.pade_order))
        if self.ts:
            Phi, Gam = zoh(p.A, p.B, self.ts)
            self.discrete = (Phi, Gam, p.C, p.D)
        self.analog_plant = None if self.analog is None else series_input(p.A, p.B, p.C, p.D, self.analog)

    def matrix(self, K, kind="continuous"):
        """Closed-loop matrix of the controller realisation ``K`` in loop ``kind``."""
        if kind == "continuous":
            return closed_loop(self.continuous, K)
        if kind == "analog":
            return closed_loop(self.analog_plant, K)
        return sampled_matrix(self.discrete, tustin(K, self.ts))


def modes_of(lam, W, V, blocks, discrete_ts=None):
    """For each state block: the eigenvalue with the largest participation in it (one each,
    distinct, by assignment), as ``(index, s, f_hz, zeta, participation)``; discrete eigenvalues
    are mapped to ``s = ln(z) / ts``."""
    from scipy.optimize import linear_sum_assignment
    P = np.abs(participation(W, V))
    cand = np.nonzero(lam.imag >= 0)[0]
    score = np.array([[P[a:b, j].sum() for j in cand] for a, b in blocks])
    rows, cols = linear_sum_assignment(-score)
    out = [None] * len(blocks)
    for r, c in zip(rows, cols):
        j = cand[c]
        s = np.log(lam[j]) / discrete_ts if discrete_ts else lam[j]
        out[r] = (int(j), complex(s), abs(s.imag) / (2 * np.pi), _zeta(s), float(score[r, c]))
    return out


def _zeta(s):
    return float(-s.real / abs(s)) if abs(s) > 0 else 1.0
