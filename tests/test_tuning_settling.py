"""Settling time of a named signal as a design limit and objective (avc.tuning.settling).

The settling times are checked against python-control's own simulation of the same sampled loop
(ZOH plant, Tustin controller, one sample of computation delay) and avc.analysis.settling_time;
the constraint's derivative against finite differences; the design's limit on the full model.
"""

import control
import numpy as np
import pytest

from avc.analysis import settling_time
from avc.errors import InvalidRequestError
from avc.tuning import settling
from avc.tuning.pd import PDController
from avc.tuning.design import DesignProblem, design
from avc.tuning.loops import Loops, ModalPlant, tustin

TS = 20e-6


def _plant():
    """Three modes (95, 520, 1400 Hz), the sensor with a feedthrough (a static correction), and a tip
    displacement (m) that sees the first mode most."""
    w = 2 * np.pi * np.array([95.0, 520.0, 1400.0])
    z = np.array([0.006, 0.008, 0.012])
    n = 2 * w.size
    A, B, C = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((2, n))
    for i in range(w.size):
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i], A[2 * i + 1, 2 * i + 1] = -w[i] ** 2, -2 * z[i] * w[i]
        B[2 * i + 1, 0] = 1.0
    C[0, ::2] = w ** 2 * np.array([0.01, 0.02, 0.01])
    C[1, ::2] = np.array([2e-6, -1e-7, 1e-8]) * w[0] ** 2
    return control.ss(A, B, C, [[0.02], [0.0]], inputs=["actuator"], outputs=["sensor", "tip_uz"])


def _pythoncontrol_records(plant, controller, d, steps):
    """The sampled loop built and simulated by python-control: ``w = d + r``, ``r(k) = -u(k - 1)``,
    ``u = K_d y``, the plant by ZOH with its feedthrough seeing the previous input."""
    Pd = control.c2d(control.ss(plant.A, plant.B, plant.C, np.zeros((2, 1))), TS, "zoh")
    held = control.ss([[0.0]], [[1.0]], np.asarray(plant.D), np.zeros((2, 1)), TS)      # D q, q(k+1) = w(k)
    delay = control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], TS)
    Ak, Bk, Ck, Dk = tustin(controller.realisation(), TS)
    Kd = control.ss(Ak, Bk, Ck, Dk, TS)
    sensor = control.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), [[1.0, 0.0]], TS)
    loop = control.feedback(Pd + held, delay * Kd * sensor, sign=-1)
    t = np.arange(steps + 1) * TS
    r = control.forced_response(loop, T=t, U=d * np.ones_like(t))
    return t, np.asarray(r.outputs), d * np.real(np.ravel(control.dcgain(loop)))


@pytest.fixture(scope="module")
def plant():
    return _plant()


def test_settling_matches_a_python_control_simulation_of_the_sampled_loop(plant):
    """Sensor and tip: settling time (within one sample), final value and peak deviation as python-control's
    simulation of the same loop gives them, read by avc.analysis.settling_time."""
    c = PDController(kp=0.3, kd=2e-4, tau=1e-4)
    lp = Loops(ModalPlant(plant, "toy"), 20e-6, 2, TS, None)
    M = lp.matrix(c.realisation(), "sampled")
    got = {s: settling.settling(lp, M, s, 8.0, band) for s, band in (("sensor", 0.07), ("tip_uz", 2e-7))}
    steps = int(1.25 * max(g.samples for g in got.values())) + 2000     # past the envelope bound
    t, y, finals = _pythoncontrol_records(plant, c, 8.0, steps)
    for row, s in enumerate(("sensor", "tip_uz")):
        g = got[s]
        assert finals[row] == pytest.approx(g.final, rel=1e-9)
        ref = settling_time(t, y[row], band=g.band, final=g.final)
        assert abs(ref - g.time) <= TS * 1.01, (s, ref, g.time)
        assert np.max(np.abs(y[row] - g.final)) == pytest.approx(g.peak, rel=1e-6)
    assert 0.01 < got["sensor"].time < got["tip_uz"].time        # the tip sees the slow first mode most


def test_power_and_sum_is_the_sum_it_names():
    rng = np.random.default_rng(3)
    P, Q = 0.3 * rng.standard_normal((5, 5)), rng.standard_normal((5, 5))
    for k in (0, 1, 2, 7, 16):
        Pk, G = settling.power_and_sum(P, Q, k)
        ref = sum((np.linalg.matrix_power(P, k - 1 - j) @ Q @ np.linalg.matrix_power(P, j) for j in range(k)),
                  np.zeros((5, 5)))
        assert np.allclose(Pk, np.linalg.matrix_power(P, k)) and np.allclose(G, ref)


@pytest.mark.parametrize("signal", ["sensor", "tip_uz", "actuator"])
def test_the_settling_limit_derivative_matches_finite_differences(plant, signal):
    prob = DesignProblem(plant, target_modes=(1, 2), settling_signal=signal, settling_max=0.02,
                         settling_band=0.05 if signal == "actuator" else None, starts=1, scan=0)
    fn = settling.constraint(prob.loops[0], prob._matrix(0, "sampled"), signal, 8.0, prob.settling_bands[0], 0.02)
    z0 = prob.family.z_of([0.4, 3e-4, 2e-4])
    v, J = fn(z0)
    assert v[0] > 0
    h = 1e-6
    num = [(fn(z0 + h * e)[0][0] - fn(z0 - h * e)[0][0]) / (2 * h) for e in np.eye(z0.size)]
    assert np.allclose(J[0], num, rtol=1e-4, atol=1e-6 * max(1.0, abs(v[0])))


def test_a_settling_limit_is_met_and_costs_damping(plant):
    """The damping design settles in t0; a limit of 0.6 t0 is met (on the verified loop), and the damping
    of the target modes is no better than without it."""
    free = design(plant, target_modes=(1, 2), starts=2, scan=64)
    t0 = free.worst_settling
    assert np.isfinite(t0) and free.checks[0].settling.signal == "sensor"
    limited = design(plant, target_modes=(1, 2), starts=2, scan=64, settling_max=0.6 * t0)
    assert limited.worst_settling <= 0.6 * t0 * 1.01 + TS
    assert limited.worst_zeta <= free.worst_zeta * 1.001
    assert limited.settings["settling_bands"] == [0.07]


@pytest.mark.slow
def test_the_settling_objective_beats_the_damping_design(plant):
    """The bisection ends with a verified design that settles faster than the damping design, bracketed
    within 6 % by a limit no design met (here the actuator's rails stop it)."""
    r = design(plant, target_modes=(1, 2), starts=2, scan=64, objective="settling", settling_signal="tip_uz")
    free = design(plant, target_modes=(1, 2), starts=2, scan=64, settling_signal="tip_uz")
    steps = r.settings["bisection"]
    assert r.objective == "settling" and r.value == r.worst_settling and all(ch.ok for ch in r.checks)
    assert r.value < 0.95 * free.worst_settling
    assert steps[0]["settling"] == pytest.approx(free.worst_settling, rel=0.05)
    failed = [s["limit"] for s in steps if not s["met"]]
    assert failed and max(failed) < r.value and max(failed) * 1.06 >= r.value


def test_bad_settling_requests_name_the_key(plant):
    with pytest.raises(InvalidRequestError, match="tip_uy.*sensor, command, actuator, tip_uz") as e:
        DesignProblem(plant, target_modes=(1, 2), settling_signal="tip_uy", settling_max=0.01)
    assert e.value.key == "settling_signal"
    with pytest.raises(InvalidRequestError, match="no default settling band") as e:
        DesignProblem(plant, target_modes=(1, 2), settling_signal="command", settling_max=0.01)
    assert e.value.key == "settling_band"
    for key, value in (("settling_max", -1.0), ("settling_band", 0.0), ("settling_max", float("nan"))):
        with pytest.raises(InvalidRequestError) as e:
            DesignProblem(plant, target_modes=(1, 2), **{key: value})
        assert e.value.key == key
    with pytest.raises(InvalidRequestError, match="sampled loop") as e:
        DesignProblem(plant, target_modes=(1, 2), settling_max=0.01, ts=None)
    with pytest.raises(InvalidRequestError, match="decay objective"):
        design(plant, target_modes=(1, 2), objective="settling", settling_signal="modal")


def test_an_unstable_trial_point_gives_a_finite_constraint(plant):
    prob = DesignProblem(plant, target_modes=(1, 2), settling_max=0.02, starts=1, scan=0)
    fn = settling.constraint(prob.loops[0], prob._matrix(0, "sampled"), "sensor", 8.0, 0.07, 0.02)
    v, J = fn(prob.family.z_of([900.0, 0.09, 1e-5]))
    assert np.isfinite(v[0]) and v[0] > 1 and np.all(np.isfinite(J))


@pytest.mark.slow
def test_the_full_models_sensor_settles_within_the_limit(models_dir):
    """The full model (40 modes, static correction): the damping design settles in 0.141 s within 70 mV;
    under a 0.08 s limit the designed PD settles within it, on the verified sampled loop."""
    from avc import api
    plants = api.design_plants(api.build(models_dir / "thesis_plate.toml"), use_prototypes=False, signals=("tip_uz",))
    assert plants.plants[0].output_labels == ["sensor", "tip_uz"]
    free = api.design(plants)
    r = api.design(plants, settling_max=0.08)
    assert free.worst_settling > 0.12
    assert free.worst_settling == pytest.approx(0.1406, abs=1e-4)          # docs/control.md's table
    assert r.worst_settling <= 0.08 * 1.01 + TS and all(ch.ok for ch in r.checks)
    tip = api.design(plants, settling_signal="tip_uz").checks[0].settling
    assert tip.signal == "tip_uz" and 1e-7 < tip.band < 1e-6 and tip.time > free.worst_settling
    assert tip.band == pytest.approx(0.207e-6, rel=5e-3) and tip.time == pytest.approx(0.790, abs=1e-3)


def test_avc_tune_takes_the_settling_limit_and_says_what_it_gives(reference, tmp_path, capsys):
    """`avc tune ROM --settling-max T`: the design's JSON and text report the sensor's settling time,
    within T; a signal the plant does not have and a settling option in the settling tuning of
    frequency data exit 2 with one line naming the option."""
    import json

    from avc.cli import main
    from avc.io.tfjson import write_tf_json
    from test_analysis_plants import rom
    path = tmp_path / "rom.json"
    write_tf_json(path, rom(reference))
    quick = ["--controller", "pd", "--starts", "2", "--scan", "64"]
    assert main(["tune", str(path), *quick, "--json"]) == 0
    free = json.loads(capsys.readouterr().out)["worst_settling"]
    limit = round(0.6 * free, 4)
    assert main(["tune", str(path), *quick, "--settling-max", str(limit), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["settings"]["settling_max"] == limit and out["worst_settling"] <= limit * 1.01 + TS
    assert out["checks"][0]["settling"]["signal"] == "sensor" and out["checks"][0]["settling"]["band"] == 0.07
    assert main(["tune", str(path), *quick, "--settling-max", str(limit)]) == 0
    assert "settling of sensor within 0.07 of its final value" in capsys.readouterr().out
    for args, expect in ((["--settling-max", "0.01", "--settling-signal", "tip_uz"], "unknown settling signal 'tip_uz'"),
                         (["--band", "300,1500", "--settling-max", "0.01"], "--settling-max belongs")):
        assert main(["tune", str(path), *(quick if "--band" not in args else []), *args]) == 2
        err = capsys.readouterr().err
        assert expect in err and len(err.strip().splitlines()) == 1, err
