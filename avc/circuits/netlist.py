"""Plain data model of a SPICE netlist.

Components hold node names and numeric values only; the SPICE text is
produced by the separate pure function :func:`avc.circuits.spice.write_spice`.
Every identifier (component, node, subcircuit name) is checked against
``[A-Za-z0-9_]+`` and every value must be a finite real number when the
object is built, so that no user text can reach a deck unchecked (ngspice
``.control`` blocks can run shell commands).

Component names begin with their SPICE letter: ``R``, ``C``, ``L``, ``V``
(voltage source), ``E`` (voltage-controlled voltage source), ``B``
(behavioural source) and ``X`` (subcircuit or op-amp instance).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from avc.errors import InvalidRequestError

_IDENT = re.compile(r"[A-Za-z0-9_]+\Z")
_FORBIDDEN = ("\n", "\r", '"', "'", "`", ".control", ".endc", "ng_script")

GROUND = "0"


def check_identifier(text, what="identifier"):
    """Return ``text`` if it is a safe SPICE identifier, else raise.

    Raises
    ------
    InvalidRequestError
        ``text`` is empty or contains a character outside ``[A-Za-z0-9_]``
        (a newline, a quote, a backtick, a dot as in ``.control``, a space...).
    """
    if not isinstance(text, str) or not _IDENT.match(text):
        raise InvalidRequestError(
            f"{text!r} refused: only letters, digits and '_' are allowed", key=what)
    return text


def check_text(text, what="text"):
    """Return ``text`` (a comment or a file path) if it cannot break out of its line.

    Refuses newlines, quotes, backticks, ``.control``/``.endc``/``ng_script``
    (any case) and other control characters.
    """
    if not isinstance(text, str):
        raise InvalidRequestError(f"{what} must be text, got {type(text).__name__}", key=what)
    low = text.lower()
    bad = [f for f in _FORBIDDEN if f in low] + [c for c in text
                                                 if (ord(c) < 32 and c != "\t") or ord(c) == 127]
    if bad:
        raise InvalidRequestError(f"{text!r} refused: contains {bad[0]!r}", key=what)
    return text


def check_value(value, what="value", positive=False):
    """Return ``value`` as a float if it is a finite real number (positive if asked)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidRequestError(f"{what} must be a number, got {value!r}", key=what)
    try:
        value = float(value)
    except OverflowError:                       # an int beyond the float range, e.g. 10**400
        raise InvalidRequestError(f"{what} must be a finite number, got an integer of "
                                  f"{len(str(abs(value)))} digits", key=what) from None
    if not math.isfinite(value) or (positive and value <= 0.0):
        raise InvalidRequestError(
            f"{what} must be a finite{' positive' if positive else ''} number, got {value!r}",
            key=what)
    return value


def _check_name(name, letter):
    check_identifier(name, "component name")
    if name[0].upper() != letter:
        raise InvalidRequestError(f"component name {name!r} must begin with {letter!r}",
                                  key="component name")


def _check_nodes(nodes):
    for node in nodes:
        check_identifier(node, "node name")


@dataclass(frozen=True)
class _TwoTerminal:
    name: str
    n1: str
    n2: str
    value: float
    letter = "?"

    def __post_init__(self):
        _check_name(self.name, self.letter)
        _check_nodes((self.n1, self.n2))
        object.__setattr__(self, "value", check_value(self.value, f"{self.name} value", True))

    @property
    def nodes(self):
        return (self.n1, self.n2)


class Resistor(_TwoTerminal):
    """Resistor of ``value`` ohm between ``n1`` and ``n2``."""
    letter = "R"


class Capacitor(_TwoTerminal):
    """Capacitor of ``value`` farad between ``n1`` and ``n2``."""
    letter = "C"


class Inductor(_TwoTerminal):
    """Inductor of ``value`` henry between ``n1`` and ``n2``."""
    letter = "L"


@dataclass(frozen=True)
class Step:
    """Step of ``amplitude`` volt at ``delay`` s with a linear ramp of ``rise`` s."""
    amplitude: float = 1.0
    delay: float = 0.0
    rise: float = 1e-9

    def __post_init__(self):
        check_value(self.amplitude, "step amplitude")
        check_value(self.delay, "step delay")
        check_value(self.rise, "step rise", positive=True)


@dataclass(frozen=True)
class Pwl:
    """Piecewise-linear waveform through ``(times[k], values[k])``."""
    times: tuple
    values: tuple

    def __post_init__(self):
        t = tuple(check_value(v, "PWL time") for v in self.times)
        v = tuple(check_value(v, "PWL value") for v in self.values)
        if len(t) != len(v) or not t or any(b <= a for a, b in zip(t, t[1:])):
            raise InvalidRequestError("PWL needs as many values as strictly increasing times",
                                      key="PWL")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "values", v)


@dataclass(frozen=True)
class Sine:
    """``offset + amplitude sin(2 pi frequency (t - delay))`` for ``t > delay``."""
    offset: float
    amplitude: float
    frequency: float
    delay: float = 0.0

    def __post_init__(self):
        for what in ("offset", "amplitude", "delay"):
            check_value(getattr(self, what), f"sine {what}")
        check_value(self.frequency, "sine frequency", positive=True)


@dataclass(frozen=True)
class VoltageSource:
    """Independent voltage source: ``dc`` value, ``ac`` magnitude, optional waveform."""
    name: str
    npos: str
    nneg: str
    dc: float = 0.0
    ac: float = 0.0
    wave: Step | Pwl | Sine | None = None

    def __post_init__(self):
        _check_name(self.name, "V")
        _check_nodes(self.nodes)
        check_value(self.dc, f"{self.name} dc")
        check_value(self.ac, f"{self.name} ac")
        if self.wave is not None and not isinstance(self.wave, (Step, Pwl, Sine)):
            raise InvalidRequestError(f"{self.name}: unknown waveform {self.wave!r}")

    @property
    def nodes(self):
        return (self.npos, self.nneg)


@dataclass(frozen=True)
class VCVS:
    """``V(npos, nneg) = gain V(cpos, cneg)`` (SPICE ``E`` element)."""
    name: str
    npos: str
    nneg: str
    cpos: str
    cneg: str
    gain: float

    def __post_init__(self):
        _check_name(self.name, "E")
        _check_nodes(self.nodes)
        check_value(self.gain, f"{self.name} gain")

    @property
    def nodes(self):
        return (self.npos, self.nneg, self.cpos, self.cneg)


@dataclass(frozen=True)
class LimitedTransconductance:
    """Current ``imax tanh(gm V(cpos, cneg) / imax)`` into node ``nout`` (from ground).

    A behavioural ``B`` source: linear transconductance ``gm`` for small
    inputs, saturating at ``+-imax`` (the slew-rate limit of an op-amp model).
    """
    name: str
    nout: str
    cpos: str
    cneg: str
    gm: float
    imax: float

    def __post_init__(self):
        _check_name(self.name, "B")
        _check_nodes(self.nodes)
        check_value(self.gm, f"{self.name} gm", positive=True)
        check_value(self.imax, f"{self.name} imax", positive=True)

    @property
    def nodes(self):
        return (self.nout, self.cpos, self.cneg)


@dataclass(frozen=True)
class RailClamp:
    """Current ``g (max(V - high, 0) + min(V - low, 0))`` out of ``node``.

    Holds ``node`` between ``low`` and ``high`` (output saturation at the rails).
    """
    name: str
    node: str
    low: float
    high: float
    conductance: float

    def __post_init__(self):
        _check_name(self.name, "B")
        _check_nodes(self.nodes)
        if not check_value(self.low, "rail low") < check_value(self.high, "rail high"):
            raise InvalidRequestError(f"{self.name}: low rail must be below high rail")
        check_value(self.conductance, f"{self.name} conductance", positive=True)

    @property
    def nodes(self):
        return (self.node,)


@dataclass(frozen=True)
class Instance:
    """Subcircuit instance ``X<name> nodes... subckt``."""
    name: str
    nodes: tuple
    subckt: str

    def __post_init__(self):
        _check_name(self.name, "X")
        object.__setattr__(self, "nodes", tuple(self.nodes))
        _check_nodes(self.nodes)
        check_identifier(self.subckt, "subcircuit name")


@dataclass(frozen=True)
class OpAmp:
    """Op-amp instance: non-inverting input, inverting input, output.

    The netlist's op-amp model decides the subcircuit (and any supply pins).
    """
    name: str
    inp: str
    inn: str
    out: str

    def __post_init__(self):
        _check_name(self.name, "X")
        _check_nodes(self.nodes)

    @property
    def nodes(self):
        return (self.inp, self.inn, self.out)


ELEMENT_TYPES = (Resistor, Capacitor, Inductor, VoltageSource, VCVS,
                 LimitedTransconductance, RailClamp, Instance, OpAmp)


def _check_elements(elements, where):
    names = set()
    for el in elements:
        if not isinstance(el, ELEMENT_TYPES):
            raise InvalidRequestError(f"{where}: not a netlist element: {el!r}")
        if el.name.upper() in names:
            raise InvalidRequestError(f"{where}: component name {el.name!r} used twice")
        names.add(el.name.upper())
    return tuple(elements)


@dataclass(frozen=True)
class Subcircuit:
    """``.subckt name pins...`` with its elements (and ``.model``-free)."""
    name: str
    pins: tuple
    elements: tuple

    def __post_init__(self):
        check_identifier(self.name, "subcircuit name")
        object.__setattr__(self, "pins", tuple(self.pins))
        _check_nodes(self.pins)
        object.__setattr__(self, "elements", _check_elements(self.elements, self.name))


@dataclass(frozen=True)
class Netlist:
    """A whole deck: what it implements, its input source, its output node.

    Parameters
    ----------
    implements : str
        One line saying what the deck realises (e.g. ``+H(s) of plant.json``).
    input_source : str
        Name of the voltage source that drives the circuit (``VIN``).
    output_node : str
        Node whose voltage is the output (``out``).
    elements : tuple
        Top-level elements.
    opamp : object, optional
        Op-amp model (:mod:`avc.circuits.opamp`) used by every :class:`OpAmp`.
    subcircuits : tuple
        Further subcircuit definitions.
    includes : tuple of str
        Files to ``.include`` (e.g. a vendor op-amp model): each is checked as
        :func:`avc.circuits.decks.check_include_file` checks it (a regular file of allowed
        cards) and kept as an absolute path.
    notes : tuple of str
        Further comment lines.
    """
    implements: str
    input_source: str
    output_node: str
    elements: tuple
    opamp: object = None
    subcircuits: tuple = ()
    includes: tuple = ()
    notes: tuple = field(default=())

    def __post_init__(self):
        check_text(self.implements, "implements")
        for note in self.notes:
            check_text(note, "note")
        from avc.circuits.decks import check_include_file
        object.__setattr__(self, "includes", tuple(check_include_file(check_text(p, "include path"))
                                                   for p in self.includes))
        object.__setattr__(self, "elements", _check_elements(self.elements, "netlist"))
        check_identifier(self.input_source, "input source")
        check_identifier(self.output_node, "output node")
        if self.input_source not in self.names():
            raise InvalidRequestError(f"input source {self.input_source!r} is not in the netlist")
        if self.output_node not in self.nodes():
            raise InvalidRequestError(f"output node {self.output_node!r} is not in the netlist")
        if any(isinstance(e, OpAmp) for e in self.elements) and self.opamp is None:
            raise InvalidRequestError("the netlist has op-amps but no op-amp model")

    def names(self):
        return {e.name for e in self.elements}

    def nodes(self):
        return {n for e in self.elements for n in e.nodes}

    def opamp_count(self):
        return sum(isinstance(e, OpAmp) for e in self.elements)

    def element(self, name):
        """The element called ``name``."""
        for e in self.elements:
            if e.name == name:
                return e
        raise KeyError(name)
