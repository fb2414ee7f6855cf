"""The op-amp PD controller of Figure 73.

U1 is an inverting amplifier, ``V_pro = -(R_p / R_in) V_o`` (eq. 3.12);
U2 an inverting differentiator, ``V_der = -R_d C_d s / (1 + R_d C_f s) V_o``
(eq. 3.13 with the filter capacitor C_f); U3 an inverting adder with equal
resistors, ``V_act = -(V_pro + V_der)`` (eq. 3.11).  From its input to its
output the block therefore realises

    C(s) = K_P + K_D s / (1 + s / w_f),  K_P = R_p / R_in,  K_D = R_d C_d,
    w_f = 1 / (R_d C_f)                                       (eq. 3.14)

Rin = 10 kOhm and C_d = 3.3 nF are the thesis defaults (Section 3.6.1).  A negative gain
(``K_P < 0`` or ``K_D < 0``) keeps its stage and adds a unity inverter (U1b, U2b) to its path,
so that ``R_p = |K_P| R_in`` and ``R_d = |K_D| / C_d`` keep the meaning of eq. 3.14.
The thesis used C_f = C_d, which puts the filter corner at
``f_c = 1 / (2 pi C_f R_d) = 4.82e7 / R_d`` Hz -- 277 Hz for
R_d = 174.2 kOhm, below modes 2 and 3.  The default here puts the corner at
``filter_hz`` (20 kHz, a decade above the 2 kHz band of interest).

References
----------
Thesis Section 3.6.1, Figure 73, eqs. 3.10-3.14, Tables 15 and 16;
eqs. 2.92-2.95 for the stages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from avc.circuits.netlist import Netlist, Step, VoltageSource, check_value
from avc.circuits.stages import differentiator, inverting_adder, inverting_amplifier
from avc.errors import InvalidRequestError

R_IN = 10e3
C_D = 3.3e-9
FILTER_HZ = 20e3


@dataclass(frozen=True)
class PDValues:
    """Component values of the PD block (``None`` where a path is absent).

    ``p_sign`` and ``d_sign`` (+1 or -1) are the signs of K_P and K_D: -1 adds the path's
    inverter.
    """
    r_in: float = R_IN
    r_p: float | None = None
    c_d: float = C_D
    r_d: float | None = None
    c_f: float | None = None
    r_sum: float = R_IN
    p_sign: int = 1
    d_sign: int = 1

    def __post_init__(self):
        if self.r_p is None and self.r_d is None:
            raise InvalidRequestError("a PD controller needs Kp != 0 or Kd != 0")
        for what in ("r_in", "r_p", "c_d", "r_d", "c_f", "r_sum"):
            if getattr(self, what) is not None:
                check_value(getattr(self, what), what, positive=True)
        if self.p_sign not in (1, -1) or self.d_sign not in (1, -1):
            raise InvalidRequestError("p_sign and d_sign must be +1 or -1")

    @property
    def kp(self):
        """K_P = +-R_p / R_in (eq. 3.14)."""
        return 0.0 if self.r_p is None else self.p_sign * self.r_p / self.r_in

    @property
    def kd(self):
        """K_D = +-R_d C_d (eq. 3.14)."""
        return 0.0 if self.r_d is None else self.d_sign * self.r_d * self.c_d

    @property
    def tau(self):
        """Derivative filter time constant ``R_d C_f`` (s; 0 without C_f), as ``avc tune`` gives it."""
        return 0.0 if self.r_d is None or self.c_f is None else self.r_d * self.c_f

    @property
    def filter_hz(self):
        """Derivative filter corner 1 / (2 pi R_d C_f) in Hz (inf without C_f)."""
        if self.r_d is None or self.c_f is None:
            return math.inf
        return 1.0 / (2.0 * math.pi * self.r_d * self.c_f)

    def parts(self):
        """``{deck part name: field}`` of the passive parts present in the deck."""
        names = {}
        if self.r_p is not None:
            names.update(RU1_1="r_in", RU1_f="r_p")
            if self.p_sign < 0:
                names.update(RU1b_1="r_sum", RU1b_f="r_sum")
        if self.r_d is not None:
            names.update(CU2_d="c_d", RU2_d="r_d")
            if self.c_f is not None:
                names["CU2_f"] = "c_f"
            if self.d_sign < 0:
                names.update(RU2b_1="r_sum", RU2b_f="r_sum")
        paths = (self.r_p is not None) + (self.r_d is not None)
        names.update({f"RU3_{k + 1}": "r_sum" for k in range(paths)}, RU3_f="r_sum")
        return names

    def controller(self):
        """The :class:`avc.tuning.pd.PDController` this block realises (ideal op-amps):
        ``tau = R_d C_f`` (eq. 2.95 corrected)."""
        from avc.tuning.pd import PDController
        tau = None if self.r_d is None or self.c_f is None else self.r_d * self.c_f
        return PDController(self.kp, self.kd, tau)

    def transfer_function(self):
        """C(s) = K_P + K_D s / (1 + R_d C_f s) as a ``control.TransferFunction``."""
        return self.controller().transfer_function()


def pd_values(kp=0.0, kd=0.0, r_in=R_IN, c_d=C_D, c_f=None, filter_hz=FILTER_HZ, r_sum=R_IN):
    """Component values for gains ``kp`` and ``kd`` (Tables 15 and 16), either sign.

    ``R_p = |K_P| R_in``, ``R_d = |K_D| / C_d``; ``C_f`` is ``c_f`` if given,
    else ``1 / (2 pi R_d filter_hz)`` (``filter_hz=None``: no C_f).
    A zero gain drops its path (P-only, D-only); a negative one adds its inverter.
    """
    kp, kd = check_value(kp, "kp"), check_value(kd, "kd")
    r_p = abs(kp) * r_in if kp else None
    r_d = abs(kd) / c_d if kd else None
    if r_d is not None and c_f is None and filter_hz is not None:
        c_f = 1.0 / (2.0 * math.pi * r_d * check_value(filter_hz, "filter_hz", True))
    return PDValues(r_in=r_in, r_p=r_p, c_d=c_d, r_d=r_d, c_f=c_f if r_d else None, r_sum=r_sum,
                    p_sign=-1 if kp < 0 else 1, d_sign=-1 if kd < 0 else 1)


def pd_values_for(controller, **options):
    """Component values realising an :class:`avc.tuning.pd.PDController`.

    Its filter ``tau`` becomes ``C_f = tau / R_d``; an ideal derivative gets the
    default filter (``filter_hz``).  A delay cannot be realised and is refused.
    """
    if controller.delay:
        raise InvalidRequestError("a PD with a delay has no op-amp realisation here", key="delay")
    c_d = options.pop("c_d", C_D)
    c_f = None if controller.tau is None or not controller.kd else \
        controller.tau / (abs(controller.kd) / c_d)
    return pd_values(controller.kp, controller.kd, c_d=c_d, c_f=c_f, **options)


def pd_block(values: PDValues, inp, out):
    """Elements of U1-U3 (and U1b, U2b for negative gains) realising ``V(out) = +C(s) V(inp)``."""
    elements, summed = [], []
    if values.r_p is not None:
        elements += inverting_amplifier("U1", inp, "vpro", values.r_in, values.r_p)
        summed.append(_signed(elements, "U1b", "vpro", values.p_sign, values.r_sum))
    if values.r_d is not None:
        elements += differentiator("U2", inp, "vder", values.c_d, values.r_d, values.c_f)
        summed.append(_signed(elements, "U2b", "vder", values.d_sign, values.r_sum))
    elements += inverting_adder("U3", summed, out, values.r_sum)
    return tuple(elements)


def _signed(elements, tag, node, sign, r_sum):
    """``(node, R_sum)`` to sum, through a unity inverter ``tag`` when ``sign < 0``."""
    if sign > 0:
        return (node, r_sum)
    elements += inverting_amplifier(tag, node, f"{node}_b", r_sum, r_sum)
    return (f"{node}_b", r_sum)


def describe_pd(values: PDValues):
    terms = [f"{values.kp:.6g}"] if values.kp else []
    if values.kd:
        term = f"{values.kd:.6g} s"
        if math.isfinite(values.filter_hz):
            term += f" / (1 + s / (2 pi {values.filter_hz:.6g} Hz))"
        terms.append(term)
    return "PD controller of Figure 73: C(s) = " + " + ".join(terms).replace("+ -", "- ")


def pd_netlist(values: PDValues, opamp, wave=None):
    """Deck ``VIN -> out`` realising +C(s) (Figure 73, U1-U3)."""
    vin = VoltageSource("VIN", "in", "0", dc=0.0, ac=1.0, wave=wave or Step())
    return Netlist(implements=describe_pd(values), input_source="VIN", output_node="out",
                   elements=(vin,) + pd_block(values, "in", "out"), opamp=opamp)
