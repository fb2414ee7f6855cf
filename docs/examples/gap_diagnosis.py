"""Sim-to-real gap: which effect explains prototype 1's measured frequencies (Table 8)?

The ideal model of the thesis plate predicts 98.5, 526.5 and 1430.6 Hz for the first three
bending modes (Table 8); prototype 1 measured 67.9, 489.5 and 1163.9 Hz.  The thesis adjusted its
boundary condition (Section 3.3.1: clamped only near the bolts) to explain the first mode.  Here
``avc.gap.diagnose`` fits each candidate effect - an elastic clamp, a tip mass (wires, tape), the
substrate thickness and the patch position of Table 5 - to modes 1 and 2 of prototype 1 on a coarse
model, ranks them by BIC (a likelihood-ratio test decides whether an effect is significant), and
checks the winner on the held-out mode 3.  The measured data come from the manifest
``models/prototypes/thesis_prototypes.toml`` (Tables 8-10 and eq. 3.4), as `avc diagnose` reads it.

Run: ``python docs/examples/gap_diagnosis.py`` (about a minute: each candidate is fitted with a
few dozen FEM solves).
"""

from pathlib import Path

from avc.gap.diagnose import diagnose

MODELS = Path(__file__).resolve().parents[2] / "models"
# a coarse mesh of the thesis plate (4 B4 beam elements, 2 L9 per layer): about 0.1 s per solve
COARSE = [("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2), ("beam.element", "B4")]
CANDIDATES = ["clamp_compliance", "tip_mass", "substrate_thickness", "patch_position"]

diagnosis = diagnose(MODELS / "thesis_plate.toml", MODELS / "prototypes" / "thesis_prototypes.toml",
                     holdout=(3,), prototype="prot1", overrides=COARSE, use_zeta=False,
                     candidates=CANDIDATES, progress=None)
modal = diagnosis.modal
print(f"{diagnosis.prototype}, {modal['table']} ({modal['source']}): measured {[float(f) for f in modal['f_hz']]} Hz, "
      f"nominal model {[round(float(f), 1) for f in modal['nominal_f_hz']]} Hz")
for row in modal["ranking"]:
    print(f"{' + '.join(row['candidate']):22s} BIC {row['bic']:9.1f}  modes 1-2 error {100 * row['gap_fit']:5.2f} %  "
          f"mode 3 (held out) {100 * row['gap_hold']:5.2f} %  significant {row['significant']}  {row['values']}")
best = modal["ranking"][0]
before, after = modal["measures"]["nominal"], modal["measures"]["top"]
print(f"gap on modes 1-2: {before['f_error_pct_fit']:.1f} % -> {after['f_error_pct_fit']:.2f} %; "
      f"on mode 3: {before['f_error_pct_hold']:.1f} % -> {after['f_error_pct_hold']:.1f} %")

# Checks: the best explanation is the clamp, as the thesis concluded (Section 3.3.1, Table 8's
# adjusted model); it is significant and not at a bound of its box; it removes most of the gap on
# the modes it was fitted to (below a tenth of the nominal error) and more than half of it on the
# mode it never saw (docs/gap.md: 22.7 -> 0.62 % and 16.9 -> 7.0 % on this mesh).
assert best["candidate"] == ["clamp_compliance"] and best["significant"] and not best["implausible"]
assert after["f_error_pct_fit"] < 0.1 * before["f_error_pct_fit"]
assert after["f_error_pct_hold"] < 0.5 * before["f_error_pct_hold"]
