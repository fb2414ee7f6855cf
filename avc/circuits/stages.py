"""Op-amp building blocks shared by the generators.

Each function returns a tuple of elements; ``tag`` prefixes every component
and internal node so that blocks can be combined in one deck.  All stages
use the non-inverting input at ground.

References
----------
Thesis eqs. 2.90-2.95 (inverting adder, proportional amplifier,
differentiator with feedback capacitor C_F).
"""

from __future__ import annotations

from avc.circuits.netlist import GROUND, Capacitor, OpAmp, Resistor


def inverting_adder(tag, inputs, out, r_f, c_f=None):
    """``V_out = -sum(R_F / R_k V_k)`` (eq. 2.91); ``inputs`` is ``[(node, R_k), ...]``.

    With ``c_f`` a capacitor in parallel with ``R_F`` (a first-order low-pass).
    """
    inn = f"{tag}_n"
    elements = [Resistor(f"R{tag}_{k + 1}", node, inn, r) for k, (node, r) in enumerate(inputs)]
    elements.append(Resistor(f"R{tag}_f", inn, out, r_f))
    if c_f is not None:
        elements.append(Capacitor(f"C{tag}_f", inn, out, c_f))
    elements.append(OpAmp(f"X{tag}", GROUND, inn, out))
    return tuple(elements)


def inverting_amplifier(tag, vin, out, r_in, r_f):
    """``V_out = -(R_F / R_in) V_in`` (eq. 2.92)."""
    return inverting_adder(tag, [(vin, r_in)], out, r_f)


def differentiator(tag, vin, out, c_d, r_d, c_f=None):
    """``V_out/V_in = -R_d C_d s / (1 + R_d C_f s)`` (eq. 2.95, corrected).

    The thesis prints ``-C_d s / (R_F + C_F s)``; with the feedback impedance
    ``R_d || 1/(s C_f)`` the transfer function is the one above.
    """
    inn = f"{tag}_n"
    elements = [Capacitor(f"C{tag}_d", vin, inn, c_d), Resistor(f"R{tag}_d", inn, out, r_d)]
    if c_f is not None:
        elements.append(Capacitor(f"C{tag}_f", inn, out, c_f))
    elements.append(OpAmp(f"X{tag}", GROUND, inn, out))
    return tuple(elements)


def follower(tag, vin, out):
    """Unity-gain voltage follower (buffer): ``V_out = V_in`` without loading ``vin``."""
    return (OpAmp(f"X{tag}", vin, out, out),)
