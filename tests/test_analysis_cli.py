"""``avc margins`` and ``avc tune`` on a fit JSON and an FRF CSV; bad SYSTEM files."""

import json

import control
import numpy as np
import pytest

from avc.cli import main
from avc.io.frf import write_frf
from avc.io.tfjson import write_tf_json
from test_analysis_plants import rom

#: the settling band of these tests, 2000-10000 rad/s, as --band takes it (Hz)
BAND = f"{2000 / (2 * np.pi)!r},{10000 / (2 * np.pi)!r}"


@pytest.fixture(scope="module")
def files(reference, tmp_path_factory):
    d = tmp_path_factory.mktemp("control")
    G = rom(reference)
    write_tf_json(d / "rom.json", G)
    w = np.logspace(np.log10(2 * np.pi * 10), np.log10(2 * np.pi * 5000), 3000)
    write_frf(d / "rom.csv", control.FrequencyResponseData(G(1j * w), w))
    return d


def test_margins_json_and_plot(files, capsys, reference):
    """[rom.stability]: PM 37.2 deg (+-0.05) and Ms peak 6.15 dB (+-0.05) through the CLI."""
    png = files / "margins.png"
    assert main(["margins", str(files / "rom.json"), "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["margins"]["pm"] == pytest.approx(reference["rom"]["stability"]["phase_margin_deg"],
                                                 abs=0.05)
    assert out["margins"]["gm"] == "inf" and out["margins"]["stable"] is True
    assert out["sensitivity"]["Ms_dB"] == pytest.approx(6.15, abs=0.05)
    assert png.stat().st_size > 10_000


def test_margins_csv_text(files, capsys):
    """The FRF CSV (3000 points, 10 Hz-5 kHz) gives the same PM within 0.05 deg."""
    assert main(["margins", str(files / "rom.csv")]) == 0
    text = capsys.readouterr().out
    assert "STABLE" in text and "phase margin 37.2" in text and "nyquist" in text


def test_margins_with_controller(files, capsys):
    """Section 3.5: with 750 + 0.085 s the loop is stable and Ms is about 1 (within 1 %)."""
    assert main(["margins", str(files / "rom.json"), "--kp", "750", "--kd", "0.085",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["margins"]["stable"] and out["sensitivity"]["Ms"] == pytest.approx(1.0, rel=0.01)


def test_tune_json(files, capsys):
    assert main(["tune", str(files / "rom.json"), "--ms-max", "2", "--kd-max", "0.1",
                 "--band", BAND, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert all(c["ok"] for c in out["checks"]) and out["checks"][0]["Ms"] <= 2.002
    assert out["decay_rate"] > 19.9     # open-loop 2nd mode: zeta wn = 6.284e-3 * 3168.8 (Table 13)


def test_tune_gain_flips_the_polarity(files, capsys, reference, tmp_path):
    """A plant with a negative static gain (like the model's -0.073 V/V) tuned with --gain -1
    gives the gains of the positive plant (to 1e-6); without it the output warns."""
    write_tf_json(tmp_path / "neg.json", -rom(reference))
    args = ["--ms-max", "2", "--kd-max", "0.1", "--band", BAND, "--json"]
    assert main(["tune", str(files / "rom.json")] + args) == 0
    pos = json.loads(capsys.readouterr().out)
    assert main(["tune", str(tmp_path / "neg.json"), "--gain", "-1"] + args) == 0
    flipped = json.loads(capsys.readouterr().out)
    assert flipped["kd"] == pytest.approx(pos["kd"], rel=1e-6)
    main(["tune", str(tmp_path / "neg.json")] + args[:-1])
    assert "positive feedback at low frequency" in capsys.readouterr().out


def test_tune_takes_hz_and_the_old_rad_s_spellings_with_a_warning(files, capsys):
    """--band FMIN,FMAX and --wc-max-hz (Hz) design what the deprecated --band-min/--band-max/--wc-max
    (rad/s) design (the same numbers to 1e-9: the values differ by a rounding); only the old spelling
    warns, naming the new one; --help states the units and the defaults."""
    common = ["tune", str(files / "rom.json"), "--ms-max", "2", "--kd-max", "0.1", "--json"]
    assert main(common + ["--band", BAND, "--wc-max-hz", f"{1e4 / (2 * np.pi)!r}"]) == 0
    out = capsys.readouterr()
    new = json.loads(out.out)
    assert "deprecated" not in out.err
    assert main(common + ["--band-min", "2000", "--band-max", "10000", "--wc-max", "1e4"]) == 0
    out = capsys.readouterr()
    old = json.loads(out.out)
    for option, instead in (("--band-min", "--band FMIN,FMAX (Hz)"), ("--band-max", "--band FMIN,FMAX (Hz)"),
                            ("--wc-max", "--wc-max-hz (Hz)")):
        assert f"warning: {option} is deprecated" in out.err and f"use {instead}" in out.err
    assert new["band_rad_s"] == pytest.approx([2000, 10000], rel=1e-12)
    assert old["band_rad_s"] == pytest.approx(new["band_rad_s"], rel=1e-12)
    for key in ("kp", "kd", "decay_rate", "band_peak"):
        assert old[key] == pytest.approx(new[key], rel=1e-9)
    assert "|L| < 1 above 10000 rad/s (plant 0)" in new["active"] and old["active"] == new["active"]
    # --set takes the option's current name and unit
    assert main(common + ["--set", f"band={BAND}", "--set", f"wc_max_hz={1e4 / (2 * np.pi)!r}"]) == 0
    assert json.loads(capsys.readouterr().out)["kd"] == new["kd"]
    with pytest.raises(SystemExit):
        main(["tune", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--band FMIN,FMAX frequency band of the modes" in text and "(Hz; default: 0.8 x mode 2" in text
    assert "--wc-max-hz F gain crossover limit (Hz; default: none)" in text
    assert "--band-min" not in text and "--wc-max " not in text


@pytest.mark.parametrize("args, expect", [
    (["--band", "2000"], "--band: expected FMIN,FMAX (two frequencies in Hz)"),
    (["--band", "1500,300"], "expected 1e-06 <= FMIN < FMAX <= 1e+12 (Hz)"),
    (["--band-min", "2000"], "give both --band-min and --band-max"),
    (["--band", "300,1500", "--band-min", "2000", "--band-max", "10000"], "give the band once"),
    (["--band-min", "9000", "--band-max", "2000"], "expected --band-min below --band-max"),
    (["--wc-max-hz", "-5"], "--wc-max-hz: expected a frequency (Hz)"),
])
def test_bad_settling_options_name_the_option(files, capsys, args, expect):
    try:
        code = main(["tune", str(files / "rom.json"), *args])
    except SystemExit as exc:                 # argparse's own refusal of the value
        code = exc.code
    assert code == 2
    assert expect in capsys.readouterr().err


def test_tune_csv(files, capsys):
    """An FRF CSV is tuned directly (band-peak objective, Nyquist stability on the data), with the
    settling tuning's default weight |W T| < 1 in force."""
    assert main(["tune", str(files / "rom.csv"), "--kd-max", "0.1", "--band", BAND, "--tau-min", "1e-5",
                 "--tau-max", "1e-3",
                 "--delay", "2e-5"]) == 0
    text = capsys.readouterr().out
    assert "Nyquist, open loop assumed stable" in text and "|W T| < 1 (plant 0)" in text


@pytest.mark.parametrize("name, band", [("rom.json", ["--band", BAND]), ("rom.csv", ["--band", BAND]),
                                        ("rom.csv", [])])
def test_the_settling_tuning_has_the_apis_defaults(files, capsys, name, band):
    """`avc tune SYSTEM` in the settling tuning is api.tune_settling with its defaults (SETTLING_TUNING:
    the tuned filter, the 20 us delay, the weight), on a fit JSON and on frequency data; with no band
    both take modes 2-3 (0.8 x mode 2 to 1.2 x mode 3; for data, its peaks)."""
    from avc import api
    from avc.commands.control import load_system
    plant = load_system(str(files / name))
    assert main(["tune", str(files / name), *band, "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    ref = api.tune_settling(plant, **({"band": (2000.0, 10000.0)} if band else {}))
    assert got["kp"] == pytest.approx(ref.controller.kp, rel=1e-9, abs=1e-12)
    assert got["kd"] == pytest.approx(ref.controller.kd, rel=1e-9)
    assert got["tau"] == pytest.approx(ref.controller.tau, rel=1e-9) and got["delay"] == 20e-6
    assert got["band_rad_s"] == pytest.approx(list(ref.band), rel=1e-12)
    if not band:                                     # the ROM's modes 2 and 3 (Table 13), from the data's peaks
        w = 2 * np.pi * np.array([504.3, 1280.8])
        assert got["band_rad_s"] == pytest.approx([0.8 * w[0], 1.2 * w[1]], rel=0.02)


@pytest.mark.parametrize("cmd, name, expect", [("margins", "plate.toml", "materials: needs at least 1 entry"),
                                               ("tune", "plate.toml", "materials: needs at least 1 entry"),
                                               ("margins", "rom.txt", "unknown SYSTEM"),
                                               ("tune", "rom.csv", "time simulation")])
def test_bad_system_files(files, capsys, cmd, name, expect):
    (files / "plate.toml").write_text("[x]\n")
    (files / "rom.txt").write_text("1\n")
    extra = ["--v-max", "1"] if name == "rom.csv" else []
    assert main([cmd, str(files / name), *extra]) == 2
    err = capsys.readouterr().err
    assert expect in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_margins_of_a_model_file(capsys):
    """A model file as SYSTEM: the modal state space of its actuator -> sensor plant (coarse plate, 40 modes).
    Unlike the 8-pole ROM, the full model has modes above the ROM's band: a finite gain margin."""
    import json
    argv = ["margins", "models/thesis_plate.toml", "--gain", "-1", "--modes", "40", "--json",
            "--set", "beam.breaks_mm=[0, 8, 28, 48, 68, 88, 108]", "--set", "section.nx=3"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    m = out["margins"]
    assert m["stable"] and len(m["pm_frequencies"]) >= 4
    assert 1 < min(m["gain_margins"]) < 100
