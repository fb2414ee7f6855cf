"""Modified nodal analysis of the netlists, against python-control and ngspice."""

import pytest

from avc.circuits.compare import peak_relative_error, tf_response
from avc.circuits.netlist import Netlist, RailClamp, VoltageSource
from avc.circuits.ngspice import AC, simulate
from avc.circuits.nodal import nodal_response
from avc.circuits.opamp import tl07x
from avc.circuits.pd import pd_netlist, pd_values
from avc.circuits.rlc import rlc_design, rlc_netlist
from avc.errors import InvalidRequestError
from test_circuits_rom import rom_tf


def test_rlc_and_pd_against_python_control_and_ngspice(reference):
    """RLC of eq. 3.4 and the Table 15 PD with a signed gain: nullor op-amps give G(j w) and
    C(j w) to 1e-9 of the peak (45 Hz-2.5 kHz); with the TL07x model's linear part (A0 2e5,
    GBW 3 MHz, Rout 100 ohm) the nodal response equals ngspice's AC to 1e-8 (same model)."""
    G = rom_tf(reference)
    design = rlc_design(G, caps=reference["circuits"]["rlc_capacitors_F"])
    v = pd_values(-13.22, 5.75e-4)
    for net, exact in ((rlc_netlist(design, tl07x()), G), (pd_netlist(v, tl07x()), v.transfer_function())):
        f, ac = simulate(net, [AC(45.0, 2500.0, 50)]).ac("out")
        assert peak_relative_error(tf_response(exact, f), nodal_response(net, f)) < 1e-9
        assert peak_relative_error(nodal_response(net, f, opamp="netlist"), ac) < 1e-8


def test_refuses_behavioural_elements():
    net = Netlist("x", "VIN", "a", (VoltageSource("VIN", "a", "0", ac=1.0),
                                     RailClamp("Bc", "a", -1.0, 1.0, 1.0)))
    with pytest.raises(InvalidRequestError, match="no linear model"):
        nodal_response(net, [100.0])
    with pytest.raises(InvalidRequestError, match="not in the netlist"):
        nodal_response(net, [100.0], node="nowhere")
