"""The thesis ROM (eq. 3.4) built from the reference TOML, shared by the circuit tests."""

from __future__ import annotations

import numpy as np
import pytest


def rom_tf(reference):
    """G_est(s) of eq. 3.4 built from ``[rom]``: gain, zero and pole quadratics."""
    from avc.gap.control import rom_plant
    return rom_plant(reference["rom"])


def test_rom_from_reference(reference):
    """Eq. 3.4: G(0) = K prod(zero constants) / prod(pole constants) (closed form, 1e-12) and
    the pole natural frequencies are those of Table 13 (printed to 4-5 digits, 2e-4)."""
    import control
    rom = reference["rom"]
    G = rom_tf(reference)
    dc = rom["gain"] * np.prod([z[2] for z in rom["zeros"]]) \
        / np.prod([p[2] for p in rom["poles"]])
    assert control.dcgain(G) == pytest.approx(dc, rel=1e-12)
    wn = np.sort(np.abs(control.poles(G)))[::2]
    np.testing.assert_allclose(wn, rom["modes"]["wn_rad_s"], rtol=2e-4)
