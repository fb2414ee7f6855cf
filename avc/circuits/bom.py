"""Bill of materials of a netlist, with the standard parts chosen for it."""

from __future__ import annotations

import csv
import io

from avc.circuits.netlist import Capacitor, Inductor, Resistor

_UNITS = {Resistor: "ohm", Capacitor: "F", Inductor: "H"}


def bill_of_materials(netlist, choices=()):
    """Rows ``{part, kind, value, unit, standard, error}`` for every passive part and op-amp.

    ``choices`` (:class:`~avc.circuits.eseries.PartChoice`, keyed by deck part
    name through their ``name``) adds the standard part and its value error.
    """
    by_name = {c.name: c for c in choices}
    rows = []
    for el in netlist.elements:
        if type(el) in _UNITS:
            c = by_name.get(el.name)
            rows.append(dict(part=el.name, kind=type(el).__name__, value=el.value,
                             unit=_UNITS[type(el)],
                             standard="" if c is None else f"{c.standard:g} ({c.kind})",
                             error="" if c is None else f"{c.error:+.2%}"))
    n_op = netlist.opamp_count()
    if n_op:
        rows.append(dict(part=f"{n_op} op-amps", kind="OpAmp", value=n_op, unit="",
                         standard=netlist.opamp.describe(), error=""))
    return rows


def bom_csv(rows):
    """The rows as CSV text."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, ["part", "kind", "value", "unit", "standard", "error"],
                            lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({**row, "value": f"{row['value']:.6g}"})
    return buf.getvalue()


def part_changes(ideal, realised, series):
    """:class:`~avc.circuits.eseries.PartChoice` rows pairing two netlists of the same structure.

    ``ideal`` and ``realised`` are the decks before and after snapping to
    standard values (same part names); resistors come from ``series``,
    capacitors and inductors from E12 (as in :mod:`avc.circuits.eseries`).
    """
    from avc.circuits.eseries import PartChoice
    values = {e.name: e.value for e in realised.elements if type(e) in _UNITS}
    if set(values) != {e.name for e in ideal.elements if type(e) in _UNITS}:
        raise ValueError("the two netlists do not have the same parts")
    return [PartChoice(e.name, e.value, values[e.name], values[e.name],
                       series if isinstance(e, Resistor) else "E12")
            for e in ideal.elements if type(e) in _UNITS]
