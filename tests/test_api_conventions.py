"""The python-control conventions of the API (issue 18): the named plant, named fit results with
scalar metrics, FRDs evaluated at other frequencies (a Bode overlay), progress bars."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest

from avc import api
from avc.errors import InvalidRequestError
from avc.identify import select_order, tfest
from avc.identify.synthetic import noisy_frd
from avc.progress import resolve
from avc.systems.frequency import ResponseData, interpolate

ROOT = Path(__file__).resolve().parent.parent
PLATE = ROOT / "models" / "thesis_plate.toml"
COARSE = [("beam.breaks_mm", [0, 8, 38, 68, 98, 108]), ("section.nx", 2)]


def modal_tf(f_hz, zeta, residue):
    """Sum of ``r wn^2 / (s^2 + 2 zeta wn s + wn^2)`` (the form of Table 13)."""
    g = 0
    for f, z, r in zip(f_hz, zeta, residue):
        wn = 2 * np.pi * f
        g = g + control.tf([r * wn ** 2], [1.0, 2 * z * wn, wn ** 2])
    return g


TRUTH = modal_tf([100.0, 700.0], [0.01, 0.02], [1.0, -0.5])


@pytest.fixture(scope="module")
def coarse():
    return api.build(PLATE, COARSE, progress=False)


# -- 1. api.plant -------------------------------------------------------------------------------------
def test_plant_is_a_named_statespace_equal_to_the_exact_frf(coarse):
    # Truth: the exact FRF (one sparse complex solve per frequency, no modal truncation) of the same
    # plant; the modal state space is exact at s = 0 (static correction: to 1e-9 against one static
    # solve) and within 3 % away from the antiresonances (docs/systems.md: 0.5 % median, dips shallower)
    G = api.plant(coarse, progress=False)
    assert isinstance(G, control.StateSpace)
    assert G.name == "thesis_plate" and G.input_labels == ["actuator"] and G.output_labels == ["sensor"]
    assert G.nstates == 2 * api.PLANT_MODES
    f = np.array([60.0, 300.0, 900.0, 2000.0])
    exact = api.frf(coarse, freqs_hz=f, method="exact", progress=False)
    np.testing.assert_allclose(G(2j * np.pi * f), exact.response, rtol=3e-2)
    assert float(np.real(control.dcgain(G))) == pytest.approx(exact.static_gain, rel=1e-9)


def test_plant_mimo_channels_match_the_siso_frfs(coarse):
    # Several outputs (a sensor voltage and a probe displacement): each channel is the SISO plant
    # of that output (same reduction: to 1e-9), and a probe's name gives its six outputs
    G = api.plant(coarse, output=["sensor", "tip_uz"], modes=20, progress=False)
    assert G.input_labels == ["actuator"] and G.output_labels == ["sensor", "tip_uz"]
    w = 2 * np.pi * np.array([80.0, 500.0])
    for k, name in enumerate(G.output_labels):
        siso = api.plant(coarse, output=name, modes=20, progress=False)
        np.testing.assert_allclose(G(1j * w)[k, 0], siso(1j * w), rtol=1e-9)
    probe = api.plant(coarse, output="tip", modes=4, progress=False)
    assert probe.output_labels == [f"tip_{q}{a}" for q in "uv" for a in "xyz"]
    two_in = api.plant(coarse, input=["actuator", "sensor"], output="tip_uz", modes=4, progress=False)
    assert two_in.input_labels == ["actuator", "sensor"]


@pytest.mark.parametrize("kw, named, listed", [
    ({"input": "actuatr"}, "'actuatr'", "actuator, sensor"),
    ({"output": "sensr"}, "'sensr'", "sensor, tip_ux"),
    ({"output": ["sensor", "sensor"]}, "'sensor' is named twice", ""),
    ({"modes": 0}, "modes must be a positive integer", ""),
    ({"reduction": "balanced"}, "'balanced'", "'modal' or 'krylov'"),
])
def test_plant_errors_name_the_bad_value_and_the_valid_ones(coarse, kw, named, listed):
    with pytest.raises(InvalidRequestError) as err:
        api.plant(coarse, progress=False, **kw)
    assert named in str(err.value) and listed in str(err.value)


# -- 2. fit results -------------------------------------------------------------------------------------
def test_fit_keeps_the_signal_names_and_gives_float_metrics():
    # Exact data of a two-mode modal sum: the fit's tf carries the FRD's names, and every metric of a
    # one-input fit is a Python float (the residues of the modal form to 1e-8, as test_identify)
    w = 2 * np.pi * np.geomspace(30.0, 3000.0, 400)
    frd = control.frd(TRUTH, w, inputs=["actuator"], outputs=["sensor"], name="plate")
    res = tfest(frd, 4)
    assert res.tf.input_labels == ["actuator"] and res.tf.output_labels == ["sensor"]
    assert res.tf.name == "plate$fit"
    for value in (res.fit_percent, res.mse, res.fpe, res.aic, res.bic, res.gain,
                  res.modes[0].residue, res.modes[1].zeta):
        assert type(value) is float
    assert [m.residue for m in res.modes] == pytest.approx([1.0, -0.5], rel=1e-8)
    assert res.zeros.shape == (2,) and res.modes[0].numerator.shape == (2,)
    doc = res.to_dict()                    # the JSON of avc fit: unchanged layout (scalars for one input)
    assert json.loads(json.dumps(doc)) == doc
    assert isinstance(doc["fit_percent"], float) and isinstance(doc["modes"][0]["residue"], float)
    assert len(doc["zeros"]) == 2 and len(doc["modes"][0]["numerator"]) == 2
    # an unnamed FRD (python-control's generic name sys[k]) gives python-control's generic names
    plain = tfest(control.frd(TRUTH, w), 4).tf
    assert re.fullmatch(r"sys\[\d+\]", plain.name) and plain.input_labels == ["u[0]"]


def test_select_order_rows_are_floats_and_mimo_keeps_arrays():
    # select_order's table rows hold floats for one input; two inputs keep per-input arrays
    frd = noisy_frd(TRUTH, 2 * np.pi * np.geomspace(30.0, 3000.0, 300), 0.01, seed=2)
    best, table = select_order(frd, (2, 4), criterion="bic", weight="inverse", progress=False)
    assert best.n_poles == 4
    assert all(type(row[k]) is float for row in table for k in ("fit_percent", "mse", "aic", "bic"))
    w = 2 * np.pi * np.geomspace(30.0, 3000.0, 300)
    g2 = modal_tf([100.0, 700.0], [0.01, 0.02], [0.3, 0.8])
    data = np.stack([control.frd(g, w).frdata[0, 0] for g in (TRUTH, g2)])[None]
    res = tfest(control.frd(data, w, inputs=["a", "b"], outputs=["y"]), 4)
    assert res.tf.input_labels == ["a", "b"] and res.fit_percent.shape == (2,)
    assert res.modes[0].residue == pytest.approx([1.0, 0.3], rel=1e-8)
    assert res.to_dict()["fit_percent"] == pytest.approx(list(res.fit_percent))


def test_fit_of_the_api_frf_carries_the_electrode_names(coarse):
    # api.frf's FRD is named after the model and its electrodes; api.fit's tf keeps those names
    response = api.frf(coarse, freqs_hz=np.geomspace(45, 2000, 300), progress=False)
    assert response.frd.name == "thesis_plate" and response.frd.input_labels == ["actuator"]
    rom = api.fit(response.frd, poles=8, progress=False)
    assert rom.tf.name == "thesis_plate$fit" and rom.tf.output_labels == ["sensor"]
    assert type(rom.fit_percent) is float and rom.fit_percent > 90


# -- 3. FRDs at other frequencies -------------------------------------------------------------------------
def test_interpolation_against_the_closed_form():
    # Truth: the transfer function itself at 1000 frequencies between 800 log-spaced data points
    # (3.4 points in the half-power band 2 zeta f of the 100 Hz mode, zeta = 1 %): within 5e-3
    # relative (cubic splines of log|H| and unwrapped phase; measured 3.4e-3, at that peak; 4.3e-2
    # from 400 points); at the data's own frequencies the data to 1e-12
    w = 2 * np.pi * np.geomspace(30.0, 3000.0, 800)
    frd = control.frd(TRUTH, w, inputs=["actuator"], outputs=["sensor"], name="plate")
    wq = np.geomspace(w[0], w[-1], 1000)
    at = interpolate(frd, wq)
    assert isinstance(at, control.FrequencyResponseData)
    assert at.name == "plate" and at.input_labels == ["actuator"] and at.output_labels == ["sensor"]
    truth = TRUTH(1j * wq)
    assert np.max(np.abs(at.frdata[0, 0] - truth) / np.abs(truth)) < 5e-3
    np.testing.assert_allclose(interpolate(frd, w).frdata, frd.frdata, rtol=1e-12)
    data = ResponseData(frd.frdata, w, ["actuator"], ["sensor"])
    assert isinstance(data.at(wq), ResponseData)
    np.testing.assert_allclose(data.at(wq).frdata, at.frdata, rtol=1e-15)


@pytest.mark.parametrize("omega, message", [
    ([100.0, 2 * np.pi * 3001.0], "outside the data's band"),
    ([2 * np.pi * 29.0], "outside the data's band"),
    ([0.0], "outside the data's band"),
    ([1000.0, 500.0], "must increase"),
    ([np.nan], "finite"),
])
def test_interpolation_refuses_extrapolation(omega, message):
    frd = control.frd(TRUTH, 2 * np.pi * np.geomspace(30.0, 3000.0, 50))
    with pytest.raises(InvalidRequestError, match=message):
        interpolate(frd, omega)


@pytest.mark.slow
def test_bode_overlay_of_the_docs_runs():
    # The Bode overlay block of docs/systems.md runs as printed (from the repository root) and
    # prints the ROM's names
    page = (ROOT / "docs" / "systems.md").read_text()
    script = re.search(r"a Bode overlay.*?```python\n(.*?)```", page, re.DOTALL).group(1)
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True,
                          timeout=600, env={**os.environ, "MPLBACKEND": "Agg"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.splitlines()[0] == "thesis_plate$fit ['actuator'] ['sensor']"


@pytest.mark.slow
def test_plate_plant_and_interpolation_accuracy_of_the_docs():
    # The figures of docs/systems.md on the thesis plate (Table 11 damping): truth is the FRF computed
    # directly at 4000 points (fast method, itself checked against exact solves); tolerances: the
    # printed values to their last digit. Interpolating 2000 points to those 4000: largest error
    # 1.4e-3 (< 2e-3), python-control's smooth FRD 5.0e-3 (> 4e-3). The 60-mode plant: median 0.5 %,
    # exact at s = 0, the three antiresonances at the FRF's grid points with dips 4 %, 34 % and 18 %
    # shallower (+-1 %); the 20-vector Krylov model within 1.1 %, its dips within 0.4 %. Exact at
    # s = 0: against one static solve, to 1e-9 (modal, the static correction) and 1e-7 (Krylov, the
    # static vector in its basis: 6e-9 measured).
    from scipy.signal import argrelmin
    model = api.build(PLATE, progress=False)
    coarse_grid = api.frf(model, progress=False)
    fine = api.frf(model, freqs_hz=np.geomspace(45, 2000, 4000), progress=False)
    w = 2 * np.pi * fine.f_hz
    err = np.max(np.abs(coarse_grid.at(w).frdata[0, 0] - fine.response) / np.abs(fine.response))
    smooth = control.frd(coarse_grid.frd.frdata, coarse_grid.frd.omega, smooth=True).eval(w)
    err_smooth = np.max(np.abs(smooth - fine.response) / np.abs(fine.response))
    assert err < 2e-3 < 4e-3 < err_smooth
    dips = argrelmin(np.abs(fine.response))[0]
    assert len(dips) == 3
    for reduction, modes, shallower, largest, dc in (("modal", 60, [0.04, 0.34, 0.18], None, 1e-9),
                                                     ("krylov", 20, [0.0, 0.0, 0.0], 1.1e-2, 1e-7)):
        G = api.plant(model, modes=modes, reduction=reduction, progress=False)
        h = G(1j * w)
        rel = np.abs(h - fine.response) / np.abs(fine.response)
        assert float(np.real(control.dcgain(G))) == pytest.approx(fine.static_gain, rel=dc)
        assert np.array_equal(argrelmin(np.abs(h))[0], dips)
        ratio = np.abs(h[dips]) / np.abs(fine.response[dips]) - 1
        if largest is None:
            assert np.median(rel) < 5.5e-3
            np.testing.assert_allclose(ratio, shallower, atol=0.01)
        else:
            assert rel.max() < largest and np.all(np.abs(ratio) < 4e-3)


# -- 4. progress ---------------------------------------------------------------------------------------------
def _fit_stderr(capsys, monkeypatch, progress, quiet):
    if quiet:
        monkeypatch.setenv("AVC_QUIET", "1")
    else:
        monkeypatch.delenv("AVC_QUIET", raising=False)
    frd = control.frd(TRUTH, 2 * np.pi * np.geomspace(30.0, 3000.0, 200))
    capsys.readouterr()
    api.fit(frd, poles=4, progress=progress)
    select_order(frd, (4,), progress=progress)
    return capsys.readouterr().err


def test_progress_on_stderr_and_silenced(capsys, monkeypatch):
    # progress=True shows the API's stage bar and select_order's bar on stderr; progress=False,
    # AVC_QUIET=1 (even with progress=True) and the default on a non-terminal stderr show nothing
    err = _fit_stderr(capsys, monkeypatch, True, False)
    assert "avc.fit" in err and "tfest, 4 poles" in err and "tfest orders" in err
    assert _fit_stderr(capsys, monkeypatch, False, False) == ""
    assert _fit_stderr(capsys, monkeypatch, True, True) == ""
    assert _fit_stderr(capsys, monkeypatch, None, False) == ""      # pytest's stderr is no terminal


def test_progress_default_follows_the_terminal(monkeypatch):
    class Terminal:
        def isatty(self):
            return True

        def write(self, text):
            pass

        def flush(self):
            pass
    monkeypatch.delenv("AVC_QUIET", raising=False)
    monkeypatch.setattr(sys, "stderr", Terminal())
    assert resolve(None) is True and resolve(False) is False
    monkeypatch.setenv("AVC_QUIET", "1")
    assert resolve(None) is False and resolve(True) is False
    monkeypatch.setenv("AVC_QUIET", "0")
    assert resolve(None) is True


def test_frf_progress_names_its_stages(coarse, capsys, monkeypatch):
    # api.frf's bar names the plant, the response (and its method and size) and the static gain;
    # the exact method adds a bar over the frequencies
    monkeypatch.delenv("AVC_QUIET", raising=False)
    capsys.readouterr()
    api.frf(coarse, freqs_hz=[100.0, 200.0], method="exact", progress=True)
    err = capsys.readouterr().err
    assert "avc.frf thesis_plate" in err and "exact response, 2 frequencies" in err
    assert "static gain" in err and "exact FRF" in err


def test_build_and_modes_count_elements_and_solves(capsys, monkeypatch):
    # api.build counts the section cells integrated and the beam elements assembled, api.modes the
    # shifted solves of its Lanczos iterations, below the stage bar; progress=False, AVC_QUIET=1 and
    # the same work called outside an API call (the library itself) show nothing
    from avc.cuf.structure import load_structure
    monkeypatch.delenv("AVC_QUIET", raising=False)
    capsys.readouterr()
    model = api.build(PLATE, COARSE, progress=True)
    api.modes(model, progress=True)
    err = capsys.readouterr().err
    cells = sum(len(s.cells) for s in model.structure.sections.values())
    total = cells + len(model.structure.beam.section)
    assert "FEM assembly: 100%" in err and f"{total}/{total}" in err and "sparse K and M" in err
    assert re.search(r"modal solve: [1-9]\d*solve", err) and "factorising" in err and "Lanczos, 10 modes" in err
    api.modes(api.build(PLATE, COARSE, progress=False), progress=False)
    load_structure(PLATE, COARSE).modal()
    assert capsys.readouterr().err == ""
    monkeypatch.setenv("AVC_QUIET", "1")
    api.modes(api.build(PLATE, COARSE, progress=True), progress=True)
    assert capsys.readouterr().err == ""


def test_a_counter_costs_an_addition_and_redraws_a_few_times_a_second(capsys, monkeypatch):
    # 200,000 counted items (far more than any assembly or modal solve counts) take well under a
    # second shown, and the bar is redrawn at most once per INTERVAL (+ its first and last draw)
    import time

    from avc.progress import INTERVAL, Counter, showing
    monkeypatch.delenv("AVC_QUIET", raising=False)
    capsys.readouterr()
    n = 200_000
    for shown in (False, True):
        with showing(shown):
            t0 = time.perf_counter()
            with Counter("items", total=n) as count:
                for _ in range(n):
                    count.add()
            seconds = time.perf_counter() - t0
        err = capsys.readouterr().err
        assert count.n == n and seconds < 1.0
        if shown:
            assert f"{n}/{n}" in err and err.count("\r") <= 2 * (seconds / INTERVAL + 3)
        else:
            assert err == ""


def test_quiet_silences_the_run_step_lines_and_progress_messages(tmp_path, capsys, monkeypatch):
    # AVC_QUIET=1 is the one switch: avc run's step lines (here of its build step alone) and the
    # message callbacks of avc diagnose (avc.progress.messages) are silent, as the bars are
    from avc import pipeline
    from avc.progress import messages
    monkeypatch.setattr(pipeline, "STEPS", pipeline.STEPS[:1])
    monkeypatch.setattr(pipeline, "_import_libraries", lambda ctx: None)
    monkeypatch.setattr(pipeline, "_write_outputs", lambda *args: None)
    said = []
    for quiet, out in (("0", "loud"), ("1", "quiet")):
        monkeypatch.setenv("AVC_QUIET", quiet)
        capsys.readouterr()
        pipeline.run_pipeline(PLATE, tmp_path / out, [("run.parallel", 0), *COARSE])
        messages(said.append)(f"message {quiet}")
        err = capsys.readouterr().err
        assert ("[avc run]  1/1 build: ok in" in err) == (quiet == "0")
    assert said == ["message 0"]


def test_a_model_without_an_actuator_sensor_pair_says_what_each_door_takes():
    # box_beam has no piezoelectric electrodes: the message tells avc run's user to give the
    # electrodes their roles (avc run has no channel options) and names the channel options elsewhere
    model = api.build(ROOT / "models" / "box_beam.toml", progress=False)
    with pytest.raises(InvalidRequestError) as info:
        api.frf(model, progress=False)
    text = str(info.value)
    assert "avc run needs them" in text and "--input and --output of avc frf, margins and tune" in text
