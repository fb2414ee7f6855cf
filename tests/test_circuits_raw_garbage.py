"""Raw reader: the AC frequency vector's imaginary part is garbage (even inf) and must be dropped."""

import numpy as np

from avc.circuits.raw import read_raw, select_plot


def test_garbage_imaginary_frequency_is_ignored(tmp_path):
    head = ("Title: t\nDate: d\nPlotname: AC Analysis\nFlags: complex\nNo. Variables: 2\nNo. Points: 2\n"
            "Variables:\n\t0\tfrequency\tfrequency\n\t1\tv(out)\tvoltage\nBinary:\n").encode()
    data = np.array([[10.0, np.inf, 1.0, 2.0], [20.0, np.nan, 3.0, -4.0]], "<f8").tobytes()
    path = tmp_path / "x.raw"
    path.write_bytes(head + data)
    plot = select_plot(read_raw(path), "AC")
    assert np.array_equal(plot.scale, [10.0, 20.0])
    assert np.array_equal(plot["v(out)"], [1 + 2j, 3 - 4j])
