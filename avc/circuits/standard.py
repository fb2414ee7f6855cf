"""Standard parts for the PD of Figure 73 and the RLC plant, with what they change.

The part-level snapping is :func:`avc.circuits.eseries.snap_pd` and
:func:`avc.circuits.eseries.snap_rlc`; this module names each part as in the deck, and compares
the realised response with the exact one over a band (peak relative error).  The op-amp
realisations of other controllers have theirs in :func:`avc.circuits.realise.standard_parts`.

References
----------
IEC 60063:2015 (E series); thesis Section 3.6.1 (Tables 15-16) and Section 3.4.2 (eq. 3.5).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from avc.circuits.compare import peak_relative_error, tf_response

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
