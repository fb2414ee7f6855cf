"""The Nyquist panel draws the robustness circles of the peaks that matter (issue 18: no dozen
"1/M = 1.00" entries from ripples far above the band)."""

import numpy as np

from avc.analysis.sensitivity import Peak
from avc.plots import pyplot
from avc.plots.control import CIRCLE_COUNT, _nyquist


def test_ripples_are_not_drawn_and_the_largest_peaks_are():
    plt = pyplot()
    fig, ax = plt.subplots()
    w = np.logspace(2, 6, 400)
    h = 2.0 / (1j * w / 300 + 1)
    main = [Peak(3247.0, 1.8, 20 * np.log10(1.8), 1 / 1.8), Peak(8520.0, 1.25, 1.94, 0.8)]
    ripples = [Peak(1e5 * (1 + k), 1.0004, 0.003, 1 / 1.0004) for k in range(12)]
    _nyquist(ax, h, main + ripples)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(labels) == 2 and labels[0].startswith("|S| peak at 516.8 Hz: 1/M = 0.56")
    assert not any("1.00" in t for t in labels)
    many = [Peak(1e3 * (k + 1), 1.2 + k / 10, 0.0, 1 / (1.2 + k / 10)) for k in range(7)]
    fig2, ax2 = plt.subplots()
    _nyquist(ax2, h, many)
    labels = [t.get_text() for t in ax2.get_legend().get_texts()]
    assert len(labels) == CIRCLE_COUNT + 1 and labels[-1] == "3 smaller peaks not drawn"
    assert "1/M = 0.56" in labels[0]            # the largest |S| first
    plt.close("all")
