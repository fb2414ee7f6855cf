"""One sentence per controller: where it is stable, where not, and why.

A controller is judged on up to four loops, in this order: the ROM (continuous), the full model
(continuous), the sampled loop (the full model, ZOH, the loop delay and the filter) and the
analog loop (the op-amp stages and the sensing chain).  Each verdict carries its margin as text and, for an unstable
loop, the frequency of its worst pole.  When the verdicts differ, the sentence names the first
loop (in that order) that is unstable after one that is stable, and gives the difference
between the two as the reason:

* ROM stable, full model (or, without it, the sampled loop) unstable above the fitted band:
  the modes above the fitted band, which the ROM does not have;
* within the band: the full model's in-band dynamics, which the ROM only approximates;
* full model stable, sampled loop unstable: the sampling (hold, delay, filter);
* continuous or sampled stable, analog loop unstable: the analog chain (the sensing high-pass of
  the sensor's capacitance on the input resistor, the op-amp stages' lag);
* ROM unstable, a later loop stable: the ROM's fit error.

References
----------
Thesis Sections 3.5 (margins of the ROM) and 3.6.2.2 (the Ziegler-Nichols PD, stable on the ROM,
unstable on the structure).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from avc.errors import InvalidRequestError

#: Loops in the order they add reality, and how the sentence names them.
LOOPS = {"rom": "on the ROM", "full": "on the continuous full model",
         "sampled": "in the sampled loop", "analog": "in the analog loop"}


@dataclass(frozen=True)
class LoopVerdict:
    """The controller on one loop: ``loop`` (a key of :data:`LOOPS`), ``stable``, its margin as
    text (e.g. ``"Ms 1.11"``, ``"largest |z| 2.27"``) and the worst pole's frequency (Hz)."""

    loop: str
    stable: bool
    margin: str = ""
    f_hz: float | None = None

    def __post_init__(self):
        if self.loop not in LOOPS:
            raise InvalidRequestError(f"unknown loop {self.loop!r}; expected one of "
                                      f"{', '.join(LOOPS)}", key="loop")

    def phrase(self):
        where = LOOPS[self.loop]
        if not self.stable and self.f_hz is not None and math.isfinite(self.f_hz):
            where += f" at {_hz(self.f_hz)}"
        return f"{where} ({self.margin})" if self.margin else where


def _hz(f):
    return f"{f / 1e3:.3g} kHz" if f >= 1e3 else f"{f:.3g} Hz"


def _reason(before, after, band_hz, sample_s):
    """Why ``after`` is unstable when ``before`` is stable."""
    above = after.f_hz is not None and band_hz is not None and after.f_hz > band_hz[1]
    band = "" if band_hz is None else f" ({band_hz[0]:g}-{band_hz[1]:g} Hz)"
    if before.loop == "rom" and after.loop in ("full", "sampled"):
        if above or after.f_hz is None and band_hz is None:
            return f"the modes above the fitted band{band}, which the ROM does not have"
        return f"the full model's dynamics within the fitted band{band}, which the ROM only " \
               "approximates"
    if after.loop == "sampled":
        hold = "" if sample_s is None else f" every {sample_s * 1e6:g} us"
        return f"the sampling (zero-order hold{hold}, the loop delay and the filter), which the " \
               "continuous loop does not have"
    if after.loop == "analog":
        return ("the analog chain (the sensing high-pass of the sensor's capacitance on the input resistor "
                "and the op-amp stages' lag), which the other loops do not have")
    return "the difference between the two loops"


def verdict_sentence(name, verdicts, band_hz=None, sample_s=None) -> str:
    """One sentence for controller ``name`` from its :class:`LoopVerdict` list.

    Parameters
    ----------
    name : str
        The controller (e.g. ``"Ziegler-Nichols"``).
    verdicts : sequence of LoopVerdict
        At most one per loop, any order.
    band_hz : (float, float), optional
        The ROM's fitted band, to tell modes above it from modes within it.
    sample_s : float, optional
        Sampling period of the sampled loop.

    Returns
    -------
    str
        E.g. ``"Ziegler-Nichols: stable on the ROM (Ms 5.13), unstable in the sampled loop at
        25 kHz (largest |z| 2.27): the modes above the fitted band (45-2000 Hz), which the ROM
        does not have."``

    Examples
    --------
    >>> verdict_sentence("PD", [LoopVerdict("rom", True, "Ms 1.11"),
    ...                         LoopVerdict("sampled", True, "largest |z| 0.99994")])
    'PD: stable on the ROM (Ms 1.11) and in the sampled loop (largest |z| 0.99994).'
    """
    order = list(LOOPS)
    seen = {}
    for v in verdicts:
        if v.loop in seen:
            raise InvalidRequestError(f"two verdicts for the loop {v.loop!r}")
        seen[v.loop] = v
    if not seen:
        raise InvalidRequestError("no verdict to summarise")
    ordered = sorted(seen.values(), key=lambda v: order.index(v.loop))
    stable = [v for v in ordered if v.stable]
    unstable = [v for v in ordered if not v.stable]
    if not unstable:
        return f"{name}: stable {_join(stable)}."
    if not stable:
        return f"{name}: unstable {_join(unstable)}."
    first_bad = next((i for i, v in enumerate(ordered)
                      if not v.stable and any(w.stable for w in ordered[:i])), None)
    if first_bad is None:                       # unstable only before the stable ones: the ROM
        reason = "the ROM's fit error (the loops on the model it approximates are stable)"
    else:
        before = [w for w in ordered[:first_bad] if w.stable][-1]
        reason = _reason(before, ordered[first_bad], band_hz, sample_s)
    return f"{name}: stable {_join(stable)}, unstable {_join(unstable)}: {reason}."


def _join(verdicts):
    parts = [v.phrase() for v in verdicts]
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]
