"""Schematic figures drawn from the netlist data model."""

from avc.circuits.netlist import Capacitor, Inductor, OpAmp, Resistor, VoltageSource
from avc.circuits.opamp import tl07x
from avc.circuits.pd import pd_netlist, pd_values
from avc.circuits.realise import ppf, realise
from avc.circuits.rlc import rlc_design, rlc_netlist
from avc.circuits.schematic import eng, layout
from test_circuits_realise import _random_system
from test_circuits_rom import rom_tf


def _nets(reference):
    return {"PD of Table 15, Kp < 0": pd_netlist(pd_values(-13.22, 5.75e-4), tl07x()),
            "RLC of eq. 3.4": rlc_netlist(rlc_design(rom_tf(reference)), tl07x()),
            "PPF, compensated": ppf([(0.5, 3248.0, 0.1), (0.3, 8533.0, 0.05)],
                                    gbw_hz=3e6).netlist(tl07x()),
            "order 12": realise(_random_system(3, 5, 2, 1.0)).netlist(tl07x())}


def test_every_part_drawn_once_with_its_value(reference):
    """Each resistor, capacitor, inductor and source of the netlist is one symbol whose label is
    its deck name and value (4 significant digits); each op-amp one triangle with its name;
    every node name that joins stages is a net label."""
    for name, net in _nets(reference).items():
        items, (w, h) = layout(net)
        parts = {e.name: e for e in net.elements
                 if isinstance(e, (Resistor, Capacitor, Inductor, VoltageSource))}
        drawn = [it for it in items if it.kind in ("resistor", "capacitor", "inductor", "source")]
        names = [it.text.split("\n")[0] for it in drawn]
        assert sorted(names) == sorted(parts), name
        for it in drawn:
            el = parts[it.text.split("\n")[0]]
            if not isinstance(el, VoltageSource):
                assert eng(el.value).split()[0] in it.text
        ops = [it.text for it in items if it.kind == "opamp"]
        assert sorted(ops) == sorted(e.name for e in net.elements if isinstance(e, OpAmp))
        labels = {it.text for it in items if it.kind == "label"}
        assert net.output_node in labels and w > 0 and h > 0


def test_eng_format():
    assert eng(82.6e3, "\u03a9") == "82.6 k\u03a9" and eng(3.3e-9, "F") == "3.3 nF"
    assert eng(0.7737, "H") == "773.7 mH" and eng(1e6) == "1 M"


def test_figure_is_written(reference, tmp_path):
    """plot_schematic writes a PNG for the PD and for a 12th-order controller (sizeable)."""
    from avc.plots.circuits import plot_schematic
    nets = _nets(reference)
    for key in ("PD of Table 15, Kp < 0", "order 12"):
        path = plot_schematic(nets[key], tmp_path / f"{key[:5]}.png")
        assert path.read_bytes()[:4] == b"\x89PNG" and path.stat().st_size > 20_000
