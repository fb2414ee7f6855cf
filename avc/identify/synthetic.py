"""Modal transfer functions in the residue form of thesis Table 13.

``G(s) = sum_i r_i wn_i^2 / (s^2 + 2 zeta_i wn_i s + wn_i^2)``, the form the
modal table of :func:`avc.identify.tfest` reports and the test and benchmark
cases are built from.

References
----------
.. [1] Thesis, Section 3.4.1, Table 13 and Section 3.4.2.
"""

from __future__ import annotations

import numpy as np

from avc.errors import InvalidRequestError


def modal_tf(f_hz, zeta, residue):
    """Transfer function ``sum_i r_i wn_i^2 / (s^2 + 2 zeta_i wn_i s + wn_i^2)``."""
    import control
    f_hz, zeta, residue = (np.atleast_1d(np.asarray(v, float)) for v in (f_hz, zeta, residue))
    if not f_hz.shape == zeta.shape == residue.shape or f_hz.ndim != 1 or not f_hz.size:
        raise InvalidRequestError("f_hz, zeta and residue must be 1-D arrays of one length")
    total = control.tf([0.0], [1.0])
    for f, z, r in zip(f_hz, zeta, residue):
        wn = 2 * np.pi * f
        total = total + control.tf([r * wn * wn], [1.0, 2 * z * wn, wn * wn])
    return total


def noisy_frd(tf, omega, relative_noise=0.0, seed=0):
    """FRD of ``tf`` at ``omega`` with complex Gaussian noise of the given relative RMS size.

    Each point gets ``H (1 + e)``, ``e`` complex normal with
    ``E|e|^2 = relative_noise^2``.
    """
    import control
    rng = np.random.default_rng(seed)
    h = np.asarray(tf(1j * np.asarray(omega, float))).ravel()
    e = (rng.standard_normal(h.size) + 1j * rng.standard_normal(h.size)) / np.sqrt(2)
    return control.FrequencyResponseData(h * (1 + relative_noise * e), omega)
