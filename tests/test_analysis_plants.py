"""Plants shared by the analysis and tuning tests (imported by the other test modules).

* :func:`rom`: the thesis ROM, eq. 3.4, built from ``[rom]`` of the reference file.
* :func:`modal_loop`: a lightly damped non-collocated modal loop (beam-like
  mode shapes, sensor and actuator at different points).
* :func:`synthetic_plate`: the ROM plus three lightly damped modes above its
  fitted band and a 20 us electronics delay (Pade): a stand-in for the full
  ``thesis_plate`` model until ``avc.systems`` exists.
"""

import numpy as np
import control


def rom(reference):
    """Eq. 3.4 from [rom]."""
    from avc.gap.control import rom_plant
    return rom_plant(reference["rom"])


def modal_loop(n=30, zeta=0.005, gain=1.0, xa=0.17, xs=0.71):
    """``sum_k g wn_1^2 sin(k pi xs) sin(k pi xa) / (s^2 + 2 zeta wn_k s + wn_k^2)``."""
    k = np.arange(1, n + 1)
    wn = 2 * np.pi * 30 * k ** 1.5
    A = np.zeros((2 * n, 2 * n))
    B = np.zeros((2 * n, 1))
    C = np.zeros((1, 2 * n))
    for i in range(n):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[0, 1], [-wn[i] ** 2, -2 * zeta * wn[i]]]
        B[2 * i + 1, 0] = np.sin(k[i] * np.pi * xa)
        C[0, 2 * i] = gain * wn[0] ** 2 * np.sin(k[i] * np.pi * xs)
    return control.ss(A, B, C, 0)


def modal_terms(loop_params, omega):
    """Brute-force reference: the modal sum evaluated term by term (no realisation)."""
    n, zeta, gain, xa, xs = loop_params
    k = np.arange(1, n + 1)
    wn = 2 * np.pi * 30 * k ** 1.5
    s = 1j * np.asarray(omega)[:, None]
    r = gain * wn[0] ** 2 * np.sin(k * np.pi * xs) * np.sin(k * np.pi * xa)
    return np.sum(r / (s ** 2 + 2 * zeta * wn * s + wn ** 2), axis=1)


EXTRA_MODES = [(2.5e4, -0.004), (4.5e4, 0.003), (7.0e4, -0.002)]   # (wn rad/s, residue)


def synthetic_plate(reference, delay=20e-6):
    s = control.tf("s")
    extra = sum(r * w ** 2 / (s ** 2 + 2 * 0.01 * w * s + w ** 2) for w, r in EXTRA_MODES)
    num, den = control.pade(delay, 3)
    return control.series(control.ss(rom(reference)) + control.ss(extra),
                          control.ss(control.tf(num, den)))


def uncertainty_weight():
    """0.08 in the band, rising as w^3 from 5000 rad/s (third-order lead, capped at 2e5 rad/s)."""
    from avc.api import uncertainty_weight as weight
    return weight()


def test_rom_residues_match_table_13(reference):
    """Table 13 (derived column): residues r_i of wn^2/(s^2 + ...) of eq. 3.4, within 3 %.

    ``r = 2 |rho| w_d / w_n^2`` from the pole residue ``rho``; modes 2-4 agree within 0.2 %,
    mode 1 gives 6.88e-3 against 6.73e-3 printed (its residue has a real part
    the one-coefficient form ignores).
    """
    G = rom(reference)
    poles = np.roots(G.den[0][0])
    res = []
    for p in sorted(poles[poles.imag > 0], key=abs):
        others = [q for q in poles if abs(q - p) > 1e-9 and abs(q - p.conjugate()) > 1e-9]
        value = np.polyval(G.num[0][0], p) / np.prod(p - np.array(others)) / (p - p.conjugate())
        res.append(abs(2 * value / abs(p) ** 2 * p.imag))   # r wn^2 = 2 Im(p) |residue|
    np.testing.assert_allclose(res, np.array(reference["rom"]["modes"]["derived_residue_e3"]) * 1e-3,
                               rtol=0.03)
