"""Benchmark of avc.circuits: ngspice runs and raw-file reading.

Figures, each a ratio against a baseline measured in the same run:

* ngspice transient of the RLC equivalent of eq. 3.4 (0.25 s, 5 us steps) with the
  ideal-ish and with the TL07x-like op-amp, against python-control's step response of
  the same transfer function on the same grid;
* reading the raw file of that run, binary against ASCII;
* an order-20 controller (10 Tow-Thomas biquads, 32 op-amps): ngspice AC of its deck against
  avc's own nodal analysis of the same netlist, the realisation and its E24 standard parts.

Run: ``python -m benchmarks.bench_circuits``.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from avc.circuits.compare import tf_step
from avc.circuits.ngspice import AC, Tran, simulate
from avc.circuits.nodal import nodal_response
from avc.circuits.realise import realise
from avc.circuits.standard import standard_parts
from avc.circuits.opamp import IdealOpAmp, tl07x
from avc.circuits.raw import read_raw
from avc.circuits.rlc import rlc_design, rlc_netlist
from avc.circuits.spice import write_spice
from benchmarks._report import best_time, table, write_section
from tests.test_circuits_rom import rom_tf
from tests.conftest import load_reference
from tests.test_circuits_realise import _random_system

STEP = Tran(5e-6, 0.25)


def _raw_files(net, folder):
    deck = Path(folder, "d.cir")
    deck.write_text(write_spice(net, [STEP]))
    paths = {}
    for name, env in (("binary", {}), ("ascii", {"SPICE_ASCIIRAWFILE": "1"})):
        subprocess.run(["ngspice", "-b", "-n", "-r", f"{name}.raw", "d.cir"], cwd=folder,
                       capture_output=True, check=True, env={**os.environ, **env})
        paths[name] = Path(folder, f"{name}.raw")
    return paths


def main():
    G = rom_tf(load_reference())
    design = rlc_design(G)
    t = np.arange(0.0, 0.25 + 2.5e-6, 5e-6)
    base = best_time(lambda: tf_step(G, t))
    rows = [["python-control step_response (baseline)", f"{base * 1e3:.1f}", "1.0"]]
    for label, op in (("ngspice, ideal-ish op-amp", IdealOpAmp()),
                      ("ngspice, TL07x-like op-amp", tl07x())):
        net = rlc_netlist(design, op)
        dt = best_time(lambda: simulate(net, [STEP]))
        rows.append([label, f"{dt * 1e3:.1f}", f"{dt / base:.1f}"])
    with tempfile.TemporaryDirectory() as tmp:
        paths = _raw_files(rlc_netlist(design, IdealOpAmp()), tmp)
        t_bin = best_time(lambda: read_raw(paths["binary"]))
        t_asc = best_time(lambda: read_raw(paths["ascii"]))
        sizes = {k: p.stat().st_size / 1e6 for k, p in paths.items()}
        plot = read_raw(paths["binary"])[0]
        points, vectors = len(plot.scale), len(plot.variables)
    raw_rows = [["binary (baseline)", f"{sizes['binary']:.1f}", f"{t_bin * 1e3:.1f}", "1.0"],
                ["ASCII", f"{sizes['ascii']:.1f}", f"{t_asc * 1e3:.1f}",
                 f"{t_asc / t_bin:.0f}"]]
    body = ("Step response of the RLC equivalent of the thesis ROM (eq. 3.4), 0.25 s on a "
            "5 us grid (Section 3.6.1 settings), best of 3:\n\n"
            + table(["run", "time (ms)", "ratio to baseline"], rows)
            + f"\n\nReading that run's raw file ({points} points, {vectors} vectors), "
            "best of 3:\n\n"
            + table(["format", "size (MB)", "time (ms)", "ratio to binary"], raw_rows))
    body += "\n\n" + _realisation_rows()
    write_section("bench_circuits", "Circuits: ngspice runs and raw files", body)
    print(body)


def _realisation_rows():
    system = _random_system(2026, 10, 0, 1.0)
    r = realise(system)
    net = r.netlist(IdealOpAmp())
    ac = AC(20.0, 20e3, 200)
    f = simulate(net, [ac]).ac("out")[0]
    base = best_time(lambda: simulate(net, [ac]))
    rows = [["ngspice AC (baseline)", f"{base * 1e3:.1f}", "1.0"]]
    for label, fn in (("nodal_response, same netlist and frequencies", lambda: nodal_response(net, f)),
                      ("realise (partial fractions, sections, values)", lambda: realise(system)),
                      ("standard_parts, E24", lambda: standard_parts(r, "E24"))):
        dt = best_time(fn)
        rows.append([label, f"{dt * 1e3:.1f}", f"{dt / base:.2f}"])
    return (f"An order-20 controller (10 biquads, {r.opamps()} op-amps, {len(net.elements)} "
            f"elements), AC over 20 Hz-20 kHz at {f.size} points, best of 3:\n\n"
            + table(["run", "time (ms)", "ratio to baseline"], rows))


if __name__ == "__main__":
    main()
