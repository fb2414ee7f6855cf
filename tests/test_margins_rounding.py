"""allmargin ignores phase crossings that are rounding: a loop settled to its feedthrough.

A modal model with displacement output has C B = 0, so far above its poles Im L decays as 1/w^3 and
its sign is rounding noise around the static-correction feedthrough.  Reference: a brute-force scan
of L(j w) on a dense logarithmic grid (MATLAB's allmargin reports the crossings such a scan shows).
"""

from __future__ import annotations

import numpy as np
import pytest

from avc.analysis import LoopResponse, allmargin


def _brute_phase_crossovers(loop, lo, hi, n=400_000):
    w = np.geomspace(lo, hi, n)
    h = LoopResponse(loop)(w)
    g = h.imag
    i = np.nonzero((np.sign(g[:-1]) != np.sign(g[1:])) & (h.real[:-1] < 0))[0]
    keep = np.abs(g[i]) > 1e-9 * np.abs(h[i])         # the scan's own noise floor
    return w[i[keep]]


@pytest.fixture(scope="module")
def plate_loop():
    from avc.cuf.structure import load_structure
    from avc.systems.plant import PiezoPlant
    s = load_structure("models/thesis_plate.toml")
    G = PiezoPlant(s, rayleigh=(4.5, 2.25e-6)).select(["actuator"], ["sensor"]).to_statespace(n_modes=40)
    return -G


def test_plate_loop_has_no_crossings_at_rounding_level(plate_loop):
    """thesis_plate, 40 modes + static correction, -G (the loop of docs/control.md): every phase
    crossover allmargin reports is one a 400,000-point scan over 10 rad/s - 1e13 rad/s also finds (0.5 %),
    none lies above 1e3 x the fastest pole, and the smallest gain margin is 9.32 at 52.4 krad/s."""
    m = allmargin(plate_loop)
    fastest = np.max(np.abs(LoopResponse(plate_loop).poles))
    assert np.all(m.gm_frequencies < 1e3 * fastest)
    brute = _brute_phase_crossovers(plate_loop, 10.0, 1e13)
    assert brute.size == m.gm_frequencies.size
    for w in m.gm_frequencies:
        assert np.min(np.abs(brute / w - 1)) < 5e-3
    assert m.gm == pytest.approx(9.32, rel=2e-3)
    assert abs(m.gm_frequencies[np.argmin(m.gain_margins)] / 52.38e3 - 1) < 2e-3
