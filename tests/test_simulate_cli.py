"""``avc simulate``: CSV layout, the modal path, unstable loops reported (exit 3), bad input (exit 2)."""

import json

import numpy as np

from avc.cli import main

COARSE = ["--set", "beam.breaks_mm=[0, 8, 28, 48, 68, 88, 108]", "--set", "section.nx=3"]


def test_simulate_writes_the_csv(tmp_path, capsys):
    out = tmp_path / "sim.csv"
    assert main(["simulate", "models/thesis_plate.toml", *COARSE, "--kp", "0.2", "--kd", "5e-5",
                 "--duration", "0.02", "--method", "modal", "-o", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["steps"] == 1000 and summary["peak_actuator_V"] <= 12.0
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert out.read_text().splitlines()[0] == "time_s,sensor_V,tip_m,actuator_V"
    assert data.shape == (1001, 4) and np.isclose(data[1, 0], 20e-6) and data[0, 3] == 8.0


def test_polarity_option_flips_the_sensor(capsys):
    # --polarity positive reads the sensor with the sign of a positive static gain (-1 on this model, whose raw
    # actuator-to-sensor gain is negative); the tip is not flipped
    runs = []
    for polarity in ("raw", "positive"):
        assert main(["simulate", "models/thesis_plate.toml", *COARSE, "--controller", "none", "--duration", "0.002",
                     "--method", "modal", "--polarity", polarity, "--json"]) == 0
        runs.append(json.loads(capsys.readouterr().out))
    assert [r["sensor_sign"] for r in runs] == [1.0, -1.0] and runs[1]["polarity"] == "positive"


def test_unstable_thesis_gains_are_a_numerical_error(capsys):
    """Eq. 3.18's designed PD makes this model's sampled loop unstable at 20 us: exit 3, no numbers."""
    assert main(["simulate", "models/thesis_plate.toml", *COARSE, "--kp", "29.22", "--kd", "1.25e-3",
                 "--duration", "0.01", "--method", "modal"]) == 3
    assert "unstable" in capsys.readouterr().err


def test_bad_duration(capsys):
    assert main(["simulate", "models/thesis_plate.toml", "--duration", "0"]) == 2
