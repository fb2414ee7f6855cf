"""Scripted controller design on the thesis plate: model -> FRF -> ROM -> margins -> tuned PD -> full loop.

The thesis's workflow (Sections 3.2-3.5): the actuator -> sensor frequency response of the plate
with the Rayleigh damping of Table 11 (eq. 2.60), an 8-pole ``tfest`` reduced-order model (eq. 3.4,
Table 12's choice), its margins and sensitivity peaks (Figures 65-67, Table 14), a PD controller
tuned by CasADi under Ms <= 2 (Section 3.5), and a check of that controller on the full model,
which keeps the modes above the ROM's band (Section 3.6.2.2: gains that look perfect on a ROM
can destabilise the real plate).

Run: ``python docs/examples/controller_design.py`` (about 15 s).
"""

from pathlib import Path

import control
import numpy as np

from avc.analysis import allmargin, sensitivity_peaks
from avc.cuf.structure import load_structure
from avc.identify import tfest
from avc.systems.plant import PiezoPlant
from avc.tuning import tune_pd, verify_pd

MODELS = Path(__file__).resolve().parents[2] / "models"

# 1. The plant: actuator voltage -> open-circuit sensor voltage, Rayleigh damping of Table 11.
plate = PiezoPlant(load_structure(MODELS / "thesis_plate.toml"), rayleigh=(4.5, 2.25e-6))
G = plate.select(plate.part.inputs, plate.sensors)
# The model's sensor reads the opposite static sign to the thesis's ROM (eq. 3.4 has K > 0); with
# the sign flipped, u = -C(s) y is negative feedback, as in the thesis's loop (Figure 68).
sign = -1.0

# 2. Its frequency response over the thesis's band, 45 Hz - 2 kHz (modal + residual method).
omega = 2 * np.pi * np.logspace(np.log10(45), np.log10(2000), 800)
frd = G.frequency_response(omega, "fast")
data = control.FrequencyResponseData(sign * frd.frdata[0, 0], omega)

# 3. The reduced-order model: 8 poles, 6 zeros (thesis Section 3.4.1).
rom = tfest(data, 8)
print(f"ROM fit {float(np.ravel(rom.fit_percent)[0]):.2f} %; modes (Hz, zeta):",
      [(round(m.f_hz, 1), round(m.zeta, 5)) for m in rom.modes])

# 4. Open-loop stability analysis of the ROM under unit feedback (Section 3.5).
margins = allmargin(rom.tf)
peaks = sensitivity_peaks(rom.tf)
print(f"ROM: GM {margins.gm:g}, PM {margins.pm:.1f} deg, DM {1e6 * margins.dm:.0f} us, Ms {peaks.Ms:.2f}")

# 5. A PD controller tuned on the ROM, protected against what the ROM does not know: a 20 us
# electronics delay, a realisable derivative (filter tau tuned), and a multiplicative uncertainty
# that grows above the band (|W T| < 1).
s = control.tf("s")
W = 0.08 * (1 + s / 5e3) ** 3 / (1 + s / 2e5) ** 3
band = (2 * np.pi * 300, 2 * np.pi * 1600)          # settle the 2nd and 3rd bending modes fastest
design = tune_pd(rom.tf, ms_max=2.0, kp_bounds=(0, 1000), kd_bounds=(0, 0.1), band=band,
                 tau=(1e-6, 1e-3), delay=20e-6, weight=W)
pd = design.controller
print(f"tuned PD: Kp = {pd.kp:.4g}, Kd = {pd.kd:.4g} s, tau = {pd.tau:.3g} s")

# 6. The verified loop: the same controller on the full model's 60 lowest modes.
full = sign * G.to_statespace(n_modes=60, static_correction=False)
check = verify_pd([rom.tf, full], pd, ms_max=2.0)
for name, c in zip(("ROM", "full model"), check):
    print(f"{name}: stable {c.stable_eigenvalues and c.stable_nyquist}, Ms {c.Ms:.3f}")

# Checks: the ROM reproduces the model's FRF at least as well as the thesis's 8-pole fits reproduced
# the measured ones (Fit % of eq. 2.76; Table 12: 89.48-92.91 %); the loop on the full model is
# stable and meets the Ms <= 2 design limit (tolerance 0.1 %, verify_pd's rtol).
assert float(np.ravel(rom.fit_percent)[0]) > 89.48
assert all(c.stable_eigenvalues and c.stable_nyquist for c in check)
assert all(c.Ms <= 2.0 * 1.001 for c in check)
