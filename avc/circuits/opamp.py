"""Op-amp models for the generated decks.

Three choices, all used through :class:`~avc.circuits.netlist.OpAmp`
instances (non-inverting input, inverting input, output):

* :class:`BehaviouralOpAmp` -- our own macromodel: input resistance, a
  transconductance stage whose current saturates (slew-rate limit) into an
  R-C node (finite DC gain ``A0`` and one pole at ``GBW / A0``), a clamp of
  that node at the output rails, a unity buffer and an output resistance.
  :func:`tl07x` gives defaults near a TL07x on +-12 V supplies.
* :class:`IdealOpAmp` -- "ideal-ish": a voltage-controlled voltage source of
  gain ``1e6``, no pole, no limits.
* :class:`VendorOpAmp` -- a user-supplied vendor model, pulled in with
  ``.include`` from a validated path, with its own pin order and supplies.

References
----------
Thesis Sections 2.3.5 and 3.6.1 (TL074 quad op-amp, +-12 V supplies).
Texas Instruments, TL07x datasheet (SLOS080): A_VD about 200 V/mV,
GBW about 3 MHz, slew rate about 13 V/us, output swing about 1.5 V inside
the supplies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from avc.circuits.netlist import (GROUND, VCVS, Capacitor, LimitedTransconductance, RailClamp,
                                  Resistor, Subcircuit, VoltageSource, check_identifier,
                                  check_text, check_value)
from avc.errors import InvalidRequestError

_PINS = ("inp", "inn", "out")


@dataclass(frozen=True)
class BehaviouralOpAmp:
    """Single-pole op-amp with slew-rate limit and rail saturation.

    Parameters
    ----------
    dc_gain : float
        Open-loop DC gain ``A0`` (V/V).
    gbw_hz : float
        Gain-bandwidth product (Hz); the open-loop pole is at ``gbw_hz / dc_gain``.
    slew_rate : float
        Slew-rate limit (V/s).
    v_low, v_high : float
        Output saturation voltages (V).
    r_in, r_out : float
        Differential input and open-loop output resistance (ohm).
    name : str
        Subcircuit name.
    """
    dc_gain: float = 2.0e5
    gbw_hz: float = 3.0e6
    slew_rate: float = 13.0e6
    v_low: float = -10.5
    v_high: float = 10.5
    r_in: float = 1.0e12
    r_out: float = 100.0
    name: str = "avc_opamp"

    #: resistance of the internal gain node (ohm); sets the other internal values
    R_NODE = 1.0e6

    def __post_init__(self):
        for what in ("dc_gain", "gbw_hz", "slew_rate", "r_in", "r_out"):
            check_value(getattr(self, what), what, positive=True)
        if not check_value(self.v_low, "v_low") < 0.0 < check_value(self.v_high, "v_high"):
            raise InvalidRequestError("op-amp rails must satisfy v_low < 0 < v_high")
        check_identifier(self.name, "subcircuit name")

    def subcircuit(self):
        """The ``.subckt name inp inn out`` of this model."""
        gm = self.dc_gain / self.R_NODE
        c_node = self.dc_gain / (2.0 * math.pi * self.gbw_hz * self.R_NODE)
        elements = (
            Resistor("Rin", "inp", "inn", self.r_in),
            LimitedTransconductance("Bgm", "g", "inp", "inn", gm, self.slew_rate * c_node),
            Resistor("Rg", "g", GROUND, self.R_NODE),
            Capacitor("Cg", "g", GROUND, c_node),
            RailClamp("Bclamp", "g", self.v_low, self.v_high, 1.0e3),
            VCVS("Ebuf", "b", GROUND, "g", GROUND, 1.0),
            Resistor("Rout", "b", "out", self.r_out),
        )
        return Subcircuit(self.name, _PINS, elements)

    def describe(self):
        return (f"behavioural op-amp: A0 = {self.dc_gain:g}, GBW = {self.gbw_hz:g} Hz, "
                f"SR = {self.slew_rate * 1e-6:g} V/us, rails {self.v_low:g}/{self.v_high:g} V, "
                f"Rout = {self.r_out:g} ohm")

    def instance_nodes(self, op):
        return op.nodes

    includes = ()
    supplies = ()


def tl07x(supply=12.0, headroom=1.5, **overrides):
    """A :class:`BehaviouralOpAmp` near a TL07x on symmetric ``+-supply`` volts."""
    rails = dict(v_low=-(supply - headroom), v_high=supply - headroom)
    return BehaviouralOpAmp(**{**rails, **overrides})


@dataclass(frozen=True)
class IdealOpAmp:
    """"Ideal-ish" op-amp: output ``gain (V(inp) - V(inn))``, no pole, no limits."""
    gain: float = 1.0e6
    name: str = "avc_opamp_ideal"

    def __post_init__(self):
        check_value(self.gain, "gain", positive=True)
        check_identifier(self.name, "subcircuit name")

    def subcircuit(self):
        return Subcircuit(self.name, _PINS,
                          (VCVS("Eamp", "out", GROUND, "inp", "inn", self.gain),))

    def describe(self):
        return f"ideal-ish op-amp: gain {self.gain:g}, no pole, no limits"

    def instance_nodes(self, op):
        return op.nodes

    includes = ()
    supplies = ()


@dataclass(frozen=True)
class VendorOpAmp:
    """A vendor op-amp model included from ``path``.

    Parameters
    ----------
    path : str
        Model file: a regular file of the cards :mod:`avc.circuits.decks` allows (its own
        includes too), with no space, quote, ``$``, ``~`` or backslash in its name; kept as
        an absolute path.
    name : str
        Name of a ``.subckt`` defined in that file (e.g. ``TL072``), with one pin per entry
        of ``pins``.
    pins : tuple of str
        The subcircuit's pin order, each one of ``inp``, ``inn``, ``out``,
        ``vcc``, ``vee`` (TI macromodels: ``inp inn vcc vee out``).
    supply : float
        Symmetric supply voltage; sources ``VCC``/``VEE`` are added.
    """
    path: str
    name: str
    pins: tuple = ("inp", "inn", "vcc", "vee", "out")
    supply: float = 12.0

    def __post_init__(self):
        from avc.circuits.decks import subcircuits
        path, found = subcircuits(check_text(str(self.path), "model path"))
        object.__setattr__(self, "path", path)
        check_identifier(self.name, "subcircuit name")
        object.__setattr__(self, "pins", tuple(self.pins))
        allowed = set(_PINS) | {"vcc", "vee"}
        if len(set(self.pins)) != len(self.pins) or not set(_PINS) <= set(self.pins) <= allowed:
            raise InvalidRequestError(f"vendor pins {self.pins} must name inp, inn and out "
                                      "(and optionally vcc, vee)", key="pins")
        if self.name.upper() not in found:
            raise InvalidRequestError(
                f"defines no subcircuit {self.name!r} (it defines "
                f"{', '.join(sorted(found)[:8]) or 'none'})", file=path, key="--vendor-subckt")
        if found[self.name.upper()] != len(self.pins):
            raise InvalidRequestError(
                f"subcircuit {self.name!r} has {found[self.name.upper()]} pins, the pin order "
                f"{','.join(self.pins)} names {len(self.pins)}", file=path, key="--vendor-pins")
        check_value(self.supply, "supply", positive=True)

    def subcircuit(self):
        return None

    def describe(self):
        return f"vendor op-amp {self.name} from {self.path}, +-{self.supply:g} V"

    def instance_nodes(self, op):
        where = dict(zip(_PINS, op.nodes), vcc="vcc", vee="vee")
        return tuple(where[p] for p in self.pins)

    @property
    def includes(self):
        return (str(self.path),)

    @property
    def supplies(self):
        return (VoltageSource("VCC", "vcc", GROUND, dc=self.supply),
                VoltageSource("VEE", "vee", GROUND, dc=-self.supply))
