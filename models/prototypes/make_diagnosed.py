"""Diagnose the three prototypes and write their fitted clamps and damping to diagnosed.toml.

The control design (``avc run``, ``avc.api.design_plants``) designs one controller for the nominal
plate and for the prototypes as the diagnosis sees them. This script makes those models, with
``avc.gap`` only (nothing typed in):

1. ``avc.gap.diagnose.diagnose_all`` on thesis_prototypes.toml (Table 8 frequencies, Table 9
   damping ratios) against thesis_plate.toml on the coarse mesh of the gap tests (1100 DOFs, within
   1.5 % of thesis_plate's bending frequencies), the candidates ``clamp_compliance`` and
   ``rayleigh_damping``: the clamp must rank first (it does for all three, docs/gap.md);
2. the clamp and the Rayleigh damping fitted together on the three modes of the same table
   (``avc.gap.attribution.fit_candidate``): forward selection keeps the damping only where it is
   significant at sigma_zeta = 25 % (prototype 2), but the control design needs each prototype's
   damping, so the joint fit is taken for all three.

Equivalent command for step 1 (its report.json holds the ranking)::

    avc diagnose models/thesis_plate.toml --measured models/prototypes/thesis_prototypes.toml \\
        --candidates clamp_compliance,rayleigh_damping --max-effects 2 \\
        --set "beam.breaks_mm=[0, 8, 38, 68, 108]" --set section.nx=2 --set beam.element=B4 --out DIR

Run from the repository root: ``python models/prototypes/make_diagnosed.py`` (about a minute).
"""

from pathlib import Path

import numpy as np

from avc.gap.attribution import fit_candidate
from avc.gap.diagnose import diagnose_all
from avc.gap.manifest import load_manifest
from avc.gap.predict import Predictor
from avc.io.files import atomic_write

HERE = Path(__file__).resolve().parent
PLATE = HERE.parent / "thesis_plate.toml"
MANIFEST = HERE / "thesis_prototypes.toml"
COARSE = [("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2), ("beam.element", "B4")]
CANDIDATES = ("clamp_compliance", "rayleigh_damping")


def _fmt(x):
    return f"{x:.6g}"


def main():
    manifest = load_manifest(MANIFEST)
    diagnoses = diagnose_all(PLATE, manifest, overrides=COARSE, candidates=list(CANDIDATES), max_effects=2,
                             progress=None)
    base = Predictor(PLATE, COARSE, modes=(("bending", 3),))
    lines = ["# The prototypes as the diagnosis sees them: fitted clamp and Rayleigh damping (written by",
             "# models/prototypes/make_diagnosed.py from thesis_prototypes.toml; do not edit by hand).",
             "", "[diagnosis]",
             'command = "python models/prototypes/make_diagnosed.py"',
             'model = "../thesis_plate.toml"', 'manifest = "thesis_prototypes.toml"',
             'mesh = "' + " ".join(f"--set {k}={v}" for k, v in COARSE).replace('"', "'") + '"',
             f'candidates = [{", ".join(repr(c).replace(chr(39), chr(34)) for c in CANDIDATES)}]',
             'fit = "clamp_compliance + rayleigh_damping, all three modes of the table (Table 8 f, Table 9 zeta)"']
    for d in diagnoses:
        proto = manifest.prototype(d.prototype)
        table = proto.modal[0]
        meas = table.measured(use_zeta=True)
        top = d.modal["_top"]
        if top.candidate != ("clamp_compliance",):
            raise SystemExit(f"{d.prototype}: {top.candidate} ranks first, not the clamp")
        r = fit_candidate(base, CANDIDATES, meas, np.arange(len(meas.f_hz)), np.array([], int))
        pred = base.predict([(e, r.values[e.name]) for e in (base_effect(n) for n in CANDIDATES)])
        lines += ["", "[[prototype]]", f'name = "{d.prototype}"', f'table = "{table.name}"',
                  f'source = "{table.source}"',
                  f"ranked_first = \"{top.candidate[0]}\"",
                  f"clamp_alone_N_m3 = {_fmt(top.values['clamp_compliance']['stiffness'])}",
                  f"clamp_stiffness_N_m3 = {_fmt(r.values['clamp_compliance']['stiffness'])}",
                  f"rayleigh_alpha = {_fmt(r.values['rayleigh_damping']['alpha'])}",
                  f"rayleigh_beta = {_fmt(r.values['rayleigh_damping']['beta'])}",
                  f"measured_f_hz = [{', '.join(_fmt(x) for x in meas.f_hz)}]",
                  f"measured_zeta = [{', '.join(_fmt(x) for x in meas.zeta)}]",
                  f"fitted_f_hz = [{', '.join(_fmt(x) for x in pred.f_hz)}]",
                  f"fitted_zeta = [{', '.join(_fmt(x) for x in pred.zeta)}]",
                  f"bic = {_fmt(r.bic)}"]
    atomic_write(HERE / "diagnosed.toml", "\n".join(lines) + "\n")
    print((HERE / "diagnosed.toml").read_text())


def base_effect(name):
    from avc.gap.effects import REGISTRY
    return REGISTRY[name]


if __name__ == "__main__":
    main()
