"""A parameter sweep on dask: the patches' distance from the clamp -> the first three bending modes.

``avc.parallel.sweep`` maps a function over the items in a local dask.distributed cluster (or on
a cluster given by ``scheduler="tcp://host:8786"``) with a progress bar.  Here each item is one
position of the actuator/sensor pair on the thesis plate (Section 3.1: 8 mm from the clamp,
Table 5 measured 8.05-8.65 mm); each worker builds the model with ``--set``-style overrides and
solves its modes (thesis conditions, as Table 6).

Run: ``python docs/examples/sweep.py`` (10-20 s with two workers).  The ``__main__`` guard is
needed because dask starts its worker processes by importing this file again.
"""

from pathlib import Path

import numpy as np

from avc.cuf.structure import load_structure
from avc.parallel import sweep

MODEL = Path(__file__).resolve().parents[2] / "models" / "thesis_plate.toml"
PATCH_MM = 60.0
OFFSETS_MM = [8.0, 18.0, 28.0, 38.0, 48.0]        # on the 10 mm beam-element breaks of the model


def bending_frequencies(offset_mm):
    """First three bending frequencies (Hz) with both patches starting ``offset_mm`` from the clamp."""
    span = [offset_mm, offset_mm + PATCH_MM]
    plate = load_structure(MODEL, [("layers.0.y_mm", span), ("layers.2.y_mm", span)])
    return plate.modal(10, electrodes="thesis").first("bending", 3)


if __name__ == "__main__":
    results = np.array(sweep(bending_frequencies, OFFSETS_MM, n_workers=2, desc="patch position"))
    print(" offset (mm)    f1 (Hz)    f2 (Hz)    f3 (Hz)")
    for offset, f in zip(OFFSETS_MM, results):
        print(f"{offset:12.0f} {f[0]:10.2f} {f[1]:10.2f} {f[2]:10.2f}")

    # Checks.
    # * The workers computed what this process computes (same model, same solver; 1e-9 relative).
    assert np.allclose(results[0], bending_frequencies(OFFSETS_MM[0]), rtol=1e-9)
    # * The thesis's position (8 mm) gives Table 6's frequencies within 3 % (tests/test_piezo.py).
    assert np.allclose(results[0], [98.53, 526.5, 1430.6], rtol=0.03)
    # * Rayleigh's quotient: the patches add stiffness where the first mode bends most (at the
    #   clamp) and mass where it moves most (at the tip), so f1 falls monotonically as they move
    #   towards the tip.
    assert np.all(np.diff(results[:, 0]) < 0)
