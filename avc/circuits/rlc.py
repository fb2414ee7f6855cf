"""RLC equivalent of a transfer function (Section 3.4.2, Figure 63).

Each second-order mode is a series L-R-C driven by the plant input ``u``,
with ``L_i = 1 / (C_i w_i^2)`` and ``R_i = 2 zeta_i / (C_i w_i)``
(eq. 3.5), so that the capacitor voltage is
``V_C = w_i^2 / (s^2 + 2 zeta_i w_i s + w_i^2) u`` (eq. 2.89) and the
voltage at the L-R junction is ``V_C + V_R = (w_i^2 + 2 zeta_i w_i s) / (...) u``.
A mode's whole numerator ``a_i s + b_i`` is therefore

    a_i s + b_i = g_a (V_C + V_R) + g_c V_C,   g_a = a_i / (2 zeta_i w_i),
                                               g_c = b_i / w_i^2 - g_a.

The thesis keeps only ``b_i``: one tap with ``g_c = r_i`` and
``R_k,i = R_F / r_i`` (eq. 3.6) -- ``numerator="constant"`` reproduces it.
A real pole ``b / (s + p)`` is an R-C low-pass with ``R C = 1 / p`` and
weight ``b / p``; a direct term ``D`` weights the input itself.  Every tap
is buffered by a voltage follower so that the adder does not load it.  An
inverting adder SA sums the positive weights (``R_F / g``), a second
inverting adder SB sums SA's output (weight 1) and the negative weights, so
that ``V(out) = + sum g V`` = +H(s) exactly (the thesis instead fed a
negative input to its single inverting adder).

References
----------
Thesis Section 2.3.5.1 (eqs. 2.85-2.91), Section 3.4.2 (eqs. 3.5, 3.6),
Figure 63.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avc.circuits.modes import Mode, modal_decomposition
from avc.circuits.netlist import GROUND, Capacitor, Inductor, Netlist, Resistor, Step, \
    VoltageSource, check_value
from avc.circuits.sections import SignedSum
from avc.circuits.stages import follower
from avc.errors import InvalidRequestError

R_F = 1e3
THESIS_CAPS = (5e-6, 1e-6, 1e-6, 1e-6)


@dataclass(frozen=True)
class ModeCircuit:
    """Parts of one mode: C, L (None for a real pole), R, tap weights."""
    mode: Mode
    c: float
    l: float | None
    r: float
    g_a: float
    g_c: float


@dataclass(frozen=True)
class RLCDesign:
    """The RLC equivalent: one :class:`ModeCircuit` per mode, the direct term, R_F."""
    modes: tuple
    direct: float
    r_f: float
    numerator: str

    def taps(self):
        """``[(node, weight), ...]`` summed to the output (buffered node names)."""
        out = []
        for i, m in enumerate(self.modes, start=1):
            if m.g_a:
                out.append((f"m{i}af", m.g_a))
            if m.g_c:
                out.append((f"m{i}cf", m.g_c))
        return out

    def transfer_function(self):
        """The transfer function the circuit realises (ideal op-amps)."""
        import control
        total = control.tf(self.direct, 1)
        for m in self.modes:
            w, z = m.mode.wn, m.mode.zeta
            if m.mode.real:
                total = total + control.tf([m.g_c * w], [1.0, w])
            else:
                num = [m.g_a * 2 * z * w, (m.g_a + m.g_c) * w * w]
                total = total + control.tf(num, [1.0, 2 * z * w, w * w])
        return total


def default_caps(n):
    """The thesis's choice generalised: 5 uF for the lowest mode, 1 uF for the others."""
    return (THESIS_CAPS[0],) + (THESIS_CAPS[1],) * (n - 1)


def rlc_design(tf, caps=None, r_f=R_F, numerator="full"):
    """Design the RLC equivalent of ``tf`` (eqs. 3.5, 3.6).

    Parameters
    ----------
    tf : control.TransferFunction
        Stable, proper SISO transfer function with simple poles.
    caps : sequence of float, optional
        One capacitor per mode, lowest natural frequency first
        (default :func:`default_caps`).
    r_f : float
        Adder feedback resistor R_F (ohm).
    numerator : {"full", "constant"}
        Realise ``a_i s + b_i`` (default) or only ``b_i`` (the thesis).
    """
    if numerator not in ("full", "constant"):
        raise InvalidRequestError("numerator must be 'full' or 'constant'", key="numerator")
    modes, direct = modal_decomposition(tf)
    caps = default_caps(len(modes)) if caps is None else tuple(caps)
    if len(caps) != len(modes):
        raise InvalidRequestError(f"{len(modes)} modes need {len(modes)} capacitors, "
                                  f"got {len(caps)}", key="caps")
    circuits = tuple(_mode_circuit(m, check_value(c, "capacitor", True), numerator)
                     for m, c in zip(modes, caps))
    return RLCDesign(circuits, direct, check_value(r_f, "r_f", True), numerator)


def _mode_circuit(m: Mode, c, numerator):
    if m.real:
        return ModeCircuit(m, c, None, 1.0 / (c * m.wn), 0.0, m.residue)
    inductance = 1.0 / (c * m.wn ** 2)
    resistance = 2.0 * m.zeta / (c * m.wn)
    g_a = m.a / (2 * m.zeta * m.wn) if numerator == "full" else 0.0
    return ModeCircuit(m, c, inductance, resistance, g_a, m.residue - g_a)


def mode_elements(i, mc: ModeCircuit, inp):
    """Series L-R-C (or R-C) of mode ``i`` driven by ``inp``, with followers on its taps."""
    tap_a, tap_c = f"m{i}a", f"m{i}c"
    if mc.l is None:
        elements = [Resistor(f"RM{i}", inp, tap_c, mc.r)]
    else:
        elements = [Inductor(f"LM{i}", inp, tap_a, mc.l), Resistor(f"RM{i}", tap_a, tap_c, mc.r)]
    elements.append(Capacitor(f"CM{i}", tap_c, GROUND, mc.c))
    if mc.g_a:
        elements += follower(f"F{i}a", tap_a, f"{tap_a}f")
    if mc.g_c:
        elements += follower(f"F{i}c", tap_c, f"{tap_c}f")
    return elements


def rlc_block(design: RLCDesign, inp, out):
    """Elements realising ``V(out) = +H(s) V(inp)``."""
    elements = []
    for i, mc in enumerate(design.modes, start=1):
        elements += mode_elements(i, mc, inp)
    weights = design.taps() + ([(inp, design.direct)] if design.direct else [])
    return tuple(elements) + SignedSum.for_weights(weights, design.r_f).elements(out)


def describe_rlc(design: RLCDesign, source="H(s)"):
    which = "whole numerators a_i s + b_i" if design.numerator == "full" else \
        "constant numerators b_i only (thesis variant, not exact)"
    return (f"RLC equivalent of {source}, {len(design.modes)} modes, {which}, "
            f"R_F = {design.r_f:g} ohm")


def rlc_netlist(design: RLCDesign, opamp, source="H(s)", wave=None):
    """Deck ``VIN -> out`` realising +H(s) (Figure 63 with the fixes above)."""
    vin = VoltageSource("VIN", "in", GROUND, dc=0.0, ac=1.0, wave=wave or Step())
    return Netlist(implements=describe_rlc(design, source), input_source="VIN",
                   output_node="out", elements=(vin,) + rlc_block(design, "in", "out"),
                   opamp=opamp)


def mode_table(design: RLCDesign):
    """Rows ``(mode, wn, zeta, a, b, r, C, L, R, R_k)`` for reports."""
    rows = []
    for i, mc in enumerate(design.modes, start=1):
        m = mc.mode
        r_k = [design.r_f / abs(g) if g else np.inf for g in (mc.g_a, mc.g_c)]
        rows.append(dict(mode=i, wn_rad_s=m.wn, zeta=m.zeta, a=m.a, b=m.b, residue=m.residue,
                         C_F=mc.c, L_H=mc.l, R_ohm=mc.r, g_a=mc.g_a, g_c=mc.g_c,
                         R_k_a_ohm=r_k[0], R_k_c_ohm=r_k[1]))
    return rows
