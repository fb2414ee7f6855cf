"""``avc tune --controller``: the damping design from the command line, with the defaults of the API
and ``avc run`` (avc.tuning.defaults.DESIGN), and its bad input."""

import json

import pytest

from avc.cli import main
from avc.io.tfjson import write_tf_json
from test_analysis_plants import rom


@pytest.fixture()
def rom_json(reference, tmp_path):
    path = tmp_path / "rom.json"
    write_tf_json(path, rom(reference))
    return path


def test_design_from_the_command_line_is_the_api_design(rom_json, reference, capsys):
    """`avc tune ROM --controller pd --json` designs what api.design designs from the same plant and
    the same defaults (the same controller to 1e-9: the design is deterministic)."""
    from avc import api
    assert main(["tune", str(rom_json), "--controller", "pd", "--target-modes", "2,3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["family"] == "PD" and out["settings"]["target_modes"] == [2, 3]
    r = api.design(rom(reference), names=["rom.json"], controller="pd")
    assert out["controller"]["kp"] == pytest.approx(r.controller.kp, rel=1e-9)
    assert out["controller"]["kd"] == pytest.approx(r.controller.kd, rel=1e-9)
    assert all(c["ok"] for c in out["checks"]) and out["worst_ms"] <= 2.0 * 1.001


def test_text_output_names_the_modes(rom_json, capsys):
    assert main(["tune", str(rom_json), "--controller", "d", "--kd-max", "0.01"]) == 0
    text = capsys.readouterr().out
    assert "Kp = 0" in text and "mode (Hz)" in text and "stable: continuous True" in text


@pytest.mark.parametrize("args, expect", [
    (["--controller", "pd", "--target-modes", "9"], "target modes [9]"),
    (["--controller", "pd", "--target-modes", "x"], "--target-modes"),
    (["--controller", "pd", "--v-max", "1"], "--v-max"),
    (["--controller", "ppf", "--kp-min", "0"], "gain bounds"),
    (["--band", "1,2", "--objective", "damping"], "belong to the design"),
    (["--controller", "pd", "--ms-max", "0.9"], "expected an Ms limit from 1 to 100"),
])
def test_bad_design_requests_exit_2_with_one_line(rom_json, capsys, args, expect):
    try:
        code = main(["tune", str(rom_json), *args])
    except SystemExit as exc:                 # argparse's own refusal of the value
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert expect in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_frequency_data_cannot_be_designed_for_damping(reference, tmp_path, capsys):
    import control
    import numpy as np
    from avc.io.frf import write_frf
    w = 2 * np.pi * np.geomspace(45, 2000, 200)
    write_frf(tmp_path / "g.csv", control.frequency_response(rom(reference), w))
    assert main(["tune", str(tmp_path / "g.csv"), "--controller", "pd"]) == 2
    assert "needs a rational plant" in capsys.readouterr().err


def test_the_loop_polarity_is_the_design_default(reference, tmp_path, capsys):
    """Issue 18: `avc tune fit.json --gain -1` and `avc tune fit.json` on a ROM of negative static gain
    (the model's raw sensor sign) design the same controller (the loop polarity of
    avc.tuning.defaults.DESIGN), the one api.tune designs from the positive ROM (1e-9: deterministic)."""
    from avc import api
    write_tf_json(tmp_path / "neg.json", -rom(reference))
    quick = ["--starts", "2", "--scan", "32", "--json"]
    assert main(["tune", str(tmp_path / "neg.json"), "--gain", "-1", *quick]) == 0
    flipped = json.loads(capsys.readouterr().out)["controller"]
    assert main(["tune", str(tmp_path / "neg.json"), *quick]) == 0
    raw = json.loads(capsys.readouterr().out)["controller"]
    r = api.tune(rom(reference), starts=2, scan=32)
    for key in ("kp", "kd", "tau"):
        assert flipped[key] == pytest.approx(raw[key], rel=1e-9) and raw[key] == pytest.approx(
            getattr(r.controller, key), rel=1e-9), key


def test_no_prototypes_designs_for_the_full_model_alone(rom_json, capsys):
    """`avc tune MODEL --no-prototypes` is avc run's run.prototypes=0: the full model alone (by default
    the thesis plate's design adds its three diagnosed prototypes); refused for a fit JSON."""
    from avc.cli import build_parser
    from avc.commands.control import _model_design_plants
    coarse = ["--set", "beam.breaks_mm=[0, 8, 38, 68, 108]", "--set", "section.nx=2"]
    args = build_parser().parse_args(["tune", "models/thesis_plate.toml", *coarse])
    assert _model_design_plants(args).names == ["full model", "prot1", "prot2", "prot3"]
    args = build_parser().parse_args(["tune", "models/thesis_plate.toml", *coarse, "--no-prototypes"])
    assert _model_design_plants(args).names == ["full model"]
    assert main(["tune", str(rom_json), "--no-prototypes"]) == 2
    assert "--no-prototypes" in capsys.readouterr().err


def test_the_h2_design_and_the_tradeoff_curve_of_avc_run_from_avc_tune(rom_json, reference, capsys):
    """`avc tune --controller h2` is api.h2_design and `avc tune --tradeoff N` is api.pd_tradeoff (the
    curve avc run draws), with the same limits; the trade-off is the PD's."""
    from avc import api
    assert main(["tune", str(rom_json), "--controller", "h2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ref = api.h2_design(api.DesignPlants([rom(reference)], ["rom.json"]))
    assert out["family"] == "H2 (LQG)" and out["worst_zeta"] == pytest.approx(ref.worst_zeta, rel=1e-9)
    assert out["worst_ms"] <= 2.0 * 1.001
    assert main(["tune", str(rom_json), "--tradeoff", "2", "--json"]) == 0
    curves = json.loads(capsys.readouterr().out)
    ref = api.pd_tradeoff(api.DesignPlants([rom(reference)], ["rom.json"]), 2)
    assert set(curves) == {"all limits", "Ms and stability only"}
    for name, c in ref.items():
        got = curves[name]["points"]
        assert [p["ms_limit"] for p in got] == [m for m, *_ in c.points()] and len(got) >= 2
        assert [p["worst_zeta"] for p in got] == pytest.approx([z for _, _, z, _ in c.points()], rel=1e-9)
        assert all(p["ms"] <= p["ms_limit"] * 1.001 for p in got)
    assert main(["tune", str(rom_json), "--tradeoff", "2"]) == 0
    assert "Ms and stability only:" in capsys.readouterr().out
    assert main(["tune", str(rom_json), "--tradeoff", "2", "--controller", "ppf"]) == 2
    assert "the trade-off curve is the PD's" in capsys.readouterr().err


def test_a_tradeoff_of_too_many_limits_is_refused_before_any_work(rom_json, capsys):
    assert main(["tune", str(rom_json), "--tradeoff", "100000"]) == 2
    assert "a trade-off takes 1 to 50 Ms limits" in capsys.readouterr().err
