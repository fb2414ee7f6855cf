"""Scripted controller design on the thesis plate: model -> FRF -> ROM -> margins -> tuned PD -> full loop.

The thesis's workflow (Sections 3.2-3.5) through ``avc.api``, the functions ``avc run`` is made
of: the actuator -> sensor frequency response of the plate with the Rayleigh damping of Table 11
(eq. 2.60), an 8-pole ``tfest`` reduced-order model (eq. 3.4, Table 12's choice), its margins and
sensitivity peaks (Figures 65-67, Table 14), a PD controller designed by CasADi under Ms <= 2 for the
full model, which keeps what the ROM does not know (Section 3.6.2.2: gains that look perfect on a ROM
can destabilise the real plate), and a check of that controller on the full model, both continuous
(its 60 lowest modes) and sampled at 20 us (Section 3.6.3).

Run: ``python docs/examples/controller_design.py`` (15-30 s).
"""

from pathlib import Path

import numpy as np

from avc import api

MODELS = Path(__file__).resolve().parents[2] / "models"

# 1. The model and its actuator -> sensor frequency response over 45 Hz - 2 kHz.
model = api.build(MODELS / "thesis_plate.toml")          # overrides as with --set: [("section.nx", 8)]
response = api.frf(model, freqs_hz=np.geomspace(45, 2000, 800))
print(f"{model.name}: {model.structure.n_dofs} DOFs, static gain {response.static_gain:+.4f} V/V")

# 2. The reduced-order model: 8 poles, 6 zeros (thesis Section 3.4.1), and the loop's plant: the ROM
# with the sign that makes its static gain positive, so that u = -C(s) y is negative feedback.
rom = api.fit(response.frd, poles=8)
G = api.loop_plant(rom.tf)
fit_percent = rom.fit_percent                           # a float: one input
print(f"ROM fit {fit_percent:.2f} %; modes (Hz, zeta):", [(round(m.f_hz, 1), round(m.zeta, 5)) for m in rom.modes])

# 3. Open-loop stability analysis under unit feedback (Section 3.5).
open_loop = api.margins(G)
m = open_loop.margins
print(f"G alone: GM {m.gm:g}, PM {m.pm:.1f} deg, DM {1e6 * m.dm:.0f} us, Ms {open_loop.sensitivity.Ms:.2f}")

# 4. A PD designed as avc run designs it (api.tune: the damping of modes 2-3, Ms <= 2, the 20 us loop
# delay, the sampled and the analog loops, the 8 V step within the 12 V rails), for the full model
# (40 modes + static correction: a ROM knows nothing above its band); the ROM is evaluated beside it.
plants = api.design_plants(model, rom=G, use_prototypes=False)
pd = api.tune(plants).controller
closed = api.margins(G, pd)
print(f"tuned PD: Kp = {pd.kp:.4g}, Kd = {pd.kd:.4g} s, tau = {pd.tau:.3g} s; "
      f"loop on the ROM: stable {closed.margins.stable}, Ms {closed.sensitivity.Ms:.3f}")

# 5. The verified loop: the same controller on the full model (its 80 lowest modes with the static
# correction of the others: a finer model than the design's 40, the sensor read with the ROM's
# polarity; margins and Ms with the exact 20 us delay) and in the sampled loop at 20 us (40 modes +
# static correction, as avc.simulate runs it).
full = api.full_plant(model, n_modes=80)
check = api.margins(full, pd)
sampled = api.sampled_stability(api.sampled_plant(model), pd)
print(f"full model: stable {check.margins.stable}, Ms {check.sensitivity.Ms:.3f}; "
      f"sampled loop: largest |z| {sampled['max_abs_z']:.5f}")

# Checks: the ROM reproduces the model's FRF at least as well as the thesis's 8-pole fits reproduced
# the measured ones (Fit % of eq. 2.76; Table 12: 89.48-92.91 %); on the 80-mode full model the loop
# is stable and meets the Ms <= 2 design limit (tolerance 0.5 %: the design's model has 40 modes);
# on the ROM, which reproduces the full model in the band to its fit error, the loop is stable with
# Ms within 5 % of the limit; the sampled loop is stable (|z| < 1).
assert fit_percent > 89.48
assert check.margins.stable and check.sensitivity.Ms <= 2.0 * 1.005
assert closed.margins.stable and closed.sensitivity.Ms <= 2.0 * 1.05
assert sampled["stable"]
