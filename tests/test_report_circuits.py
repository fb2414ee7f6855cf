"""The report's circuit section from the pipeline's netlists step: standard values with their
errors, the schematic figures, and words instead of blanks for absent stages."""

import re

import pytest

from avc import pipeline
from avc.report.document import Report
from avc.report.run import _netlists
from avc.tuning import PDController
from test_analysis_plants import rom


@pytest.mark.parametrize("controller, words", [
    (PDController(0.0, 1.25e-4, 3.36e-5), "no proportional stage (K_P = 0)"),
    (PDController(-1.0, 6.3e-4, 3e-4), "inverted by U1b"),
    (PDController(3.0, 0.0), "no derivative stage (K_D = 0)"),
])
def test_netlists_section(reference, tmp_path, controller, words):
    """Tuned-like PDs on the thesis ROM: the section names every stage or says it is absent (no
    "R_p = - ohm"), lists every part of the PD and of the RLC plant with its E24/E12 value and
    error, the per-mode shifts, and shows both schematics, which the step wrote."""
    ctx = pipeline._Context(tmp_path, dict(pipeline.OPTIONS), progress=False)
    ctx.values.update(plant=rom(reference), tuned=controller)
    summary = pipeline._netlists(ctx)
    ctx.wait_figures()
    rep = Report("t")
    _netlists(rep, summary, ctx)
    text = rep.markdown()
    assert words in text and not re.search(r"= -? *(ohm|F)\b|= - ", text)
    for part in summary["standard"]["pd"]["parts"] + summary["standard"]["rlc"]["parts"]:
        assert f"| {part['part']} |" in text
    assert "| mode | zeta | w_n error |" in text
    for f in ("pd_schematic.png", "rlc_schematic.png", "pd.bom.csv", "rlc.bom.csv"):
        assert (tmp_path / f).stat().st_size > 100
    assert "pd_schematic.png" in text and "rlc_schematic.png" in text
    assert "(E24)" in (tmp_path / "pd.bom.csv").read_text()


@pytest.mark.parametrize("controller", [
    PDController(0.0, 9.931699714285485e-05, 3.3336072729182425e-05, 2e-5),     # a D law of avc run
    PDController(-1.398, 5.283e-4, 1.88e-4, 2e-5),
])
def test_designed_controller_circuit_in_ngspice(controller):
    """A designed controller's op-amp circuit (api.controller_circuit): the D law is a differentiator
    with its filter and nothing else (2 op-amps: the feedthrough the differentiator form cancels is
    rounding, not a third stage with a 1e12 ohm input), every part in the preferred ranges, and ngspice
    (TL07x model) agrees with python-control's C(jw) within 1 % over 45-2000 Hz (the op-amp model's
    finite bandwidth is the difference)."""
    from avc import api
    cc = api.controller_circuit("C", controller)
    if controller.kp == 0:
        assert cc.netlist.opamp_count() == 2
    assert cc.realisation.out_of_range() == []
    assert api.spice_check_controller(cc)["ac_peak_relative_error"] < 0.01
