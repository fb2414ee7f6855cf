"""Damping of second-order systems: Rayleigh (two readings) and modal.

The thesis builds the Rayleigh damping from the mechanical blocks (eq. 2.60),
``D = alpha M + beta K_uu``.  With the potentials condensed, the other reading is
``D = alpha M + beta K_cond`` (eq. 2.58).  Both are offered, by name:

``"K_uu"``
    ``alpha M + beta K_uu``: K_uu is K with the rows and columns of the algebraic
    (massless) unknowns removed.  On the modes of the piezoelectric system
    ``Phi^T K_uu Phi`` is *not* diagonal: the modal damping matrix is a small dense one.
``"K_cond"``
    ``alpha M + beta K`` with the whole K, potential blocks included.  Condensing
    the potentials of ``(K + s beta K) q + ...`` gives ``(1 + s beta) K_cond``: this
    is ``alpha M + beta K_cond`` on the displacements, kept sparse, and its modal
    damping matrix is diagonal, ``alpha + beta omega_i^2`` (eq. 2.61).  (The direct
    voltage feed of the potentials, ``G_feed``, becomes ``G_feed / (1 + s beta)``.)

:func:`modal_damping` gives each of the first modes a damping ratio through the
low-rank term ``M Phi diag(2 zeta omega) Phi^T M``, which damps no other mode.

Every method (exact and fast frequency response, modal and exact state space,
time integration) uses the one D of the system returned here.

References
----------
Thesis eqs. 2.58, 2.60-2.61; Chowdhury and Dasgupta (2003), Computation of Rayleigh
damping coefficients for large systems.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from avc.errors import InvalidRequestError

RAYLEIGH_READINGS = ("K_uu", "K_cond")


def rayleigh(sys, alpha: float, beta: float, stiffness: str = "K_uu"):
    """``sys`` with Rayleigh damping ``alpha M + beta K_stiffness`` (thesis eq. 2.60).

    Parameters
    ----------
    sys : SecondOrderSystem
    alpha : float
        Mass coefficient alpha_M (1/s).
    beta : float
        Stiffness coefficient beta_K (s).
    stiffness : ``"K_uu"`` or ``"K_cond"``
        Which stiffness (see the module docstring).
    """
    if stiffness not in RAYLEIGH_READINGS:
        raise InvalidRequestError(f"Rayleigh stiffness {stiffness!r}: expected one of {RAYLEIGH_READINGS}",
                                  key="stiffness")
    if not (np.isfinite(alpha) and np.isfinite(beta)) or alpha < 0 or beta < 0:
        raise InvalidRequestError(f"Rayleigh coefficients must be finite and >= 0, got {alpha}, {beta}",
                                  key="rayleigh")
    K = sys.K
    if stiffness == "K_uu":
        keep = np.zeros(sys.n)
        keep[sys.massive] = 1.0
        P = sp.diags(keep)
        K = P @ K @ P
    D = alpha * sys.M + beta * K
    return sys.with_damping(D, name=f"rayleigh {stiffness} (alpha={alpha:g}, beta={beta:g})")


def modal_damping(sys, zeta, n_modes: int | None = None):
    """``sys`` with damping ratio ``zeta[i]`` on its mode i (i < n_modes), no damping elsewhere.

    ``D = (M Phi) diag(2 zeta omega) (M Phi)^T`` is kept as a low-rank term, so that
    the system stays sparse; ``Phi^T D Phi = diag(2 zeta_i omega_i)``.
    """
    zeta = np.atleast_1d(np.asarray(zeta, float))
    n = n_modes or len(zeta)
    if len(zeta) == 1:
        zeta = np.full(n, zeta[0])
    if len(zeta) != n or np.any(zeta < 0):
        raise InvalidRequestError(f"expected {n} non-negative damping ratios, got {len(zeta)}", key="zeta")
    undamped = sys.with_damping(None)
    model = undamped.modal(n)
    U = sys.M @ model.Phi
    return undamped.with_damping(None, (U, 2 * zeta * model.omega), name=f"modal ({n} modes)")
