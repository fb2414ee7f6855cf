"""Shared helpers of the circuit tests: the thesis ROM (eq. 3.4) from the reference TOML."""

from __future__ import annotations

import numpy as np


def rom_tf(reference):
    """G_est(s) of eq. 3.4 built from ``[rom]``: gain, zero and pole quadratics."""
    import control
    rom = reference["rom"]
    num, den = np.array([rom["gain"]]), np.array([1.0])
    for q in rom["zeros"]:
        num = np.polymul(num, q)
    for q in rom["poles"]:
        den = np.polymul(den, q)
    return control.tf(num, den)
