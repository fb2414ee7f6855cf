"""Analog circuits from a fit: the RLC plant, the PD controller and their loop, run in ngspice.

Thesis Sections 3.4.2 and 3.6.1: a fitted transfer function becomes one series R-L-C per mode
(eqs. 2.85-2.89 and 3.5) summed by op-amp adders (eqs. 2.90, 2.91, 3.6); a PD gain pair becomes
the three op-amp stages of Figure 73 (eqs. 3.10-3.14); the two together form the closed loop of
eq. 3.9.  Each deck is written as a file and run in ngspice, and its response is compared with
python-control's.

Run: ``python docs/examples/netlist.py`` (a few seconds; needs ngspice).
"""

from pathlib import Path

import control
import numpy as np

from avc.circuits.compare import nrmse, peak_relative_error, tf_response, tf_step
from avc.circuits.loop import loop_netlist, loop_transfer_function
from avc.circuits.ngspice import AC, Tran, simulate
from avc.circuits.opamp import IdealOpAmp
from avc.circuits.pd import pd_netlist, pd_values
from avc.circuits.rlc import mode_table, rlc_design, rlc_netlist
from avc.circuits.spice import write_spice
from avc.identify import tfest
from avc.identify.synthetic import noisy_frd
from avc.io.tfjson import write_tf_json

# 1. A fit: here of frequency data from the thesis's ROM (eq. 3.4) with 0.5 % noise.
s = control.tf("s")
G_thesis = (5.801e6 * (s**2 + 24.37 * s + 2.816e5) * (s**2 + 68.23 * s + 1.395e7) * (s**2 + 321.4 * s + 9.477e7)
            / ((s**2 + 13.96 * s + 2.585e5) * (s**2 + 39.83 * s + 1.004e7) * (s**2 + 141.1 * s + 6.476e7)
               * (s**2 + 406.4 * s + 1.584e8)))
omega = 2 * np.pi * np.logspace(np.log10(45), np.log10(2000), 600)
fit = tfest(noisy_frd(G_thesis, omega, 0.005, seed=1), 8)
G = fit.tf

out = Path("netlists")                                          # in the current folder
out.mkdir(exist_ok=True)
write_tf_json(out / "fit.json", G, **fit.to_dict())            # what `avc fit -o` writes

# 2. The RLC equivalent: C = 5, 1, 1, 1 uF and R_F = 1 kOhm as in Section 3.4.2.
design = rlc_design(G, caps=[5e-6, 1e-6, 1e-6, 1e-6], r_f=1e3)
for row in mode_table(design):
    print(f"mode {row['mode']}: C = {row['C_F']:.3g} F, L = {row['L_H']:.4g} H, R = {row['R_ohm']:.4g} ohm")
plant_deck = rlc_netlist(design, IdealOpAmp())
(out / "plant.cir").write_text(write_spice(plant_deck))
f, h_spice = simulate(plant_deck, [AC(45, 2500, 200)]).ac("out")
plant_err = peak_relative_error(tf_response(G, f), h_spice)

# 3. The PD controller of Table 15 (Kp = 13.22, Kd = 5.75e-4 s), derivative filter at 20 kHz.
pd = pd_values(13.22, 5.75e-4)
pd_deck = pd_netlist(pd, IdealOpAmp())
(out / "pd.cir").write_text(write_spice(pd_deck))
f_pd, c_spice = simulate(pd_deck, [AC(10, 1e5, 50)]).ac("out")
pd_err = peak_relative_error(tf_response(pd.transfer_function(), f_pd), c_spice)

# 4. The closed loop of Figure 73: a 1 V step disturbance at the plant input, 50 ms.
loop_deck = loop_netlist(design, pd, IdealOpAmp())
(out / "loop.cir").write_text(write_spice(loop_deck))
t, y = simulate(loop_deck, [Tran(5e-6, 0.05)]).tran("out", step=5e-6)
loop_err = nrmse(tf_step(loop_transfer_function(G, pd.transfer_function()), t), y)

print(f"decks in {out}: plant AC error {plant_err:.2e} of the peak, PD AC error {pd_err:.2e}, "
      f"loop step NRMSE {loop_err:.2e}")

# Checks (tolerances of tests/test_circuits_*.py, docs/circuits.md): with an ideal-ish op-amp the
# plant deck follows the fitted G(s) within 1 % of its peak, the PD deck follows C(s) within 1 %,
# and the loop's step response follows G/(1 + C G) (eq. 3.9) within 2 % NRMSE.
# The inductors follow eq. 3.5, L_i = 1/(C_i wn_i^2), with Table 13's wn (508.4, 3168.8, 8047.6,
# 12587 rad/s) within 0.5 % (the fit's wn differ from eq. 3.4's by < 0.1 %; L goes as wn^-2).
table13_L = 1 / (np.array([5e-6, 1e-6, 1e-6, 1e-6]) * np.array([508.4, 3168.8, 8047.6, 12587]) ** 2)
assert np.allclose([row["L_H"] for row in mode_table(design)], table13_L, rtol=5e-3)
assert plant_err < 0.01
assert pd_err < 0.01
assert loop_err < 0.02
