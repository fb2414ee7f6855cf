"""Sim-to-real gap: which effect explains prototype 1's measured frequencies (Table 8)?

The ideal model of the thesis plate predicts 98.5, 526.5 and 1430.6 Hz for the first three
bending modes (Table 8); prototype 1 measured 67.9, 489.5 and 1163.9 Hz.  The thesis adjusted its
boundary condition (Section 3.3.1: clamped only near the bolts) to explain the first mode.  Here
``avc.gap`` fits each candidate effect - an elastic clamp, a tip mass (wires, tape), the substrate
thickness and the patch position of Table 5 - to the three frequencies on a coarse model and ranks
them by BIC (a likelihood-ratio test decides whether an effect is significant).

Run: ``python docs/examples/gap_diagnosis.py`` (about a minute: each candidate is fitted with a
few dozen FEM solves).
"""

from pathlib import Path

import numpy as np

from avc.gap.attribution import Measured, rank
from avc.gap.predict import Predictor

MODELS = Path(__file__).resolve().parents[2] / "models"
# a coarse mesh of the thesis plate (4 B4 beam elements, 2 L9 per layer): about 0.1 s per solve
COARSE = [("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2), ("beam.element", "B4")]
CANDIDATES = [("clamp_compliance",), ("tip_mass",), ("substrate_thickness",), ("patch_position",)]

predictor = Predictor(MODELS / "thesis_plate.toml", COARSE, modes=[("bending", 3)])
measured = Measured(np.array([67.9, 489.5, 1163.9]))          # Table 8, prototype 1 (0.5 % uncertainty)
nominal, ranked = rank(predictor, measured, candidates=CANDIDATES)

print(f"nominal model: {np.round(predictor.predict([]).f_hz, 1)} Hz, "
      f"mean frequency error {100 * nominal.f_error_fit:.1f} %")
for r in ranked:
    print(f"{' + '.join(r.candidate):22s} BIC {r.bic:9.1f}  error {100 * r.f_error_fit:5.1f} %  "
          f"significant {r.significant}  {r.values}  at bound {r.at_bound}")
best = ranked[0]

# Checks: the best explanation is the clamp, as the thesis concluded (Section 3.3.1, Table 8's
# adjusted model); it is significant, its fitted stiffness lies inside the effect's bounds, and it
# removes most of the gap: the mean frequency error falls below a quarter of the nominal one
# (from about 21 % to 3 % on this mesh).
assert best.candidate == ("clamp_compliance",) and best.significant
assert not best.at_bound
assert best.f_error_fit < 0.25 * nominal.f_error_fit
