"""Metrics of loop records: FFT peaks with damping, settling time, MSE (Tables 25-27).

The tip displacement and the sensor voltage are high-pass filtered (6th order,
200 Hz, zero phase) to remove the first mode, as in Section 3.6.3, before the
settling time and MSE; the FFT peaks are read from the unfiltered records.

References
----------
.. [1] Thesis, Section 3.6.3, Tables 25-27; Section 3.6.2.2 (filter, bands
   70 mV and 0.3 um).
"""

from __future__ import annotations

from avc.signals import fft_peaks, highpass, mse_about, settling_time

MODE_BANDS = ((350.0, 750.0), (1000.0, 1800.0))   # modes 2 and 3 of the thesis plate (Table 25)
BANDS = {"sensor": 0.070, "tip": 0.3e-6}           # settling bands of Table 22
EDGE = 0.01                                        # fraction of a band treated as its edge


def loop_metrics(result, signals=("sensor", "tip"), bands=MODE_BANDS, cutoff_hz=200.0, t0=0.0):
    """Per signal: FFT peaks in ``bands`` (Table 25 columns) and filtered settling time / MSE (Table 27).

    Returns
    -------
    dict
        ``{name: {"peaks": [...], "settling_s": float, "mse": float, "filtered": array}}``; each
        peak as :func:`avc.signals.fft_peaks` gives it, plus ``resonant``: False when the
        maximum lies on the band's edge (the mode is damped out of the band's spectrum).
    """
    fs = 1.0 / (result.t[1] - result.t[0])
    out = {}
    for name in signals:
        x = result.output(name)
        xf = highpass(x, fs, cutoff_hz)
        peaks = fft_peaks(result.t, x - x.mean(), bands)
        for peak, (lo, hi) in zip(peaks, bands, strict=True):
            # the maximum on a band edge is the skirt of a neighbouring mode: no resonance peak left
            peak["resonant"] = bool(lo + EDGE * (hi - lo) < peak["f_hz"] < hi - EDGE * (hi - lo))
        out[name] = {"peaks": peaks,
                     "settling_s": settling_time(result.t, xf, BANDS.get(name, 0.05 * abs(xf).max()),
                                                 equilibrium=0.0, t0=t0),
                     "mse": mse_about(xf, 0.0), "filtered": xf}
    return out
