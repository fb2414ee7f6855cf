"""Measured records: stepped-sine FRF extraction, filtering, integration, FFT peaks.

References
----------
Thesis Sections 2.6.2 and 3.2.2 (stepped sine), 3.6.2.2 (high-pass, FFT
damping, settling time and MSE of Table 22).
"""

from avc.signals.filters import bandpass, highpass, integrate_trapezoid  # noqa: F401
from avc.signals.settling import mse_about, settling_time  # noqa: F401
from avc.signals.spectrum import fft_peaks, half_power_damping, spectrum  # noqa: F401
from avc.signals.steppedsine import extract_frf, extract_point  # noqa: F401
