"""avc.signals: stepped-sine extraction, filters, integration, FFT peaks, settling metrics."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as sg

from avc.errors import InvalidRequestError
from avc.signals import (bandpass, extract_frf, extract_point, fft_peaks, highpass,
                         integrate_trapezoid, mse_about, settling_time)
from avc.identify.synthetic import modal_tf

# Two modes with 2 % damping: after the thesis cut (25 % of 200 cycles) the start-up
# transient has decayed by exp(-2 pi 0.02 50) = 2e-3 (see avc.signals.steppedsine).
PLANT = modal_tf([300.0, 900.0], [0.02, 0.02], [1.0, -0.6])


def _record(f, rng, cycles=200, per_cycle=100):
    """Input sine from rest and the simulated output (with its transient), both noisy."""
    ss = sg.StateSpace(*sg.tf2ss(np.asarray(PLANT.num[0][0], float),
                                 np.asarray(PLANT.den[0][0], float)))
    t = np.arange(cycles * per_cycle) / (per_cycle * f)
    u = 1.0 * np.sin(2 * np.pi * f * t)
    _, y, _ = sg.lsim(ss, u, t)
    y = y + 0.3 + 0.02 * np.std(y) * rng.standard_normal(t.size)     # offset and 2 % noise
    u = u + 0.01 * rng.standard_normal(t.size)
    return t, u, y


def test_stepped_sine_recovers_known_frf():
    # Sections 2.6.2.2 / 3.2.2 processing of simulated records (transient from rest, offset,
    # noise) at frequencies around and between the peaks: |H| within 1 %, phase within 1 deg
    # of the closed-form response (issue 5).
    rng = np.random.default_rng(3)
    freqs = [60.0, 250.0, 294.0, 300.0, 306.0, 500.0, 880.0, 900.0, 915.0, 1500.0]
    frd = extract_frf([(f, *_record(f, rng)) for f in freqs])
    truth = PLANT(1j * frd.omega).ravel()
    got = frd.frdata[0, 0]
    assert np.allclose(frd.omega, 2 * np.pi * np.array(freqs))
    assert np.max(np.abs(np.abs(got) / np.abs(truth) - 1)) < 0.01
    assert np.max(np.abs(np.degrees(np.angle(got / truth)))) < 1.0


def test_stepped_sine_errors():
    rng = np.random.default_rng(0)
    t, u, y = _record(300.0, rng, cycles=60)
    with pytest.raises(InvalidRequestError, match="too short"):
        extract_point(t, u, y, 300.0)                 # 25 % + 50 cycles leave < 5 cycles
    t, u, y = _record(300.0, rng)
    with pytest.raises(InvalidRequestError, match="same excitation frequency"):
        extract_frf([(300.0, t, u, y), (300.0, t, u, y)])


def test_bandpass_is_zero_phase_thesis_filter():
    # 10th-order Butterworth [0.975 f, 1.025 f] run forward and backward (filtfilt): at the
    # centre unit gain and zero phase, at the band edges -3 dB per pass, i.e. 0.5 (closed form of
    # a Butterworth at its cut-offs), 10 % off the centre below -100 dB.  Long record: a
    # 25 Hz-wide 10th-order filter rings for ~0.2 s at the record ends.
    from avc.signals.steppedsine import phasor
    fs, f = 20_000.0, 500.0
    t = np.arange(0, 2.0, 1 / fs)
    mid = slice(len(t) // 4, 3 * len(t) // 4)

    def gain(freq):
        x = np.sin(2 * np.pi * freq * t)
        return phasor(t[mid], bandpass(x, fs, f)[mid], freq) / phasor(t[mid], x[mid], freq)
    assert abs(gain(f) - 1) < 1e-4
    assert abs(gain(0.975 * f) - 0.5) < 1e-3 and abs(gain(1.025 * f) - 0.5) < 1e-3
    assert abs(gain(0.9 * f)) < 1e-5 and abs(gain(1.1 * f)) < 1e-5


def test_highpass_200_hz_sixth_order():
    # Section 3.6.2.2: 6th-order Butterworth high-pass at 200 Hz, zero-phase: each pass of the
    # bilinear-transform Butterworth has |H|^2 = 1 / (1 + (tan(pi fc/fs) / tan(pi f/fs))^12)
    # (closed form), so filtfilt keeps |H|^2 of a sine's amplitude: ~1/4097 at 100 Hz.
    fs = 20_000.0
    t = np.arange(0, 1.0, 1 / fs)
    mid = slice(len(t) // 4, 3 * len(t) // 4)
    for f in (100.0, 150.0, 1000.0):
        gain = 1 / (1 + (np.tan(np.pi * 200.0 / fs) / np.tan(np.pi * f / fs)) ** 12)
        y = highpass(np.sin(2 * np.pi * f * t), fs)
        amp = np.sqrt(2 * np.mean(y[mid] ** 2))
        assert amp == pytest.approx(gain, rel=1e-3)
    with pytest.raises(InvalidRequestError):
        highpass(t, 300.0)                                    # cutoff above Nyquist


def test_trapezoid_integration():
    # Velocity cos(w t) integrates to sin(w t)/w; the composite trapezoid rule's error is
    # (w h)^2 / 12 relative (closed form for a sinusoid), here 1.6e-4.
    w, h = 2 * np.pi * 500.0, 1e-5
    t = np.arange(0, 0.02, h)
    x = integrate_trapezoid(t, np.cos(w * t))
    assert np.max(np.abs(x - np.sin(w * t) / w)) * w < 1.5 * (w * h) ** 2 / 12
    assert np.allclose(integrate_trapezoid(t, 2 * t + 1, initial=3.0), t ** 2 + t + 3.0,
                       rtol=1e-12)                              # exact for linear velocity


def test_fft_peaks_half_power_damping():
    # Sum of free decays (eq. 2.63) at Table 20-like modes: the FFT peak's half-power width
    # gives each zeta within 1 % and f within 0.05 % (the spectrum of exp(-a t) sin(wd t) is
    # the mode's FRF peak); the 6th-order high-pass removes the 85 Hz mode first.
    fs = 20_000.0
    t = np.arange(0, 1.0, 1 / fs)
    modes = [(85.0, 0.014, 3.0), (500.0, 0.01, 1.0), (1300.0, 0.008, 0.5)]
    x = sum(a * np.exp(-z * 2 * np.pi * f * t) * np.sin(2 * np.pi * f * np.sqrt(1 - z * z) * t)
            for f, z, a in modes)
    peaks = fft_peaks(t, highpass(x, fs), [(400.0, 600.0), (1100.0, 1500.0)])
    for peak, (f, z, _a) in zip(peaks, modes[1:]):
        assert peak["zeta"] == pytest.approx(z, rel=0.01)
        assert peak["f_hz"] == pytest.approx(f, rel=5e-4)
        assert peak["magnitude_db"] == pytest.approx(20 * np.log10(peak["magnitude"]))


def test_settling_time_and_mse():
    # x = 0.5 + A exp(-a t) cos(w t): it last leaves the 70 mV band (Table 22's sensor band)
    # within one period before the envelope time ln(A / band) / a (closed form); the MSE about
    # the equilibrium of a sine of amplitude A is A^2 / 2.
    a, w, amp, band = 20.0, 2 * np.pi * 500.0, 1.0, 0.070
    t = np.arange(0, 0.5, 1e-5)
    x = 0.5 + amp * np.exp(-a * t) * np.cos(w * t)
    t_env = np.log(amp / band) / a
    ts = settling_time(t, x, band, equilibrium=0.5)
    assert t_env - 2 * np.pi / w <= ts <= t_env
    assert settling_time(t, x, band, equilibrium=0.5, t0=0.05) == pytest.approx(ts - 0.05)
    assert settling_time(t, np.full_like(t, 0.5), band) == 0.0
    assert settling_time(t, 0.5 + np.cos(w * t), band) == float("inf")
    s = np.sin(w * t)
    assert mse_about(s, equilibrium=0.0) == pytest.approx(0.5, rel=1e-3)
    with pytest.raises(InvalidRequestError):
        settling_time(t, x, -1.0)


@pytest.mark.slow
def test_records_to_modes_end_to_end():
    # The thesis chain (Sections 2.6.2 and 3.4.1): stepped-sine records -> FRD -> tfest.  The
    # modes of PLANT come back within 0.1 % in f, 2 % in zeta and 2 % in residue (40 samples per
    # cycle: the simulated records carry the interpolation error of lsim, ~1 %).
    from avc.identify import tfest
    rng = np.random.default_rng(0)
    freqs = np.unique(np.r_[np.geomspace(100.0, 2000.0, 16), 300.0 * np.linspace(0.96, 1.04, 5),
                            900.0 * np.linspace(0.96, 1.04, 5)])
    res = tfest(extract_frf([(f, *_record(f, rng, per_cycle=40)) for f in freqs]), 4)
    for mode, (f, zeta, r) in zip(res.modes, [(300.0, 0.02, 1.0), (900.0, 0.02, -0.6)]):
        assert mode.f_hz == pytest.approx(f, rel=1e-3)
        assert mode.zeta == pytest.approx(zeta, rel=0.02)
        assert mode.residue == pytest.approx(r, rel=0.02)
