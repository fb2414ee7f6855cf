"""Standard parts for every realised circuit, with what they change.

* :func:`pd_standard` and :func:`rlc_standard`: the PD of Figure 73 and the RLC plant
  (part-level snapping by :func:`avc.circuits.eseries.snap_pd` and
  :func:`avc.circuits.eseries.snap_rlc`), parts named as in the deck, the realised response
  compared with the exact one over a band (peak relative error).
* :func:`standard_parts`: an op-amp realisation (:mod:`avc.circuits.realise`) rebuilt section
  by section, with each section's w_n and zeta shift.

References
----------
IEC 60063:2015 (E series); thesis Section 3.6.1 (Tables 15-16) and Section 3.4.2 (eq. 3.5).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import numpy as np

from avc.circuits.compare import peak_relative_error, tf_response
from avc.circuits.realise import INPUT_NODE, C_RANGE, Realisation
from avc.circuits.sections import FirstOrderStage, SignedSum, TowThomasStage

#: Band of the comparison (Hz): the thesis's identification band (Section 3.3).
BAND_HZ = (45.0, 2000.0)


@dataclass(frozen=True)
class StandardDesign:
    """Standard parts of a design: the design rebuilt from them, the parts (deck names) with
    their errors, per-quantity errors (gains, corner, or per mode w_n / zeta / residue) and the
    peak relative error of the realised response over ``band_hz``."""

    design: object
    parts: list
    errors: object
    peak_error: float
    band_hz: tuple

    def rows(self):
        """``[(part, exact, standard, series, error)]`` for tables."""
        return [(c.name, c.ideal, c.standard, c.kind, c.error) for c in self.parts]

    def to_dict(self):
        return {"peak_error": self.peak_error, "band_hz": list(self.band_hz),
                "errors": self.errors,
                "parts": [dict(part=p, value=v, standard=s, series=k, error=e)
                          for p, v, s, k, e in self.rows()]}


def _peak(exact_tf, real_tf, band_hz, points=2000):
    f = np.geomspace(*band_hz, points)
    return peak_relative_error(tf_response(exact_tf, f), tf_response(real_tf, f))


def pd_standard(values, series="E24", band_hz=BAND_HZ) -> StandardDesign:
    """Standard parts of a :class:`~avc.circuits.pd.PDValues` (``series`` or ``"pot"``):
    errors of ``kp``, ``kd``, ``filter_hz`` and of C(j w)."""
    from avc.circuits.eseries import snap_pd
    snapped, picked, errors = snap_pd(values, series)
    by_field = {c.name: c for c in picked}
    parts = [replace(by_field[f], name=part) for part, f in values.parts().items()]
    return StandardDesign(snapped, parts, errors,
                          _peak(values.transfer_function(), snapped.transfer_function(), band_hz),
                          tuple(band_hz))


def rlc_standard(design, opamp=None, series="E24", band_hz=BAND_HZ) -> StandardDesign:
    """Standard parts of an :class:`~avc.circuits.rlc.RLCDesign` (R from ``series``, L and C
    E12): per-mode errors of w_n, zeta and the residue (with the mode's zeta), and of G(j w)."""
    from avc.circuits.bom import part_changes
    from avc.circuits.eseries import snap_rlc
    from avc.circuits.opamp import IdealOpAmp
    from avc.circuits.rlc import rlc_netlist
    snapped, modes = snap_rlc(design, series)
    modes = [dict(m, zeta=mc.mode.zeta) for m, mc in zip(modes, design.modes)]
    amp = opamp or IdealOpAmp()
    parts = part_changes(rlc_netlist(design, amp), rlc_netlist(snapped, amp), series)
    return StandardDesign(snapped, parts, modes,
                          _peak(design.transfer_function(), snapped.transfer_function(), band_hz),
                          tuple(band_hz))


# ------------------------------------------------------------------ op-amp realisations

@dataclass(frozen=True)
class StandardParts:
    """A realisation rebuilt from standard parts, and what that changes.

    Attributes
    ----------
    realisation : Realisation
        The circuit with every part replaced by its standard value.
    choices : list of PartChoice
        Per part: the value asked for, the standard part, its relative error.
    peak_error : float
        ``max |C_std(j w) - C(j w)| / max |C(j w)|`` over :meth:`Realisation.omega`
        (both with ideal op-amps).
    sections : list of dict
        Per section: ``tag``, ``wn_error`` and ``zeta_error`` (relative; first-order sections:
        the pole's error, zeta ``None``).
    """

    realisation: Realisation
    choices: list
    peak_error: float
    sections: list

    def to_dict(self):
        return {"peak_error": self.peak_error, "sections": self.sections,
                "parts": [{"part": c.name, "value": c.ideal, "standard": c.standard,
                           "series": c.kind, "error": c.error} for c in self.choices]}


def standard_parts(realisation: Realisation, series="E24", capacitors="E12"):
    """The realisation rebuilt from standard parts, section by section.

    Resistors come from ``series`` ("E12", "E24", "E96"), capacitors from ``capacitors``
    (within C_RANGE).  Each part is the standard value nearest to what it must be given the
    parts already chosen, so that errors do not add up: a biquad's capacitors and ``R_2, R_3``
    (each among its neighbours in its series) are the combination whose ``w_n`` and ``zeta``
    (``R_q`` snapped to what restores it) come nearest; a first-order stage's ``C_b`` and
    ``R_b`` put its pole nearest, ``R_a`` or ``C_a`` keep its gain; the summer's weights are
    recomputed from the standard sections, and its ``R_F`` (among its neighbours) is the one
    whose standard ``R_k`` give the smallest weight errors.  A part's "ideal" value in
    :attr:`StandardParts.choices` is the one it needed at its turn (the free choices --
    capacitors, ``R_2``, ``R_i = R_f``, ``R_F`` -- have no error).

    References
    ----------
    IEC 60063:2015 (E series); :mod:`avc.circuits.eseries`.
    """
    from avc.circuits.eseries import PartChoice, snap
    series, capacitors = series.upper(), capacitors.upper()
    snap(1.0, series), snap(1.0, capacitors)                       # refuse unknown series early
    choices, sections, weights = [], [], {}
    by_node = dict(realisation.summer.weights())
    for sec, term in zip(realisation.sections, realisation.terms):
        if isinstance(sec, TowThomasStage):
            new, picked = _standard_biquad(sec, series, capacitors)
        else:
            new, picked = _standard_first_order(sec, series, capacitors)
        choices += [PartChoice(n, ideal, std, std, series if n.startswith("R") else capacitors)
                    for n, ideal, std in picked]
        sections.append(new)
        old_tfs, new_tfs = sec.node_tfs(), new.node_tfs()
        for node in old_tfs:
            if node in by_node:                      # same contribution from the new section
                weights[node] = by_node[node] * _gain(old_tfs[node]) / _gain(new_tfs[node])
    if INPUT_NODE in by_node:
        weights[INPUT_NODE] = by_node[INPUT_NODE]
    summer, picked = _standard_summer(realisation.summer, weights, series)
    choices += [PartChoice(n, ideal, std, std, series) for n, ideal, std in picked]
    snapped = replace(realisation, sections=tuple(sections), summer=summer)
    w = realisation.omega()
    exact, real = realisation.response(1j * w), snapped.response(1j * w)
    peak = float(np.max(np.abs(real - exact)) / np.max(np.abs(exact)))
    rows = [{"tag": tag, "wn_error": wn1 / wn0 - 1.0,
             "zeta_error": (z1 / z0 - 1.0) if isinstance(sec, TowThomasStage) else None}
            for (tag, wn0, z0), (_, wn1, z1), sec in zip(realisation.poles(), snapped.poles(),
                                                          realisation.sections)]
    return StandardParts(snapped, choices, peak, rows)


def _gain(num_den):
    """The numerator coefficient a tap is weighted for (its lowest power: ``s`` of a band-pass,
    the constant of a low-pass, the compensation's lead term aside) over ``den[0]``."""
    num, den = num_den
    return next(c for c in reversed(num) if c != 0) / den[0]


def _standard_biquad(sec: TowThomasStage, series, capacitors):
    """Capacitor, R_2 and R_3 among their neighbours, R_q snapped to what it then needs:
    the combination with the smallest ``hypot(dw_n / (w_n zeta), dzeta / zeta)`` (a pole's share
    of the peak response error)."""
    from avc.circuits.eseries import near, snap
    wn, zeta = sec.wn, sec.zeta
    r_f = snap(sec.r_f, series)                       # R_i = R_f: kappa = 1, any standard value
    c_c = None if sec.c_c is None else snap(sec.c_c, capacitors)
    lead = 0.0 if c_c is None else r_f * c_c
    best = None
    for c in _capacitors_near(sec.c1, capacitors):
        r = math.sqrt(sec.r2 * sec.r3) * sec.c1 / c          # same w_n: R^2 c^2 = R_2 R_3 C_1^2
        for r2, r3 in itertools.product(near(r, series, 2), near(r, series, 2)):
            r_q = c * r2 * r3 / (2 * zeta * c * math.sqrt(r2 * r3) - lead)   # same zeta
            q = snap(r_q, series)
            d_wn = 1.0 / (c * math.sqrt(r2 * r3)) / wn - 1.0
            d_zeta = (c * r2 * r3 / q + lead) / (2 * c * math.sqrt(r2 * r3)) / zeta - 1.0
            score = math.hypot(d_wn / zeta, d_zeta)
            if best is None or score < best[0]:
                best = (score, c, r, r2, r3, r_q, q)
    _, c, r, r2, r3, r_q, q = best
    r_in = sec.r_in * r / math.sqrt(sec.r2 * sec.r3)                   # same gain level
    ideal = dict(c1=c, c2=c, r2=r2, r3=r * r / r2, r_q=r_q, r_in=r_in, r_i=r_f, r_f=r_f,
                 c_c=c_c)
    std = dict(ideal, r3=r3, r_q=q, r_in=snap(r_in, series))
    return replace(sec, **std), _picked(sec, ideal, std)


def _capacitors_near(value, capacitors, steps=3):
    """Standard capacitors within ``steps`` places of ``value`` and within C_RANGE (the nearest
    one if none is)."""
    from avc.circuits.eseries import near, snap
    inside = [c for c in near(value, capacitors, steps)
              if C_RANGE[0] * (1 - 1e-9) <= c <= C_RANGE[1] * (1 + 1e-9)]
    return inside or [snap(value, capacitors)]


def _picked(sec, ideal, std):
    """``[(part, needed value, standard value)]`` in the section's part order."""
    return [(pattern.format(tag=sec.tag), ideal[role], std[role])
            for role, pattern in sec.ROLES.items() if std.get(role) is not None]


def _standard_first_order(sec: FirstOrderStage, series, capacitors):
    """C_b and R_b among their neighbours putting the pole nearest, then R_a (C_a) keeping the
    DC (high-frequency) gain."""
    from avc.circuits.eseries import near, snap
    _, c_b, r_b = min((abs(1.0 / (r * c * sec.pole) - 1.0), c, r)
                      for c in _capacitors_near(sec.c_b, capacitors)
                      for r in near(1.0 / (sec.pole * c), series, 2))
    ideal = dict(c_b=c_b, r_b=1.0 / (sec.pole * c_b),
                 r_a=None if sec.r_a is None else sec.r_a * r_b / sec.r_b,      # same DC gain
                 c_a=None if sec.c_a is None else sec.c_a * c_b / sec.c_b)      # same HF gain
    std = dict(c_b=c_b, r_b=r_b, r_a=None if sec.r_a is None else snap(ideal["r_a"], series),
               c_a=None if sec.c_a is None else snap(ideal["c_a"], capacitors))
    return replace(sec, **std), _picked(sec, ideal, std)


def _standard_summer(summer: SignedSum, weights, series):
    """Standard R_F (among its neighbours) and R_k = R_F / |w| with the smallest weight error."""
    from avc.circuits.eseries import near, snap

    def error(r_f):
        return max(abs(math.log(snap(r_f / abs(w), series) * abs(w) / r_f)) for w in weights.values())
    r_f = min(near(summer.r_fb, series, 3), key=error)
    pos = tuple((n, r_f / weights[n]) for n, _ in summer.positive)
    neg = tuple((n, r_f / -weights[n]) for n, _ in summer.negative)
    ideal = SignedSum(pos, neg, r_f, r_f, r_f)
    std = SignedSum(tuple((n, snap(r, series)) for n, r in pos),
                    tuple((n, snap(r, series)) for n, r in neg), r_f, r_f, r_f)
    return std, [(name, value, std.parts()[name]) for name, value in ideal.parts().items()]
