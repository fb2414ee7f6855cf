"""Standard component values: E12, E24, E96 and 1-2-5 potentiometers.

:func:`snap` picks the nearest standard value in log scale (the E series
are geometric); :func:`pot_value` picks the smallest 1-2-5 potentiometer at
least as large as the value, to be trimmed to it.  :func:`snap_pd` applies
either to the PD controller's resistors and reports each part's value error
and the resulting errors of K_P, K_D and the derivative-filter corner.

References
----------
IEC 60063:2015, preferred number series for resistors and capacitors.
Thesis Section 3.6.1 and Tables 15, 16 (R_p, R_d realised with trimmers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from avc.circuits.netlist import check_value
from avc.errors import InvalidRequestError

E12 = (1.0, 1.2, 1.5, 1.8, 2.2, 2.7, 3.3, 3.9, 4.7, 5.6, 6.8, 8.2)
E24 = (1.0, 1.1, 1.2, 1.3, 1.5, 1.6, 1.8, 2.0, 2.2, 2.4, 2.7, 3.0,
       3.3, 3.6, 3.9, 4.3, 4.7, 5.1, 5.6, 6.2, 6.8, 7.5, 8.2, 9.1)
E96 = (1.00, 1.02, 1.05, 1.07, 1.10, 1.13, 1.15, 1.18, 1.21, 1.24, 1.27, 1.30,
       1.33, 1.37, 1.40, 1.43, 1.47, 1.50, 1.54, 1.58, 1.62, 1.65, 1.69, 1.74,
       1.78, 1.82, 1.87, 1.91, 1.96, 2.00, 2.05, 2.10, 2.15, 2.21, 2.26, 2.32,
       2.37, 2.43, 2.49, 2.55, 2.61, 2.67, 2.74, 2.80, 2.87, 2.94, 3.01, 3.09,
       3.16, 3.24, 3.32, 3.40, 3.48, 3.57, 3.65, 3.74, 3.83, 3.92, 4.02, 4.12,
       4.22, 4.32, 4.42, 4.53, 4.64, 4.75, 4.87, 4.99, 5.11, 5.23, 5.36, 5.49,
       5.62, 5.76, 5.90, 6.04, 6.19, 6.34, 6.49, 6.65, 6.81, 6.98, 7.15, 7.32,
       7.50, 7.68, 7.87, 8.06, 8.25, 8.45, 8.66, 8.87, 9.09, 9.31, 9.53, 9.76)
POT = (1.0, 2.0, 5.0)
SERIES = {"E12": E12, "E24": E24, "E96": E96}


def _decade(value):
    value = check_value(value, "component value", positive=True)
    exponent = math.floor(math.log10(value))
    return value, exponent


def snap(value, series="E24"):
    """Nearest value of ``series`` ("E12", "E24", "E96") to ``value``, in log scale.

    >>> snap(82.6e3, "E24"), snap(174.2e3, "E96")
    (82000.0, 174000.0)
    """
    try:
        mantissas = SERIES[series.upper()]
    except (KeyError, AttributeError):
        raise InvalidRequestError(f"unknown series {series!r}; expected one of "
                                  f"{sorted(SERIES)} or 'pot'", key="--series") from None
    value, exponent = _decade(value)
    candidates = [m * 10.0 ** e for e in (exponent - 1, exponent, exponent + 1) for m in mantissas]
    best = min(candidates, key=lambda c: abs(math.log(c / value)))
    return float(f"{best:.3g}")


def near(value, series="E24", steps=2):
    """The standard values of ``series`` within ``steps`` places of ``value`` (log scale), sorted.

    >>> near(10e3, "E12", 1)
    (8200.0, 10000.0, 12000.0)
    """
    centre = snap(value, series)
    mantissas = SERIES[series.upper()]
    _, exponent = _decade(centre)
    ladder = [float(f"{m * 10.0 ** e:.3g}") for e in (exponent - 1, exponent, exponent + 1)
              for m in mantissas]
    i = ladder.index(centre)
    return tuple(ladder[max(0, i - steps):i + steps + 1])


def pot_value(value):
    """Smallest 1-2-5 potentiometer value at least ``value``.

    >>> pot_value(82.6e3), pot_value(174.2e3), pot_value(200e3)
    (100000.0, 200000.0, 200000.0)
    """
    value, exponent = _decade(value)
    candidates = [m * 10.0 ** e for e in (exponent, exponent + 1) for m in POT]
    return float(f"{min(c for c in candidates if c >= value * (1 - 1e-12)):.3g}")


@dataclass(frozen=True)
class PartChoice:
    """One part: the value asked for, the standard part, the value realised."""
    name: str
    ideal: float
    standard: float
    realised: float
    kind: str

    @property
    def error(self):
        """Relative value error ``realised / ideal - 1``."""
        return self.realised / self.ideal - 1.0


def choose(name, value, series):
    """A :class:`PartChoice`: E-series part, or a trimmed ``pot`` (value error 0)."""
    if series == "pot":
        return PartChoice(name, value, pot_value(value), value, "potentiometer")
    part = snap(value, series)
    return PartChoice(name, value, part, part, series.upper())


def _series_for(field, series, trimmed):
    if field.startswith("c"):
        return "E12"
    if series == "pot":
        return "pot" if field in trimmed else "E24"
    return series


def snap_pd(values, series="E24", trimmed=("r_p", "r_d")):
    """Standard parts for a :class:`~avc.circuits.pd.PDValues`.

    Parameters
    ----------
    values : PDValues
    series : str
        "E12", "E24", "E96" for the resistors, or "pot": ``trimmed`` resistors
        are 1-2-5 potentiometers set to the exact value, the others E24.
        Capacitors are always E12.
    trimmed : tuple of str
        Fields that are potentiometers when ``series == "pot"``.

    Returns
    -------
    (PDValues, list of PartChoice, dict)
        Values realised, the part list, and the relative errors of
        ``kp``, ``kd`` and ``filter_hz``.
    """
    choices, new = [], {}
    for field in ("r_in", "r_p", "c_d", "r_d", "c_f", "r_sum"):
        value = getattr(values, field)
        if value is None:
            continue
        c = choose(field, value, _series_for(field, series, trimmed))
        choices.append(c)
        new[field] = c.realised
    snapped = replace(values, **new)
    errors = {}
    for what in ("kp", "kd", "filter_hz"):
        ideal, real = getattr(values, what), getattr(snapped, what)
        if ideal and math.isfinite(ideal):
            errors[what] = real / ideal - 1.0
    return snapped, choices, errors


def _snap_weight(g, r_f, series):
    """Weight ``R_F / R_k`` realised with a standard ``R_k`` (sign kept)."""
    return 0.0 if g == 0 else math.copysign(r_f / snap(r_f / abs(g), series), g)


def snap_rlc(design, series="E24"):
    """Standard parts for an :class:`~avc.circuits.rlc.RLCDesign`.

    Resistors (mode R_i, adder R_k and R_F) from ``series``, capacitors and
    inductors from E12.  The realised modes follow from the parts:
    ``w_n = 1/sqrt(L C)``, ``zeta = (R/2) sqrt(C/L)`` (eq. 2.89) and the
    weights ``R_F / R_k`` (eq. 3.6).

    Returns
    -------
    (RLCDesign, list of dict)
        The realised design and, per mode, the relative errors of ``w_n``,
        ``zeta`` and the residue ``r``.
    """
    from avc.circuits.modes import Mode
    from avc.circuits.rlc import ModeCircuit, RLCDesign
    r_f = snap(design.r_f, series)
    circuits, report = [], []
    for i, mc in enumerate(design.modes, start=1):
        c, r = snap(mc.c, "E12"), snap(mc.r, series)
        g_a, g_c = (_snap_weight(g, r_f, series) for g in (mc.g_a, mc.g_c))
        if mc.l is None:
            wn = 1.0 / (r * c)
            mode, l = Mode(wn, 0.0, 0.0, g_c * wn, real=True), None
        else:
            l = snap(mc.l, "E12")
            wn, zeta = 1.0 / math.sqrt(l * c), 0.5 * r * math.sqrt(c / l)
            mode = Mode(wn, zeta, g_a * 2 * zeta * wn, (g_a + g_c) * wn * wn)
        circuits.append(ModeCircuit(mode, c, l, r, g_a, g_c))
        report.append(dict(mode=i, wn_error=mode.wn / mc.mode.wn - 1,
                           zeta_error=(mode.zeta / mc.mode.zeta - 1) if mc.mode.zeta else 0.0,
                           residue_error=mode.residue / mc.mode.residue - 1))
    direct = _snap_weight(design.direct, r_f, series)
    return RLCDesign(tuple(circuits), direct, r_f, design.numerator), report
