"""Schematic layout of a netlist: drawing primitives placed from the data model alone.

Every op-amp becomes a stage: its triangle, the parts between its inverting input and its
output (feedback, stacked above) and the parts from another node into its inverting input
(inputs, on the left, each ending in the label of the node it comes from); its non-inverting
input goes to ground or to a node label (a follower's feedback is a wire).  Stages of one
section (op-amps named ``X<tag>_<k>``) share a row.  The parts no stage takes (RLC series
branches, RC ladders, the source) are drawn as chains between node labels, ending at ground
where they do.  Nodes that join stages are shown by their names, as net labels on a real
schematic, so any netlist of the data model can be drawn without routing wires.

:func:`layout` returns plain primitives (``Primitive``: kind, points, text); the matplotlib
renderer is :func:`avc.plots.circuits.plot_schematic`.
"""

from __future__ import annotations

from dataclasses import dataclass

from avc.circuits.netlist import GROUND, Capacitor, Inductor, OpAmp, Resistor, VoltageSource

_TWO = (Resistor, Capacitor, Inductor, VoltageSource)
_UNITS = {Resistor: "\u03a9", Capacitor: "F", Inductor: "H"}
_PREFIX = ((1e6, "M"), (1e3, "k"), (1.0, ""), (1e-3, "m"), (1e-6, "\u00b5"), (1e-9, "n"),
           (1e-12, "p"))
ROW = 1.0           # vertical pitch of stacked parts
CELL_W = 7.2        # width of one stage cell
COLUMNS = 3


@dataclass(frozen=True)
class Primitive:
    """``kind`` in line, resistor, capacitor, inductor, source, opamp, ground, dot, label;
    ``points`` its coordinates; ``text`` a label; ``align`` for labels (left/right/center)."""
    kind: str
    points: tuple
    text: str = ""
    align: str = "center"


def eng(value, unit=""):
    """``82.6 k\u03a9``-style text: four significant digits and an SI prefix."""
    mag = abs(value)
    for factor, prefix in _PREFIX:
        if mag >= factor * (1 - 1e-9):
            return f"{value / factor:.4g} {prefix}{unit}"
    return f"{value:.4g} {unit}"


def part_text(el):
    """Name and value of a two-terminal element (a source: its AC and step)."""
    if isinstance(el, VoltageSource):
        step = f", step {el.wave.amplitude:g} V" if getattr(el.wave, "amplitude", None) else ""
        return f"{el.name}\nAC {el.ac:g}{step}"
    return f"{el.name}\n{eng(el.value, _UNITS[type(el)])}"


def _group(op):
    name = op.name
    return name[:name.rfind("_")] if "_" in name[1:] else name


class _Canvas:
    def __init__(self):
        self.items = []

    def add(self, kind, *points, text="", align="center"):
        self.items.append(Primitive(kind, tuple(points), text, align))

    def part(self, el, x0, y, x1):
        """A horizontal two-terminal part from x0 to x1 at height y, body in the middle."""
        kind = {Resistor: "resistor", Capacitor: "capacitor", Inductor: "inductor",
                VoltageSource: "source"}[type(el)]
        mid, half = (x0 + x1) / 2, 0.5
        self.add("line", (x0, y), (mid - half, y))
        self.add(kind, (mid - half, y), (mid + half, y), text=part_text(el))
        self.add("line", (mid + half, y), (x1, y))

    def node_end(self, node, x, y, side):
        """Ground symbol or the node's label at a loose end (``side``: where the text goes)."""
        if node == GROUND:
            self.add("ground", (x, y))
        else:
            self.add("dot", (x, y))
            self.add("label", (x + (0.1 if side == "right" else -0.1), y), text=node,
                     align="left" if side == "right" else "right")


def _stage(canvas, op, inputs, feedback, x, y):
    """Draw one op-amp stage with its inverting pin at ``(x + 3.2, y)``."""
    pin_x, out_x, bus_x, obus_x = x + 3.2, x + 4.6, x + 2.8, x + 5.1
    tri_y = y - 0.4
    canvas.add("opamp", (pin_x, tri_y), (out_x, tri_y), text=op.name)
    canvas.add("line", (out_x, tri_y), (obus_x + 0.5, tri_y))
    canvas.node_end(op.out, obus_x + 0.5, tri_y, "right")
    canvas.add("line", (pin_x - 0.5, y - 0.8), (pin_x, y - 0.8))
    canvas.node_end(op.inp, pin_x - 0.5, y - 0.8, "left")
    top = y
    for k, el in enumerate(inputs):
        yk = y + k * ROW
        other = el.n1 if el.n2 == op.inn else el.n2
        canvas.part(el, x + 0.7, yk, bus_x)
        canvas.node_end(other, x + 0.7, yk, "left")
        top = yk
    canvas.add("line", (bus_x, y), (pin_x, y))
    fb_rows = feedback or ([None] if op.inn == op.out else [])
    base = top + 0.6
    for j, el in enumerate(fb_rows):
        yj = base + j * ROW
        if el is None:
            canvas.add("line", (bus_x, yj), (obus_x, yj))
        else:
            canvas.part(el, bus_x, yj, obus_x)
        top = yj
    if fb_rows:
        canvas.add("line", (obus_x, tri_y), (obus_x, top))
        canvas.add("dot", (obus_x, tri_y))
    canvas.add("line", (bus_x, y), (bus_x, top))


def _chains(elements):
    """Order the leftover two-terminal parts into chains (paths through nodes of degree 2)."""
    left = list(elements)
    chains = []
    while left:
        degree = {}
        for e in left:
            for n in e.nodes:
                if n != GROUND:
                    degree[n] = degree.get(n, 0) + 1
        start = next((e for e in left if any(degree.get(n, 0) == 1 for n in e.nodes)), left[0])
        node = next((n for n in start.nodes if degree.get(n, 0) == 1), start.nodes[0])
        chain, current = [], start
        while current is not None:
            left.remove(current)
            a, b = current.nodes if current.nodes[0] == node else current.nodes[::-1]
            chain.append((current, a, b))
            node = b
            current = None if node == GROUND or degree.get(node, 0) != 2 else \
                next((e for e in left if node in e.nodes), None)
        chains.append(chain)
    return chains


def layout(netlist, columns=COLUMNS):
    """Primitives of the schematic of ``netlist`` and its extent ``(width, height)``.

    Returns
    -------
    (list of Primitive, (float, float))
    """
    canvas = _Canvas()
    passives = [e for e in netlist.elements if isinstance(e, _TWO)]
    taken = set()
    stages = []
    for op in (e for e in netlist.elements if isinstance(e, OpAmp)):
        fb = [e for e in passives if set(e.nodes) == {op.inn, op.out} and e.name not in taken]
        taken |= {e.name for e in fb}
        ins = [e for e in passives if op.inn in e.nodes and e.name not in taken
               and op.inn != op.out and not isinstance(e, VoltageSource)]
        taken |= {e.name for e in ins}
        stages.append((op, ins, fb))
    groups = []
    for st in stages:
        if groups and _group(groups[-1][-1][0]) == _group(st[0]):
            groups[-1].append(st)
        else:
            groups.append([st])
    rows = []
    for g in groups:
        for k in range(0, len(g), columns):
            part = g[k:k + columns]
            if rows and len(rows[-1]) + len(part) <= columns and len(part) < columns:
                rows[-1] += part
            else:
                rows.append(list(part))
    y = 0.0
    for r in rows:
        heights = [ROW * (len(ins) + len(fb)) + 2.2 for _, ins, fb in r]
        y_pin = y - max(heights) + 1.6
        for k, (op, ins, fb) in enumerate(r):
            _stage(canvas, op, ins, fb, k * CELL_W, y_pin)
        y = y_pin - 1.8
    for chain in _chains([e for e in passives if e.name not in taken]):
        x = 0.7
        canvas.node_end(chain[0][1], x, y, "left")
        for el, _, b in chain:
            canvas.part(el, x, y, x + 2.0)
            x += 2.0
            if b == GROUND:
                canvas.add("ground", (x, y))
            else:
                canvas.add("dot", (x, y))
                canvas.add("label", (x, y + 0.25), text=b)
        y -= 1.6
    width = max(len(r) for r in rows) * CELL_W if rows else 0.0
    xs = [p[0] for it in canvas.items for p in it.points]
    return canvas.items, (max([width] + xs) + 1.0, -y + 0.5)


def extent(items):
    """``(xmin, xmax, ymin, ymax)`` of the primitives' points."""
    xs = [p[0] for it in items for p in it.points]
    ys = [p[1] for it in items for p in it.points]
    return min(xs), max(xs), min(ys), max(ys)
