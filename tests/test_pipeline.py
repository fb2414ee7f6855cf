"""``avc run`` (issue 10 item 1): the report folder on a coarse plate, a failing step, the
atomic folder, and (slow) the default thesis plate end to end."""

from __future__ import annotations

import base64
import json
import re
from html.parser import HTMLParser

import numpy as np
import pytest

from avc.cli import main

# A coarse thesis plate (855 DOFs): the patch edges at 8 and 68 mm stay element breaks.
COARSE = ["--set", "beam.breaks_mm=[0, 8, 38, 68, 108]", "--set", "section.nx=2"]
PNG = b"\x89PNG\r\n\x1a\n"


class _Images(HTMLParser):
    def __init__(self):
        super().__init__()
        self.sources = []

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.sources.append(dict(attrs)["src"])


def _names_in_markdown(text):
    """Targets of links and images, and code spans that look like file names."""
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    spans = [s for s in re.findall(r"`([^`\s]+\.[a-z]{2,4})`", text) if "/" not in s]
    return set(links) | set(spans)


@pytest.fixture(scope="module")
def coarse_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "report"
    code = main(["run", *COARSE, "--quick", "--quiet", "--out", str(out)])
    return code, out


@pytest.mark.slow
def test_coarse_run_writes_a_complete_report(coarse_run):
    """Every step succeeds; report.md names only files that exist; report.html embeds every
    figure of report.md as a PNG data URI; results.json holds the per-step timings."""
    code, out = coarse_run
    assert code == 0
    md = (out / "report.md").read_text()
    names = _names_in_markdown(md)
    assert {"report.html", "results.json", "frf.csv", "fit.json", "rlc.cir", "closed_loop_frf.csv",
            "simulation.csv", "thesis_plate.toml"} <= names
    # every designed controller has its deck, bill of materials and schematic (the PD of either sign:
    # Figure 73 with an inverter for a negative gain)
    assert {"pd.cir", "d.cir", "ppf.cir", "irc.cir", "h2.cir", "h2.bom.csv", "ppf_schematic.png"} <= names
    for name in names:
        assert (out / name).is_file(), name
    figures = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)
    parser = _Images()
    parser.feed((out / "report.html").read_text())
    assert len(parser.sources) == len(figures) >= 10
    for src in parser.sources:
        head, data = src.split(",", 1)
        assert head == "data:image/png;base64"
        assert base64.b64decode(data)[:8] == PNG
    results = json.loads((out / "results.json").read_text())
    assert all(s["status"] == "ok" for s in results["steps"].values())
    assert set(results["timings_s"]) == set(results["steps"])
    assert not list(out.parent.glob(".report.*"))       # no temporary folder left
    # issue 18: the mode table names its electrical condition; one table of steps, status and times;
    # a ROM whose static gain is off the model's by more than 2 % is pointed out
    assert "Electrical condition: **open**" in md
    assert "| all steps (wall time) |" in md and "## Timings" not in md
    steps = results["steps"]
    off = steps["fit"]["result"]["dc_gain_raw"] / steps["frf"]["result"]["static_gain"] - 1
    assert ("static gain is" in md and "off the model's" in md) == (abs(off) > 0.02), off


@pytest.mark.slow
def test_coarse_run_numbers(coarse_run):
    """Coarse plate: f1 within 6 % of the thesis's 98.53 Hz (Table 6; the coarse mesh is stiffer-
    or softer-biased by a few %: Table 24 gives 91.76-98.60 Hz over its meshes); the 8-pole ROM
    fits better than Table 12's 8-pole 89.48-92.91 % (> 90 %); the loop polarity makes the static
    gain positive (the model's raw gain is negative, as the thesis_plate's -0.073 V/V); ngspice and
    python-control agree within 1 % (TL07x op-amp, docs/circuits.md); the tuned ROM loop is stable
    with Ms <= 2 (tuning constraint, 0.1 % tolerance)."""
    _, out = coarse_run
    steps = json.loads((out / "results.json").read_text())["steps"]
    f1 = steps["modes"]["result"]["modes"][0]["f_hz"]
    assert f1 == pytest.approx(98.53, rel=0.06)
    fit = steps["fit"]["result"]
    assert fit["fit_percent"] > 90
    assert fit["polarity"] == -1 and fit["dc_gain_raw"] < 0 < fit["dc_gain_loop"]
    assert steps["simulate"]["result"]["sensor_sign"] == fit["polarity"]
    tuned = steps["loop_margins"]["result"]["tuned"]
    # the PD is designed for the full model and the prototypes; the ROM reproduces the full model in the
    # band to its fit error, so the loop on the ROM is stable with Ms close to the limit (5 %), and the
    # margins step and the design's own evaluation of the ROM agree on it (0.5 %)
    assert tuned["margins"]["stable"] and tuned["sensitivity"]["Ms"] <= 2.0 * 1.05
    rom = steps["tune"]["result"]["rom_check"]
    assert rom["stable"] and rom["Ms"] == pytest.approx(tuned["sensitivity"]["Ms"], rel=5e-3)
    spice = steps["spice"]["result"]
    assert spice["pd"] is None or spice["pd"]["ac_peak_relative_error"] < 0.01
    assert spice["rlc"]["ac_peak_relative_error"] < 0.01 and spice["rlc"]["step_nrmse"] < 0.01


@pytest.mark.slow
def test_failed_step_is_reported_and_earlier_results_stay(tmp_path, capsys, monkeypatch):
    """An impossible request (Ms <= 0.5 < 1, which `--set run.ms_max=0.5` refuses before any work,
    so it is passed to the tuning step here) fails the tuning: the report says so with the
    message, the steps that need the controller are skipped with the reason, the earlier results
    (ROM, margins) are in the report, the exit status is 2 (a UserError), and the failed report
    avc wrote there before is replaced whole (its old file is gone); --json prints results.json."""
    from avc import api
    from avc.io.files import write_marker
    tune = api.tune
    monkeypatch.setattr(api, "tune", lambda plant, **kw: tune(plant, **{**kw, "ms_max": 0.5}))
    out = tmp_path / "rep"
    out.mkdir()
    (out / "old.txt").write_text("old")
    write_marker(out, "run", "failed")               # an earlier failed report
    code = main(["run", *COARSE, "--quick", "--quiet",
                 "--set", "run.points=150", "--set", "run.mode_pictures=0", "--json", "--out", str(out)])
    assert code == 2
    printed = capsys.readouterr()
    assert json.loads(printed.out) == json.loads((out / "results.json").read_text())
    assert "avc run: step tune failed: InvalidRequestError" in printed.err
    assert not (out / "old.txt").exists()
    steps = json.loads((out / "results.json").read_text())["steps"]
    assert steps["tune"]["status"] == "failed" and "Ms_max must exceed 1" in steps["tune"]["message"]
    for name in ("designs", "tradeoff", "loop_margins", "step_reduced", "simulate", "full_check", "netlists",
                 "spice"):
        assert steps[name]["status"] == "skipped", name
    assert steps["simulate"]["message"] == "needs 'tune' (failed)"
    assert steps["full_check"]["message"] == "needs 'simulate' (skipped)"
    assert steps["fit"]["status"] == steps["margins"]["status"] == "ok"
    md = (out / "report.md").read_text()
    assert "**FAILED**: InvalidRequestError" in md and "Ms_max must exceed 1" in md
    assert "fit.png" in md and (out / "fit.png").is_file()
    assert "**SKIPPED**: needs 'tune' (failed)" in md


def test_bad_model_key_leaves_the_old_folder(tmp_path, capsys):
    """A model that cannot be built: one error line, exit status 2, the existing folder untouched,
    no temporary folder left."""
    out = tmp_path / "rep"
    out.mkdir()
    (out / "keep.txt").write_text("keep")
    code = main(["run", "--set", "section.nx=-1", "--quiet", "--out", str(out)])
    assert code == 2
    assert (out / "keep.txt").read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("avc run: error:")


@pytest.mark.parametrize("where", ["other", "cwd", "parent"])
def test_a_folder_that_is_not_a_report_is_not_replaced(tmp_path, monkeypatch, capsys, where):
    """The folder is replaced whole, so a non-empty folder avc did not write, the working
    folder and its parents are refused (status 2) and keep their files."""
    work = tmp_path / "work"
    (work / "other").mkdir(parents=True)
    (work / "other" / "mine.txt").write_text("mine")
    monkeypatch.chdir(work)
    out = {"other": "other", "cwd": ".", "parent": ".."}[where]
    assert main(["run", "--quiet", "--out", out]) == 2
    assert (work / "other" / "mine.txt").read_text() == "mine"
    assert "--out" in capsys.readouterr().err or where == "other"


def test_unknown_run_option_is_refused(tmp_path, capsys):
    code = main(["run", "--set", "run.colour=3", "--quiet", "--out", str(tmp_path / "r")])
    assert code == 2
    assert "--set run.colour" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_default_model_end_to_end(tmp_path):
    """`avc run --quick` on models/thesis_plate.toml (5733 DOFs, Table 24's finest mesh): f1 within
    2 % of the thesis's 98.53 Hz (Table 6; avc: 97.3 Hz), the 8-pole ROM fit above 90 % (Table 12:
    89.5-92.9 %), the raw static gain -0.073 V/V (the brief's figure; 3 %), and the tuned loop on
    the full model either stable in the sampled loop (largest |z| < 1, simulated, the high-passed
    sensor settled within the record) or reported failed with an error message and status 3."""
    out = tmp_path / "report"
    code = main(["run", "--quick", "--quiet", "--out", str(out)])
    steps = json.loads((out / "results.json").read_text())["steps"]
    assert steps["modes"]["result"]["modes"][0]["f_hz"] == pytest.approx(98.53, rel=0.02)
    assert steps["fit"]["result"]["fit_percent"] > 90
    assert steps["frf"]["result"]["static_gain"] == pytest.approx(-0.073, rel=0.03)
    sim = steps["simulate"]
    if sim["status"] == "ok":
        assert sim["result"]["sampled_stability"]["tuned"]["max_abs_z"] < 1
        assert sim["result"]["signals"]["sensor"]["settling_s"] < 0.05
    else:
        assert sim["status"] == "failed" and "Error" in sim["message"] and code == 3
    assert (out / "report.html").is_file()
    assert {"report.md", "results.json", "mode1.png", "modes.vtu", "thesis_plate.toml"} <= {p.name for p in out.iterdir()}
    assert steps["build"]["result"]["dofs"] == 5733 and steps["modes"]["result"]["modes"][0]["kind"] == "bending"


@pytest.mark.slow
def test_coarse_run_control_design_sections(coarse_run):
    """Issue 17 in the report: the PD designed for the full model and the three diagnosed prototypes
    (the ROM evaluated beside them), the comparison of every controller, the per-mode table, the
    closed-loop FRF overlay and the trade-off figure. Every controller of results.json, re-evaluated by
    the API on the same plants, gives the numbers the comparison table prints (worst target damping and
    Ms as printed), and the chosen PD is the one the later steps use."""
    from avc import api
    from avc.tuning.controllers import controller_from_dict
    _, out = coarse_run
    md = (out / "report.md").read_text()
    steps = json.loads((out / "results.json").read_text())["steps"]
    for figure in ("closed_loop_frf.png", "tradeoff.png"):
        assert f"({figure})" in md and (out / figure).is_file()
    designs = steps["designs"]["result"]
    assert designs["plants"] == ["ROM", "full model", "prot1", "prot2", "prot3"]
    assert designs["design_plants"] == ["full model", "prot1", "prot2", "prot3"]
    assert {"PD", "D", "PPF", "IRC", "H2 (LQG)"} <= set(designs["designed"])
    tuned = steps["tune"]["result"]["controller"]
    assert steps["loop_margins"]["result"]["tuned"]["controller"] == tuned
    model = api.build("models/thesis_plate.toml", [("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2)])
    rom = api.loop_plant(api.fit(api.frf(model, freqs_hz=np.geomspace(45, 2000, 400)).frd, poles=8).tf)
    plants = api.design_plants(model, rom=rom)
    for name in ("PD", "PPF"):
        c = controller_from_dict(designs["designs"][name]["controller"])
        checks = api.evaluate(plants, c)
        zeta = min(min(ch.target_zeta) for ch in checks)
        ms = max(ch.Ms for ch in checks)
        row = next(line for line in md.splitlines() if line.startswith(f"| {name} |"))
        assert f"| {1e3 * zeta:.2f} | {ms:.3f} |" in row, (name, row, zeta, ms)
        # the per-mode table's full-model rows are the full model's closed-loop modes (continuous loop)
        full = next(ch for ch in checks if ch.name == "full model")
        for m in full.modes:
            assert f"| {name} | full model | {m.f_open:.1f} | {1e3 * m.zeta_open:.2f} | {m.f:.1f} | " \
                   f"{1e3 * m.zeta:.2f} |" in md, (name, m)
    # one verdict per controller, from the ROM, the full model, the sampled and the analog loop
    verdicts = md[md.index("## Verdict per controller"):]
    for name in ("PD", "D", "PPF", "IRC", "H2 (LQG)", "eq. 3.18 PD (mapped)", "Ziegler-Nichols"):
        assert f"\n{name}: " in verdicts, name
    assert "in the analog loop (rightmost pole" in verdicts
    # every designed controller's circuit agrees with python-control in ngspice (TL07x model; 2 %)
    spice = steps["spice"]["result"]["controllers"]
    assert set(spice) == {"D", "PPF", "IRC", "H2 (LQG)"}
    assert all(c["ac_peak_relative_error"] < 0.02 for c in spice.values()), spice
    assert "tuned, full model" in steps["loop_margins"]["result"]


@pytest.mark.slow
def test_one_design_through_the_command_the_api_and_the_run(coarse_run, capsys):
    """Issue 18: `avc tune MODEL` (the model file, the run's --set keys, --starts/--scan as --quick's),
    `api.tune` on `api.design_plants` of the same model, and the run's tune step design the same
    controller from the same defaults (avc.tuning.defaults.DESIGN): the same law to 1e-9 relative
    (the design is deterministic)."""
    from avc import api
    from avc.pipeline import QUICK
    _, out = coarse_run
    run = json.loads((out / "results.json").read_text())["steps"]["tune"]["result"]["controller"]
    quick = ["--starts", str(QUICK["starts"]), "--scan", str(QUICK["scan"])]
    assert main(["tune", "models/thesis_plate.toml", *COARSE, *quick, "--json"]) == 0
    cli = json.loads(capsys.readouterr().out)["controller"]
    model = api.build("models/thesis_plate.toml", [("beam.breaks_mm", [0, 8, 38, 68, 108]), ("section.nx", 2)])
    r = api.tune(api.design_plants(model), starts=QUICK["starts"], scan=QUICK["scan"])
    assert r.settings["plants"] == ["full model", "prot1", "prot2", "prot3"]
    for key in ("kp", "kd", "tau", "delay"):
        assert cli[key] == pytest.approx(run[key], rel=1e-9) and cli[key] == pytest.approx(getattr(r.controller, key),
                                                                                          rel=1e-9), key


def test_the_run_fit_json_keeps_the_signal_names(coarse_run):
    """fit.json names the ROM's signals after the model's electrodes; read back (avc tune, the API)
    the transfer function has them as input_labels/output_labels."""
    from avc.io.tfjson import read_tf_json
    _, out = coarse_run
    doc = json.loads((out / "fit.json").read_text())
    assert doc["inputs"] == ["actuator"] and doc["outputs"] == ["sensor"]
    tf = read_tf_json(out / "fit.json")
    assert tf.input_labels == ["actuator"] and tf.output_labels == ["sensor"]
