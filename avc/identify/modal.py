"""Modal table of a section-form model (thesis Table 13).

Each pole pair ``s^2 + 2 zeta wn s + wn^2`` with numerator ``a s + b`` gives
one row: ``wn``, ``zeta`` and the residue ``r = b / wn^2``, the coefficient
of ``wn^2 / (s^2 + 2 zeta wn s + wn^2)`` that Table 13 lists and that the
equivalent RLC branches of Section 3.4.2 use (``R_k = R_F / r``).

References
----------
.. [1] Thesis, Section 3.4.1, eq. 3.4 and Table 13; Section 2.3.5.1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Mode:
    """One pole pair of an estimate (physical units).

    Attributes
    ----------
    wn_rad_s : float
        Natural frequency ``|p|``.
    zeta : float
        Damping ratio ``-Re(p) / |p|``.
    residue : float, or ndarray (several inputs)
        ``b / wn^2`` for each input (Table 13's ``r``).
    numerator : ndarray, shape (2,), or (n_u, 2) for several inputs
        ``(a, b)`` of ``(a s + b) / (s^2 + 2 zeta wn s + wn^2)`` for each input.
    redundant : bool
        The data do not need this pair: a spare pair of an over-modelled fit
        (see :func:`avc.identify.spare.redundant_groups`).
    """

    wn_rad_s: float
    zeta: float
    residue: object
    numerator: np.ndarray
    redundant: bool = False

    @property
    def f_hz(self) -> float:
        return self.wn_rad_s / (2 * np.pi)

    def to_dict(self) -> dict:
        siso = np.ndim(self.residue) == 0
        return {"wn_rad_s": float(self.wn_rad_s), "f_hz": float(self.f_hz),
                "zeta": float(self.zeta),
                "residue": float(self.residue) if siso else [float(r) for r in self.residue],
                "numerator": np.asarray(self.numerator, float).tolist(),
                "redundant": bool(self.redundant)}


def modal_table(model, omega_scale, redundant=()):
    """Rows for the complex pole pairs of ``model`` (scaled by ``omega_scale``), sorted by wn.

    A section with ``sigma >= omega`` holds two real poles, not a mode, and has
    no row.  ``redundant`` holds the indices of the pairs to flag as redundant.
    """
    rows = []
    siso = model.theta.shape[0] == 1
    for j, (sg, om) in enumerate(zip(model.sigma, model.omega)):
        if sg >= om:
            continue
        a = model.theta[:, 2 * j] * omega_scale
        b = model.theta[:, 2 * j + 1] * omega_scale ** 2
        wn = om * omega_scale
        residue, numerator = b / wn ** 2, np.column_stack([a, b])
        if siso:                        # one input: plain values (see TfestResult)
            residue, numerator = float(residue[0]), numerator[0]
        rows.append(Mode(wn_rad_s=float(wn), zeta=float(sg / om), residue=residue,
                         numerator=numerator, redundant=j in redundant))
    return sorted(rows, key=lambda m: m.wn_rad_s)
