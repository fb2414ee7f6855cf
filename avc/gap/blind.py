"""Blind cases: hidden effects drawn at random, synthetic measurements, diagnosis scored.

:func:`draw_case` picks parameter values for the hidden effects uniformly in
their boxes and keeps a draw only if the effect is *visible*: the mean
relative frequency change it causes is at least ``visibility`` times the
noise level (magnitudes then range from barely visible to large).  The
measurements come from ``truth`` (another mesh than the diagnosing model: a
model-form difference) with relative Gaussian noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avc.gap.attribution import Measured
from avc.gap.effects import REGISTRY


@dataclass
class BlindCase:
    hidden: dict            # {effect: {param: value}}
    measured: Measured
    visibility: float       # mean |relative change| / noise


def draw_case(truth, names, rng, noise: float = 0.002, visibility: float = 3.0, tries: int = 20) -> BlindCase:
    """A visible blind case with the effects ``names`` hidden in ``truth``'s modal table."""
    f_nominal = truth.predict([]).f_hz
    for _ in range(tries):
        hidden = {}
        for name in names:
            e = REGISTRY[name]
            hidden[name] = {p.name: p.from_unit(float(rng.uniform(0.05, 0.95))) for p in e.params}
        f = truth.predict([(REGISTRY[n], v) for n, v in hidden.items()]).f_hz
        vis = float(np.mean(np.abs(f / f_nominal - 1))) / noise
        if vis >= visibility:
            meas = Measured(f * (1 + noise * rng.standard_normal(f.size)), sigma_f=max(noise, 0.005))
            return BlindCase(hidden, meas, vis)
    raise ValueError(f"no visible draw of {names} in {tries} tries")
