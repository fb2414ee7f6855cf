"""The pure function that turns a :class:`~avc.circuits.netlist.Netlist` into SPICE text.

The deck begins with the comment lines ``* implements: ...``,
``* input: VIN`` and ``* output: out`` (the first line of a SPICE deck is its
title, here a comment), then subcircuits, elements, optional analyses and
``.end``.  It never contains a ``.control`` block.
"""

from __future__ import annotations

from avc.circuits.netlist import (VCVS, Capacitor, Inductor, Instance, LimitedTransconductance,
                                  Netlist, OpAmp, Pwl, RailClamp, Resistor, Sine, Step,
                                  Subcircuit, VoltageSource, check_text, check_value)
from avc.errors import InvalidRequestError


def fmt(value):
    """A number as SPICE text, 12 significant digits (``1e-06``, ``82600``)."""
    return format(check_value(value), ".12g")


def _wave(w):
    if isinstance(w, Step):
        t1 = w.delay + w.rise
        return f"PWL(0 0 {fmt(w.delay)} 0 {fmt(t1)} {fmt(w.amplitude)})" if w.delay > 0 else \
            f"PWL(0 0 {fmt(t1)} {fmt(w.amplitude)})"
    if isinstance(w, Pwl):
        return "PWL(" + " ".join(f"{fmt(t)} {fmt(v)}" for t, v in zip(w.times, w.values)) + ")"
    if isinstance(w, Sine):
        return f"SIN({fmt(w.offset)} {fmt(w.amplitude)} {fmt(w.frequency)} {fmt(w.delay)})"
    raise InvalidRequestError(f"unknown waveform {w!r}")


def element_line(el, opamp=None):
    """One SPICE line for one element (``opamp`` resolves :class:`OpAmp` instances)."""
    if isinstance(el, (Resistor, Capacitor, Inductor)):
        return f"{el.name} {el.n1} {el.n2} {fmt(el.value)}"
    if isinstance(el, VoltageSource):
        line = f"{el.name} {el.npos} {el.nneg} DC {fmt(el.dc)}"
        if el.ac:
            line += f" AC {fmt(el.ac)}"
        return line + (f" {_wave(el.wave)}" if el.wave is not None else "")
    if isinstance(el, VCVS):
        return f"{el.name} {el.npos} {el.nneg} {el.cpos} {el.cneg} {fmt(el.gain)}"
    if isinstance(el, LimitedTransconductance):
        return (f"{el.name} 0 {el.nout} I={fmt(el.imax)}*tanh({fmt(el.gm)}"
                f"*V({el.cpos},{el.cneg})/{fmt(el.imax)})")
    if isinstance(el, RailClamp):
        v = f"V({el.node})"
        return (f"{el.name} {el.node} 0 I={fmt(el.conductance)}*(max({v}-({fmt(el.high)}),0)"
                f"+min({v}-({fmt(el.low)}),0))")
    if isinstance(el, Instance):
        return f"{el.name} {' '.join(el.nodes)} {el.subckt}"
    if isinstance(el, OpAmp):
        return f"{el.name} {' '.join(opamp.instance_nodes(el))} {opamp.name}"
    raise InvalidRequestError(f"cannot write element {el!r}")


def subcircuit_lines(sub: Subcircuit):
    """``.subckt`` ... ``.ends`` lines."""
    return ([f".subckt {sub.name} {' '.join(sub.pins)}"]
            + [element_line(e) for e in sub.elements] + [f".ends {sub.name}"])


def write_spice(netlist: Netlist, analyses=()):
    """SPICE text of ``netlist``, with optional analysis lines.

    Parameters
    ----------
    netlist : Netlist
    analyses : sequence
        Objects with a ``spice()`` method (:class:`avc.circuits.ngspice.Tran`,
        :class:`avc.circuits.ngspice.AC`).

    Returns
    -------
    str
        The deck, ending with ``.end`` and a newline.
    """
    lines = [f"* implements: {netlist.implements}",
             f"* input: {netlist.input_source}",
             f"* output: {netlist.output_node}"]
    lines += [f"* {check_text(n, 'note')}" for n in netlist.notes]
    op = netlist.opamp
    if op is not None:
        lines.append(f"* op-amp: {op.describe()}")
    includes = tuple(netlist.includes) + (tuple(op.includes) if op is not None else ())
    lines += [f'.include "{check_text(p, "include path")}"' for p in includes]
    subs = list(netlist.subcircuits)
    if op is not None and op.subcircuit() is not None:
        subs.insert(0, op.subcircuit())
    for sub in subs:
        lines += subcircuit_lines(sub)
    supplies = tuple(op.supplies) if op is not None else ()
    lines += [element_line(e, op) for e in tuple(netlist.elements) + supplies]
    lines += [a.spice() for a in analyses]
    lines.append(".end")
    return "\n".join(lines) + "\n"
