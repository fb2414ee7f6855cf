"""Stability analysis of SISO loops: all margins, sensitivity peaks, Nyquist, time metrics.

Works on python-control ``TransferFunction``, ``StateSpace`` and
``FrequencyResponseData`` and on any object following the frequency-response
protocol of :class:`avc.analysis.response.LoopResponse` (``docs/control.md``).
"""

from avc.analysis.margins import Margins, allmargin
from avc.analysis.nyquist import encirclements, nyquist_points, robustness_circles
from avc.analysis.response import LoopResponse
from avc.analysis.sensitivity import Peak, SensitivityPeaks, sensitivity_peaks
from avc.analysis.timeresponse import (mse, overshoot, peak_value, settling_time,
                                       step_metrics)

__all__ = ["Margins", "allmargin", "encirclements", "nyquist_points", "robustness_circles",
           "LoopResponse", "Peak", "SensitivityPeaks", "sensitivity_peaks", "mse", "overshoot",
           "peak_value", "settling_time", "step_metrics"]
