"""Settling that never happens is "not settled within the record" (inf, settled False)."""

import numpy as np
import pytest

from avc.analysis import settling_time, step_metrics
from avc.analysis.timeresponse import tail_mean
from avc.signals import settling_time as record_settling_time


def _oscillation(t, zeta=0.004, f=97.0, amp=0.4):
    """Mode 1 of the plate (Table 25: 97 Hz, zeta 4e-3) ringing about 0.66 V for 100 ms."""
    w = 2 * np.pi * f
    return 0.66 + amp * np.exp(-zeta * w * t) * np.cos(w * t)


def test_record_that_never_settles():
    """The issue's case: a 100 ms record whose envelope (0.4 V e^{-2.4 t}) stays far above the
    70 mV band.  Taking the last sample as the final value (the old rule) put the band around
    it and found 'settling' in the last period (about 98 ms); now it is not settled, with the
    final value either estimated (mean of the last 10 %) or exact."""
    t = np.linspace(0.0, 0.1, 20001)
    y = _oscillation(t)
    old = t[np.nonzero(np.abs(y - y[-1]) > 0.07)[0][-1] + 1]
    assert 0.09 < old < 0.1
    assert settling_time(t, y, band=0.07) == np.inf
    assert settling_time(t, y, band=0.07, final=0.66) == np.inf
    m = step_metrics(t, y, band=0.07)
    assert m["settled"] is False and m["settling_time_s"] == np.inf
    assert m["final"] == pytest.approx(0.66, abs=0.03)


def test_settled_response_closed_form():
    """0.66 + 0.4 e^{-t/tau} cos(w t), tau = 10 ms: it last leaves the 70 mV band within one
    period before the envelope time tau ln(0.4/0.07) = 17.4 ms (closed form), well inside the
    record, so it is settled there."""
    t = np.linspace(0.0, 0.1, 20001)
    w, tau = 2 * np.pi * 500.0, 0.01
    y = 0.66 + 0.4 * np.exp(-t / tau) * np.cos(w * t)
    ts = settling_time(t, y, band=0.07, final=0.66)
    t_env = tau * np.log(0.4 / 0.07)
    assert t_env - 2 * np.pi / w <= ts <= t_env
    assert step_metrics(t, y, band=0.07)["settled"] is True


def test_settling_inside_the_last_tenth_needs_a_shorter_hold():
    """A first-order step 1 - e^{-t/tau} reaching the 2 % band at tau ln 50 = 95 ms in a 100 ms
    record is inside the band for only 5 ms (< the default 10 ms hold): not settled; with
    hold = 1 ms it is settled at tau ln 50 (grid 5 us)."""
    tau = 0.095 / np.log(50)
    t = np.linspace(0.0, 0.1, 20001)
    y = 1.0 - np.exp(-t / tau)
    assert settling_time(t, y, percent=2, final=1.0) == np.inf
    assert settling_time(t, y, percent=2, final=1.0, hold=1e-3) == pytest.approx(0.095, abs=1e-5)
    assert tail_mean(t, y, 1e-3) == pytest.approx(np.mean(y[t >= 0.099]))


def test_record_metric_same_rule():
    """avc.signals.settling_time (simulation records, equilibrium given) follows the same rule:
    an oscillation about the equilibrium that is inside the band only near its last zero
    crossing is not settled."""
    t = np.linspace(0.0, 0.1, 20001)
    y = 0.5 * np.sin(2 * np.pi * 100.0 * t)           # ends at a zero crossing
    assert abs(y[-1]) < 0.07
    assert record_settling_time(t, y, 0.07, equilibrium=0.0) == np.inf


def test_step_response_of_the_rom(reference):
    """The thesis ROM in open loop, 8 V step (api.step_response, final value = the loop's DC
    gain, exact): its mode 1 (zeta 0.0137, Table 13) last leaves the 70 mV band at 73.5 ms, so a
    100 ms record is settled there and an 80 ms record (6.5 ms inside < 8 ms) is not."""
    import control

    from avc import api
    from avc.tuning import PDController
    from test_analysis_plants import rom
    G = rom(reference)
    r = api.step_response(G, PDController(0.0, 0.0))
    assert r.metrics["final"] == pytest.approx(8.0 * control.dcgain(G), rel=1e-9)
    assert r.metrics["settled"] is True
    assert r.metrics["settling_time_s"] == pytest.approx(0.0735, abs=5e-4)
    short = api.step_response(G, PDController(0.0, 0.0), duration=0.08, points=16001)
    assert short.metrics["settled"] is False and short.metrics["settling_time_s"] == np.inf
