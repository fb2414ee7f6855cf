"""Passive RC low-pass filters of first and second order (Figure 34).

First order: ``1 / (1 + s R1 C1)``, corner ``f_c = 1 / (2 pi R1 C1)`` (eq. 2.96).
Two cascaded RC stages (the second loading the first):

    H(s) = 1 / (R1 C1 R2 C2 s^2 + (R1 C1 + R2 C2 + R1 C2) s + 1)

whose ``w_n = 1 / sqrt(R1 C1 R2 C2)``.  The thesis's eq. 2.97,
``f_c = 1 / (2 pi sqrt(sum R_i C_i))``, is not dimensionally a frequency for
two stages; :func:`rc_corner_hz` gives the -3 dB frequency of the exact
``H`` instead, and :func:`rc_natural_hz` gives ``w_n / 2 pi``.

References
----------
Thesis Section 2.3.5.2, Figure 34, eqs. 2.96 and 2.97.
"""

from __future__ import annotations

import math

import numpy as np

from avc.circuits.netlist import GROUND, Capacitor, Netlist, Resistor, Step, VoltageSource, \
    check_value
from avc.errors import InvalidRequestError


def rc_lowpass_tf(stages):
    """``control.TransferFunction`` of one or two RC stages ``[(R1, C1), (R2, C2)]``."""
    import control
    (r1, c1), *rest = _checked(stages)
    if not rest:
        return control.tf([1.0], [r1 * c1, 1.0])
    r2, c2 = rest[0]
    return control.tf([1.0], [r1 * c1 * r2 * c2, r1 * c1 + r2 * c2 + r1 * c2, 1.0])


def rc_corner_hz(stages):
    """-3 dB frequency (Hz): eq. 2.96 for one stage, exact for two."""
    (r1, c1), *rest = _checked(stages)
    if not rest:
        return 1.0 / (2.0 * math.pi * r1 * c1)
    den = rc_lowpass_tf(stages).den[0][0]
    a, b = den[0], den[1]
    # |1 + j b w - a w^2|^2 = 2  ->  a^2 x^2 + (b^2 - 2a) x - 1 = 0 with x = w^2
    x = (-(b * b - 2 * a) + math.sqrt((b * b - 2 * a) ** 2 + 4 * a * a)) / (2 * a * a)
    return math.sqrt(x) / (2.0 * math.pi)


def rc_natural_hz(stages):
    """``1 / (2 pi sqrt(prod R_i C_i))``: the corner for one stage, w_n/2pi for two."""
    taus = [r * c for r, c in _checked(stages)]
    return 1.0 / (2.0 * math.pi * float(np.prod(taus)) ** (1.0 / len(taus)))


def rc_lowpass_netlist(stages, wave=None):
    """Deck ``VIN -> out`` of the one- or two-stage RC low-pass."""
    stages = _checked(stages)
    nodes = ["in"] + [f"n{k + 1}" for k in range(len(stages) - 1)] + ["out"]
    elements = [VoltageSource("VIN", "in", GROUND, dc=0.0, ac=1.0, wave=wave or Step())]
    for k, (r, c) in enumerate(stages):
        elements += [Resistor(f"R{k + 1}", nodes[k], nodes[k + 1], r),
                     Capacitor(f"C{k + 1}", nodes[k + 1], GROUND, c)]
    what = f"RC low-pass of order {len(stages)}, corner {rc_corner_hz(stages):.6g} Hz"
    return Netlist(implements=what, input_source="VIN", output_node="out",
                   elements=tuple(elements))


def _checked(stages):
    stages = [(check_value(r, "R", True), check_value(c, "C", True)) for r, c in stages]
    if len(stages) not in (1, 2):
        raise InvalidRequestError("an RC low-pass has one or two stages")
    return stages
