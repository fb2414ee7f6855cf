"""Op-amp sections of a controller realisation: first-order stages, Tow-Thomas biquads, the signed sum.

Every op-amp has its non-inverting input at ground.  Each section is a frozen record of its
component values (SI units) that can (a) give the transfer functions from its input to its output
nodes computed from those values with ideal op-amps, (b) list its parts under the names they have
in the deck, (c) be rebuilt with other values (standard parts) and (d) emit its netlist elements.

* :class:`FirstOrderStage` -- one inverting op-amp, input admittance ``1/R_a + s C_a``, feedback
  admittance ``1/R_b + s C_b``::

      V_out / V_in = -(1/R_a + s C_a) / (1/R_b + s C_b)

  a lossy integrator without ``C_a`` (``-(R_b/R_a) / (1 + s R_b C_b)``), a differentiator with
  its filter without ``R_a`` (``-s R_b C_a / (1 + s R_b C_b)``, eq. 2.95 corrected).
* :class:`TowThomasStage` -- lossy integrator (R_in, R_q || C_1), integrator (R_2, C_2) and
  inverter (R_i, R_f), the inverter closing the loop through R_3.  With
  ``D(s) = C1 C2 R2 R3 s^2 + (C2 R2 R3 / R_q) s + R_f / R_i``::

      V_1 / V_in = -(C2 R2 R3 / R_in) s / D,   V_2 / V_in = (R3 / R_in) / D,   V_3 = -(R_f/R_i) V_2

  so ``w_n^2 = (R_f/R_i) / (C1 C2 R2 R3)`` and ``2 zeta w_n = 1 / (R_q C1)``: band-pass at
  ``v1`` (inverted), low-pass at ``v2`` and ``v3`` (both signs).  An optional lead capacitor
  ``C_c`` across R_i compensates the op-amps' finite gain-bandwidth.
* :class:`SignedSum` -- inverting adder SA for the positive weights and SB for SA's output and
  the negative weights (eqs. 2.90-2.91), so that ``V_out = + sum_k w_k V_k`` with either sign.

References
----------
Thesis Section 2.3.5 (eqs. 2.90-2.95: inverting adder, amplifier, differentiator with C_F).
Tow, J. (1968), Active RC filters -- a state-space realization, Proc. IEEE 56(6), 1137-1139;
Thomas, L. C. (1971), The biquad: part I -- some practical design considerations, IEEE Trans.
Circuit Theory 18(3), 350-357.  Sedra, A. S., Smith, K. C., Microelectronic Circuits,
Section "Two-integrator-loop biquads" (the Tow-Thomas biquad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from avc.circuits.netlist import GROUND, Capacitor, OpAmp, Resistor, check_identifier, \
    check_value
from avc.circuits.stages import inverting_adder
from avc.errors import InvalidRequestError


def _optional(value, what):
    return None if value is None else check_value(value, what, positive=True)


class _Stage:
    """Shared part handling: ``ROLES`` maps a field to its deck-name pattern."""

    ROLES: dict = {}

    def parts(self):
        """``{deck part name: value}`` of the passive parts present."""
        return {pattern.format(tag=self.tag): getattr(self, role)
                for role, pattern in self.ROLES.items() if getattr(self, role) is not None}

    def with_parts(self, values):
        """The same stage with the parts in ``values`` (deck name -> value) replaced."""
        new = {}
        for role, pattern in self.ROLES.items():
            name = pattern.format(tag=self.tag)
            if name in values:
                new[role] = values[name]
        return replace(self, **new)

    def opamps(self):
        return sum(isinstance(e, OpAmp) for e in self.elements("in"))


@dataclass(frozen=True)
class FirstOrderStage(_Stage):
    """One inverting op-amp: ``-(1/R_a + s C_a) / (1/R_b + s C_b)`` from ``inp`` to ``{tag}_v``."""

    tag: str
    r_b: float
    c_b: float
    r_a: float | None = None
    c_a: float | None = None

    ROLES = {"r_a": "R{tag}_a", "c_a": "C{tag}_a", "r_b": "R{tag}_b", "c_b": "C{tag}_b"}

    def __post_init__(self):
        check_identifier(self.tag, "section tag")
        check_value(self.r_b, f"{self.tag} R_b", positive=True)
        check_value(self.c_b, f"{self.tag} C_b", positive=True)
        _optional(self.r_a, f"{self.tag} R_a")
        _optional(self.c_a, f"{self.tag} C_a")
        if self.r_a is None and self.c_a is None:
            raise InvalidRequestError(f"section {self.tag}: no input part (R_a or C_a)")

    @property
    def output(self):
        return f"{self.tag}_v"

    @property
    def pole(self):
        """Pole magnitude ``1 / (R_b C_b)`` (rad/s)."""
        return 1.0 / (self.r_b * self.c_b)

    def node_tfs(self):
        """``{node: (num, den)}`` from the stage input (ideal op-amp), highest power first."""
        num = [-(self.c_a or 0.0), -(0.0 if self.r_a is None else 1.0 / self.r_a)]
        return {self.output: (num, [self.c_b, 1.0 / self.r_b])}

    def elements(self, inp):
        n = f"{self.tag}_n"
        out = []
        if self.r_a is not None:
            out.append(Resistor(f"R{self.tag}_a", inp, n, self.r_a))
        if self.c_a is not None:
            out.append(Capacitor(f"C{self.tag}_a", inp, n, self.c_a))
        out += [Resistor(f"R{self.tag}_b", n, self.output, self.r_b),
                Capacitor(f"C{self.tag}_b", n, self.output, self.c_b),
                OpAmp(f"X{self.tag}", GROUND, n, self.output)]
        return tuple(out)

    @property
    def kind(self):
        return "lossy integrator" if self.c_a is None else \
            "differentiator with filter" if self.r_a is None else "lead-lag"

    def describe(self):
        return f"{self.tag}: {self.kind}, pole {self.pole / (2 * math.pi):.6g} Hz"


@dataclass(frozen=True)
class TowThomasStage(_Stage):
    """Tow-Thomas biquad driven from ``inp``: band-pass ``{tag}_v1``, low-pass ``{tag}_v2``, ``{tag}_v3``.

    ``c_c`` (optional) is a phase-lead capacitor across the inverter's input resistor R_i, which
    makes the inverter ``-(R_f/R_i)(1 + s R_i C_c)`` and adds ``R_f C_c`` to the ``s``
    coefficient of ``D(s)`` (see :func:`avc.circuits.realise.realise`, ``gbw_hz``).
    """

    tag: str
    r_in: float
    r_q: float
    c1: float
    r2: float
    c2: float
    r3: float
    r_i: float
    r_f: float
    c_c: float | None = None

    ROLES = {"r_in": "R{tag}_in", "r_q": "R{tag}_q", "c1": "C{tag}_1", "r2": "R{tag}_2",
             "c2": "C{tag}_2", "r3": "R{tag}_3", "r_i": "R{tag}_i", "r_f": "R{tag}_f",
             "c_c": "C{tag}_c"}

    def __post_init__(self):
        check_identifier(self.tag, "section tag")
        for f in fields(self)[1:-1]:
            check_value(getattr(self, f.name), f"{self.tag} {f.name}", positive=True)
        _optional(self.c_c, f"{self.tag} C_c")

    @property
    def kappa(self):
        return self.r_f / self.r_i

    def _den(self):
        lead = 0.0 if self.c_c is None else self.r_f * self.c_c
        return [self.c1 * self.c2 * self.r2 * self.r3,
                self.c2 * self.r2 * self.r3 / self.r_q + lead, self.kappa]

    @property
    def wn(self):
        """``sqrt((R_f/R_i) / (C1 C2 R2 R3))`` (rad/s, ideal op-amps)."""
        a2, _, a0 = self._den()
        return math.sqrt(a0 / a2)

    @property
    def zeta(self):
        """Damping of ``D(s)``: ``1 / (2 w_n R_q C1)`` without C_c (ideal op-amps)."""
        a2, a1, a0 = self._den()
        return a1 / (2.0 * math.sqrt(a0 * a2))

    def node_tfs(self):
        den = self._den()
        g = self.r3 / self.r_in
        lead = 0.0 if self.c_c is None else self.r_f * self.c_c
        return {f"{self.tag}_v1": ([-self.c2 * self.r2 * g, 0.0], den),
                f"{self.tag}_v2": ([g], den),
                f"{self.tag}_v3": ([-lead * g, -self.kappa * g], den)}

    def elements(self, inp):
        t = self.tag
        n1, n2, n3 = f"{t}_n1", f"{t}_n2", f"{t}_n3"
        v1, v2, v3 = f"{t}_v1", f"{t}_v2", f"{t}_v3"
        out = [Resistor(f"R{t}_in", inp, n1, self.r_in),
               Resistor(f"R{t}_3", v3, n1, self.r3),
               Resistor(f"R{t}_q", n1, v1, self.r_q),
               Capacitor(f"C{t}_1", n1, v1, self.c1),
               OpAmp(f"X{t}_1", GROUND, n1, v1),
               Resistor(f"R{t}_2", v1, n2, self.r2),
               Capacitor(f"C{t}_2", n2, v2, self.c2),
               OpAmp(f"X{t}_2", GROUND, n2, v2),
               Resistor(f"R{t}_i", v2, n3, self.r_i)]
        if self.c_c is not None:
            out.append(Capacitor(f"C{t}_c", v2, n3, self.c_c))
        out += [Resistor(f"R{t}_f", n3, v3, self.r_f), OpAmp(f"X{t}_3", GROUND, n3, v3)]
        return tuple(out)

    kind = "Tow-Thomas biquad"

    def describe(self):
        comp = ", lead-compensated" if self.c_c is not None else ""
        return (f"{self.tag}: Tow-Thomas biquad, f_n {self.wn / (2 * math.pi):.6g} Hz, "
                f"zeta {self.zeta:.4g}{comp}")


@dataclass(frozen=True)
class SignedSum:
    """``V(out) = sum_k w_k V(node_k)`` with two inverting adders, weights of either sign.

    ``positive`` and ``negative`` are tuples of ``(node, R_k)``.  SA (feedback ``r_fa``) sums the
    positive inputs; SB (feedback ``r_fb``) sums SA's output through ``r_link`` and the negative
    inputs, so ``w_k = (r_fb / r_link)(r_fa / R_k)`` in SA and ``-r_fb / R_k`` in SB.  Without
    positive inputs SA is absent.
    """

    positive: tuple
    negative: tuple
    r_fa: float
    r_fb: float
    r_link: float

    def __post_init__(self):
        for what in ("positive", "negative"):
            object.__setattr__(self, what, tuple(
                (check_identifier(n, "node name"), check_value(r, "R_k", True))
                for n, r in getattr(self, what)))
        for what in ("r_fa", "r_fb", "r_link"):
            check_value(getattr(self, what), what, positive=True)
        if not self.positive and not self.negative:
            raise InvalidRequestError("nothing to sum: the controller is zero")

    @classmethod
    def for_weights(cls, weights, r_f):
        """From ``[(node, weight), ...]``: ``R_k = r_f / |weight|``, SA or SB by sign."""
        pos = tuple((n, r_f / w) for n, w in weights if w > 0)
        neg = tuple((n, r_f / -w) for n, w in weights if w < 0)
        return cls(pos, neg, r_f, r_f, r_f)

    def weights(self):
        """``[(node, realised weight), ...]`` from the resistor values (ideal op-amps)."""
        return ([(n, (self.r_fb / self.r_link) * (self.r_fa / r)) for n, r in self.positive]
                + [(n, -self.r_fb / r) for n, r in self.negative])

    def _names(self):
        first = 2 if self.positive else 1
        return ([f"RSA_{k + 1}" for k in range(len(self.positive))],
                [f"RSB_{k + first}" for k in range(len(self.negative))])

    def parts(self):
        pos, neg = self._names()
        out = dict(zip(pos, (r for _, r in self.positive)))
        if self.positive:
            out.update(RSA_f=self.r_fa, RSB_1=self.r_link)
        out.update(zip(neg, (r for _, r in self.negative)))
        out["RSB_f"] = self.r_fb
        return out

    def with_parts(self, values):
        pos, neg = self._names()
        return SignedSum(tuple((n, values.get(k, r)) for k, (n, r) in zip(pos, self.positive)),
                         tuple((n, values.get(k, r)) for k, (n, r) in zip(neg, self.negative)),
                         values.get("RSA_f", self.r_fa), values.get("RSB_f", self.r_fb),
                         values.get("RSB_1", self.r_link) if self.positive else self.r_link)

    def elements(self, out):
        elements, neg = [], list(self.negative)
        if self.positive:
            elements += inverting_adder("SA", list(self.positive), "sa", self.r_fa)
            neg = [("sa", self.r_link)] + neg
        elements += inverting_adder("SB", neg, out, self.r_fb)
        return tuple(elements)

    def opamps(self):
        return 1 + bool(self.positive)


def stage_response(num, den, s):
    """``num(s) / den(s)`` for coefficient lists (highest power first)."""
    s = np.asarray(s, complex)
    return np.polyval(num, s) / np.polyval(den, s)
