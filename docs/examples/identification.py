"""Identification from a measured FRF: CSV -> tfest -> modal table -> damping -> Rayleigh fit.

Thesis Sections 3.2.2-3.4.1: a stepped-sine FRF of 1000 frequencies between 45 Hz and 2 kHz is
fitted by ``tfest`` (eqs. 2.73-2.76; the order chosen as in Table 12), its poles give the modal
table (Table 13: wn, zeta, residue), the half-power widths of the measured peaks give a second
damping estimate (eq. 2.64, Table 9), and eq. 2.61 is fitted to the damping ratios (Table 11).

There is no measurement file in the repository, so this script first makes one: the thesis's
ROM of prototype 3 (eq. 3.4) with 1 % complex relative noise, written as ``freq_hz,re,im``.

Run: ``python docs/examples/identification.py`` (a few seconds).
"""

from pathlib import Path

import control
import numpy as np

from avc.identify import half_power_damping, rayleigh_fit, rayleigh_zeta, select_order
from avc.identify.synthetic import noisy_frd
from avc.io.frf import read_frf, write_frf

# 0. The "measurement": eq. 3.4 sampled at 1000 log-spaced frequencies, 1 % relative noise.
s = control.tf("s")
G_thesis = (5.801e6 * (s**2 + 24.37 * s + 2.816e5) * (s**2 + 68.23 * s + 1.395e7) * (s**2 + 321.4 * s + 9.477e7)
            / ((s**2 + 13.96 * s + 2.585e5) * (s**2 + 39.83 * s + 1.004e7) * (s**2 + 141.1 * s + 6.476e7)
               * (s**2 + 406.4 * s + 1.584e8)))
f_meas = np.logspace(np.log10(45), np.log10(2000), 1000)
csv = Path("prototype3_frf.csv")                                  # in the current folder
write_frf(csv, noisy_frd(G_thesis, 2 * np.pi * f_meas, 0.01, seed=3))

# 1. Read it back (a user's measured file) and choose the order as Table 12 did, by BIC.
frd = read_frf(csv)
best, orders = select_order(frd, (6, 8, 10), criterion="bic")     # unit weight, eq. 2.75
fit_percent = {row["n_poles"]: row["fit_percent"] for row in orders}   # floats (one input)
print("Fit % by number of poles (Table 12 style):", {k: round(v, 2) for k, v in fit_percent.items()})
fit = best                                                         # 8 poles: the thesis's choice too

# 2. The modal table (Table 13 form: r wn^2 / (s^2 + 2 zeta wn s + wn^2)).
print(" mode   f (Hz)   zeta*1e3   residue*1e3")
for i, m in enumerate(fit.modes, start=1):
    print(f"{i:5d} {m.f_hz:8.1f} {1e3 * m.zeta:10.3f} {1e3 * m.residue:12.3f}")
f_fit = np.array([m.f_hz for m in fit.modes])
zeta_fit = np.array([m.zeta for m in fit.modes])

# 3. Half-power damping of the measured peaks of modes 1-3 (eq. 2.64), each within +-8 % of its
# fitted frequency.  Mode 1's peak (80.9 Hz) has the first anti-resonance 4 % above it (84.5 Hz,
# docs/circuits.md), which narrows its upper half: its half-power estimate is biased.
f = frd.omega / (2 * np.pi)
mag = np.abs(frd.frdata[0, 0])
zeta_hp = []
for fn in f_fit[:3]:
    band = (f > 0.92 * fn) & (f < 1.08 * fn)
    zeta_hp.append(half_power_damping(f[band], mag[band])[1])
print("half-power zeta*1e3, modes 1-3:", np.round(1e3 * np.array(zeta_hp), 2))

# 4. Rayleigh damping fitted to the tfest ratios (eq. 2.61, rows weighted by 1/w as Table 11).
alpha, beta = rayleigh_fit(f_fit, zeta_fit)
print(f"Rayleigh fit: alpha_M = {alpha:.3f} 1/s, beta_K = {beta * 1e6:.3f}e-6 s")

# Checks.  Truth: Table 13's wn (508.4, 3168.8, 8047.6, 12587 rad/s) and zeta (13.73, 6.284, 8.765,
# 16.15 e-3) of eq. 3.4.
wn_13 = np.array([508.4, 3168.8, 8047.6, 12587])
zeta_13 = np.array([13.73, 6.284, 8.765, 16.15]) * 1e-3
# * BIC picks 8 poles, as the thesis chose (Table 12); as in Table 12, 6 poles fit clearly worse
#   and 10 poles no better than 8 (within 0.5 points of Fit %).
assert best.n_poles == 8
assert fit_percent[6] < fit_percent[8] - 5 and abs(fit_percent[10] - fit_percent[8]) < 0.5
# * Natural frequencies within 0.1 % and damping ratios within 5 % of Table 13 with 1 % noise
#   (the accuracy of docs/benchmarks.md's bench_identify on this case: 1.5e-4 and 3e-3).
assert np.allclose(2 * np.pi * f_fit, wn_13, rtol=1e-3)
assert np.allclose(zeta_fit, zeta_13, rtol=0.05)
# * The half-power estimates of modes 2 and 3 agree with the fit within 10 % (three to five points
#   per half-power band on this grid: a coarse estimate, as Table 9's are); mode 1's lies above.
assert np.allclose(zeta_hp[1:], zeta_fit[1:3], rtol=0.10) and zeta_hp[0] > zeta_fit[0]
# * The Rayleigh fit equals eq. 2.61 fitted to Table 13 itself within 5 %.
alpha_13, beta_13 = rayleigh_fit(wn_13 / (2 * np.pi), zeta_13)
assert abs(alpha / alpha_13 - 1) < 0.05 and abs(beta / beta_13 - 1) < 0.05
# * and it reproduces the fitted ratios it came from within 40 % (eq. 2.61 has two parameters for
#   four modes: Table 11's fits leave residuals of this size too).
assert np.allclose(rayleigh_zeta(alpha, beta, f_fit), zeta_fit, rtol=0.4)
