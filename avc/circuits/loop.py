"""The closed loop of Figure 73: RLC plant, PD controller and disturbance.

Nodes: the disturbance ``VIN`` is inverted by U0 (the thesis instead applied
a negative step), U4 sums ``-V_in`` and the actuation ``V_act`` into the
plant input ``V_sum = V_in - V_act`` (eq. 3.10 with U0), the RLC block makes
``V_o = G(s) V_sum`` at ``out``, and U1-U3 make ``V_act = C(s) V_o``
(eqs. 3.11-3.13).  From ``VIN`` to ``out`` the deck realises

    G_CL(s) = G(s) / (1 + C(s) G(s))                         (eq. 3.9)

References
----------
Thesis Section 3.6.1, Figure 73, eqs. 3.9-3.14.
"""

from __future__ import annotations

from avc.circuits.netlist import GROUND, Netlist, Step, VoltageSource
from avc.circuits.pd import PDValues, describe_pd, pd_block
from avc.circuits.rlc import RLCDesign, describe_rlc, rlc_block
from avc.circuits.stages import inverting_adder, inverting_amplifier


def loop_transfer_function(plant, controller):
    """``G / (1 + C G)`` (eq. 3.9) for python-control transfer functions."""
    import control
    return control.feedback(plant, controller)


def loop_netlist(design: RLCDesign, pd: PDValues, opamp, source="G(s)", wave=None,
                 r_sum=10e3):
    """Deck ``VIN -> out`` realising +G/(1 + C G) for a disturbance at the plant input."""
    vin = VoltageSource("VIN", "in", GROUND, dc=0.0, ac=1.0, wave=wave or Step())
    elements = (vin,)
    elements += inverting_amplifier("U0", "in", "din", r_sum, r_sum)
    elements += inverting_adder("U4", [("din", r_sum), ("vact", r_sum)], "vsum", r_sum)
    elements += rlc_block(design, "vsum", "out")
    elements += pd_block(pd, "out", "vact")
    what = (f"closed loop G/(1+C G) of Figure 73, disturbance VIN at the plant input; "
            f"plant: {describe_rlc(design, source)}; controller: {describe_pd(pd)}")
    return Netlist(implements=what, input_source="VIN", output_node="out", elements=elements,
                   opamp=opamp)
