"""Error measures between a circuit's response and its transfer function.

References
----------
NRMSE normalised by the range of the reference, as in the fit metrics of
thesis Section 2.3.2 (Figure 64 compares the RLC and the transfer-function
step responses).
"""

from __future__ import annotations

import numpy as np


def nrmse(reference, test):
    """``rms(test - reference) / (max(reference) - min(reference))``."""
    reference, test = np.asarray(reference, float), np.asarray(test, float)
    return float(np.sqrt(np.mean((test - reference) ** 2)) / np.ptp(reference))


def peak_relative_error(reference, test):
    """``max |test - reference| / max |reference|`` (complex responses)."""
    reference, test = np.asarray(reference, complex), np.asarray(test, complex)
    return float(np.max(np.abs(test - reference)) / np.max(np.abs(reference)))


def tf_response(tf, f_hz):
    """Complex response of a SISO ``control.TransferFunction`` at ``f_hz``."""
    return np.asarray(tf(2j * np.pi * np.asarray(f_hz, float)), complex).ravel()


def tf_step(tf, t):
    """Unit-step response of ``tf`` on the uniform grid ``t`` (from t = 0)."""
    import control
    return np.asarray(control.step_response(tf, T=np.asarray(t, float)).outputs, float).ravel()
