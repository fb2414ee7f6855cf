"""Ziegler-Nichols tuning (Table 2) and the ultimate gain of a loop.

References
----------
Ziegler, J. G., Nichols, N. B. (1942). Optimum settings for automatic
controllers. Trans. ASME 64, 759-768.  Thesis Section 2.3.4 (Table 2) and
Section 3.5 (Ku where the smallest phase margin falls to 3 deg, eq. 3.7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from avc.errors import InvalidRequestError

#: Table 2: (Kp / Ku, Ti / Tu, Td / Tu)
TABLE_2 = {"P": (0.5, None, None), "PI": (0.45, 1 / 1.2, None),
           "PD": (0.8, None, 1 / 8), "PID": (0.6, 1 / 2, 1 / 8)}


@dataclass
class UltimateGain:
    """``Ku``, ``Tu`` (s), the frequency ``w_u`` (rad/s) and how they were obtained.

    ``method`` is ``"gain margin"`` (true stability limit) or
    ``"phase-margin threshold"`` (the thesis's rule for an infinite gain
    margin: the smallest gain at which some phase margin falls to
    ``pm_threshold_deg``).
    """

    Ku: float
    Tu: float
    w_u: float
    method: str
    pm_threshold_deg: float | None = None

    def to_dict(self):
        return dict(self.__dict__)


@dataclass
class ZieglerNichols:
    """Gains of one row of Table 2: ``Kp``, ``Ki = Kp/Ti``, ``Kd = Kp Td``."""

    kind: str
    Kp: float
    Ti: float | None
    Td: float | None
    Ki: float
    Kd: float

    def to_dict(self):
        return dict(self.__dict__)


def ziegler_nichols(Ku, Tu, kind="PD") -> ZieglerNichols:
    """Table 2 of the thesis.  ``ziegler_nichols(16.52, 348.2e-6, "PD")`` gives
    ``Kp = 13.22``, ``Td = 43.5 us``, ``Kd = 5.75e-4`` (Table 15).

    >>> round(ziegler_nichols(16.52, 348.2e-6, "P").Kp, 2)
    8.26
    """
    if kind not in TABLE_2:
        raise InvalidRequestError(f"unknown controller type {kind!r}; expected one of "
                                  f"{', '.join(TABLE_2)}")
    if not (Ku > 0 and Tu > 0):
        raise InvalidRequestError(f"Ku and Tu must be positive, got Ku={Ku}, Tu={Tu}")
    a, ti, td = TABLE_2[kind]
    kp = a * Ku
    Ti = None if ti is None else ti * Tu
    Td = None if td is None else td * Tu
    return ZieglerNichols(kind, kp, Ti, Td, 0.0 if Ti is None else kp / Ti,
                          0.0 if Td is None else kp * Td)


def ultimate_gain(loop, pm_threshold_deg=3.0, *, omega=None) -> UltimateGain:
    """Ultimate gain and period of ``K L`` for a proportional gain ``K > 0``.

    With a finite gain margin above 1, ``Ku`` is the smallest such margin
    and ``Tu = 2 pi / w`` at its phase crossover.  Otherwise (the thesis
    ROM: gain margin infinite) ``Ku`` is the smallest ``K`` for which some
    gain crossover of ``K L`` has a phase margin at most ``pm_threshold_deg``,
    and ``Tu`` is the period of that crossover.

    Notes
    -----
    A crossover of ``K L`` at ``w`` needs ``K = 1/|L(j w)|`` and keeps the
    phase margin ``pm(w) = angle(-L(j w))``; so ``Ku`` is the minimum of
    ``1/|L|`` over the frequencies where ``|pm| <= threshold``, found at the
    ends of those intervals (polished where ``pm`` equals the threshold) or
    at peaks of ``|L|`` inside them.  No gain scan.

    References
    ----------
    Thesis Section 3.5: ``Ku = 16.52`` at 3 deg, ``Tu = 348.2 us``.
    """
    from avc.analysis.margins import allmargin          # scipy: loaded on use, not when the command
    from avc.analysis.response import LoopResponse      # line reads avc.tuning.defaults
    resp = loop if isinstance(loop, LoopResponse) else LoopResponse(loop)
    m = allmargin(resp, omega=omega)
    if np.isfinite(m.gm):
        i = int(np.nonzero(m.gain_margins == m.gm)[0][0])
        w = m.gm_frequencies[i]
        if w == 0:
            raise InvalidRequestError("the gain margin is at w = 0: no oscillation period")
        return UltimateGain(m.gm, 2 * np.pi / w, w, "gain margin")
    w = np.asarray(resp.grid() if omega is None else omega, float)
    candidates = _threshold_candidates(resp, w, pm_threshold_deg)
    if not candidates:
        raise InvalidRequestError(f"no gain makes a phase margin fall to {pm_threshold_deg} deg")
    ku, wu = min(candidates)
    return UltimateGain(ku, 2 * np.pi / wu, wu, "phase-margin threshold", pm_threshold_deg)


def _threshold_candidates(resp, w, thr):
    from scipy.optimize import brentq, minimize_scalar
    pm = lambda x: np.abs(np.degrees(np.angle(-resp(np.atleast_1d(x)))))
    inv = lambda x: 1.0 / np.abs(resp(np.atleast_1d(x)))
    below = pm(w) <= thr
    out = []
    for i in np.nonzero(below[1:] != below[:-1])[0]:
        f = lambda x: pm(x)[0] - thr
        if np.sign(f(w[i])) != np.sign(f(w[i + 1])) and abs(f(w[i]) - f(w[i + 1])) < 180:
            x = brentq(f, w[i], w[i + 1], xtol=1e-13 * w[i + 1])
            out.append((float(inv(x)[0]), float(x)))
    idx = np.nonzero(below)[0]
    out += [(float(inv(w[i])[0]), float(w[i])) for i in idx[[0, -1]]] if idx.size else []
    mag = np.abs(resp(w))
    for i in idx[(idx > 0) & (idx < w.size - 1)]:
        if mag[i] > mag[i - 1] and mag[i] >= mag[i + 1]:
            r = minimize_scalar(lambda x: inv(x)[0], bounds=(w[i - 1], w[i + 1]), method="bounded")
            if pm(r.x)[0] <= thr:
                out.append((float(r.fun), float(r.x)))
    return out
