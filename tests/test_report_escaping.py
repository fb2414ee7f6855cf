"""Issue 18: user text reaching the run's report (a model's name, file and overrides, electrode and
plant names, step messages) is literal text in report.md and report.html: no markup, link, HTML or
table cell it could open."""

from types import SimpleNamespace

from avc.pipeline import StepRecord
from avc.report.document import Report
from avc.report.run import _build, _frf, _plant_table, build_report

HOSTILE = "x*y*_z_ `a|b` <b>bold</b> [l](javascript:alert(1)) | cell"


PNG = bytes.fromhex("89504e470d0a1a0a0000000d4948445200000001000000010806000000"
                    "1f15c4890000000d49444154789c6360000002000100e221bc330000000049454e44ae426082")


def _literal(html):
    """Nothing of HOSTILE became markup: no bold, emphasis, link or raw HTML element from it."""
    return ("<b>bold</b>" not in html and 'href="javascript' not in html and "<em>y</em>" not in html
            and "<em>z</em>" not in html)


def _html(fn, folder, *args):
    (folder / "frf.png").write_bytes(PNG)
    rep = Report("t")
    fn(rep, *args)
    return rep.html(folder)


def test_model_names_and_overrides_are_literal(tmp_path):
    s = {"model": HOSTILE, "file": HOSTILE + ".toml", "overrides": [[HOSTILE, "[1, 2]"]], "nodes": 3, "dofs": 9}
    html = _html(_build, tmp_path, s, None)
    assert _literal(html) and "&lt;b&gt;bold&lt;/b&gt;" in html


def test_electrode_and_plant_names_are_literal(tmp_path):
    s = {"input": HOSTILE, "output": "sensor|2", "points": 10, "f_min_hz": 1.0, "f_max_hz": 2.0,
         "rayleigh": [1.0, 2.0], "method": "fast", "static_gain": -0.07, "response_at_f_min": -0.07,
         "peak": {"f_hz": 1.5, "magnitude": 1.0}}
    assert _literal(_html(_frf, tmp_path, s, None))
    check = {"name": HOSTILE, "Ms": 1.5, "w_ms": 600.0, "target_zeta": [0.01], "stable_continuous": True,
             "radius": 0.9, "analog_abscissa": None, "stable_analog": True, "peak_actuator": 9.0}
    rep = Report("t")
    _plant_table(rep, [check])
    md = rep.markdown()
    row = next(line for line in md.splitlines() if line.startswith("| x"))
    assert row.count(" | ") == 8          # the name's pipes do not open cells: 9 columns
    html = rep.html(tmp_path)
    assert _literal(html) and "| cell" in html


def test_failure_messages_are_literal(tmp_path):
    """A failed step's message (it quotes the user's file) stays literal in the step table and in the
    step's section."""
    rec = StepRecord("build", "FEM build", ())
    rec.status, rec.message = "failed", f"InvalidRequestError: {HOSTILE}"
    ctx = SimpleNamespace(values={}, files=[], opt={"fmin_hz": 45.0, "fmax_hz": 2000.0, "dt_s": 2e-5}, dir=tmp_path)
    rep = build_report(ctx, [rec])
    html = rep.html(tmp_path)
    assert _literal(html) and html.count("InvalidRequestError") == 2
