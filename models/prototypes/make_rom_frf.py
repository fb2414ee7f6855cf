"""Write prototype 3's actuator -> sensor FRF from the thesis's ROM (eq. 3.4) as a CSV.

eq. 3.4 is the 8th-order transfer function the thesis fitted with tfest to the
measured FRF of prototype 3 (reference table [rom]): it is the *identified*
FRF, not the raw measurement (which the thesis does not tabulate).  1000
log-spaced points over the measured band 45-2000 Hz ([experiment].frf_band_hz,
1000 frequencies per prototype as in Section 3.2.2).

Run from the repository root: ``python models/prototypes/make_rom_frf.py``.
"""

import tomllib
from pathlib import Path

import numpy as np

from avc.io.files import atomic_write

HERE = Path(__file__).resolve().parent
REFERENCE = HERE.parent.parent / "tests" / "data" / "thesis_reference.toml"


def rom_frf(freq_hz, rom):
    s = 2j * np.pi * np.asarray(freq_hz, float)
    num = rom["gain"] * np.prod([a * s ** 2 + b * s + c for a, b, c in rom["zeros"]], axis=0)
    den = np.prod([a * s ** 2 + b * s + c for a, b, c in rom["poles"]], axis=0)
    return num / den


def main():
    ref = tomllib.loads(REFERENCE.read_text(encoding="utf-8"))
    lo, hi = ref["experiment"]["frf_band_hz"]
    f = np.geomspace(lo, hi, ref["experiment"]["frequencies_per_prototype"])
    H = rom_frf(f, ref["rom"])
    lines = ["# prototype 3, actuator -> sensor voltage (V/V): the ROM of thesis eq. 3.4 (tfest fit to the",
             "# measured FRF, reference [rom]), written by models/prototypes/make_rom_frf.py; identified, not raw",
             "freq_hz,re,im"]
    lines += [f"{x:.10g},{h.real:.10g},{h.imag:.10g}" for x, h in zip(f, H)]
    atomic_write(HERE / "prot3_rom_act_sen.csv", "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
