"""The thesis plate (issue 3): assembly, condensation and modes, and the mesh study of Table 24.

Speed: assembly of K (with potentials) and M; implicit condensation (one sparse factorisation
of the saddle-point matrix and the actuator gain G_act); the first 10 modes.  Baseline in the
same run: explicit condensation with dense blocks (the thesis's way, eq. 2.58).

Mesh study: the five meshes of Table 24 have 351, 945, 1701, 2835 and 5733 DOFs; with this
mesh family (B3 elements along y: n1 in 0-8 mm, n2 in 8-68 mm, n3 in 68-108 mm; nx L9 per
layer) they are (nx, n1, n2, n3) = (1,1,1,1), (2,1,2,2), (3,1,3,2), (4,1,4,3), (6,1,6,4).
"""

from __future__ import annotations

import time

import numpy as np

from benchmarks._report import best_time, table, write_section
from avc.cuf.assembly import assemble
from avc.cuf.structure import load_structure
from avc.systems.condensation import ExplicitCondensation, ImplicitCondensation, partition

PLATE = "models/thesis_plate.toml"
MESHES = [(1, 1, 1, 1), (2, 1, 2, 2), (3, 1, 3, 2), (4, 1, 4, 3), (6, 1, 6, 4)]


def breaks(n1, n2, n3):
    return list(np.concatenate([np.linspace(0, 8, n1 + 1)[:-1], np.linspace(8, 68, n2 + 1)[:-1],
                                np.linspace(68, 108, n3 + 1)]))


def main():
    ref = __import__("tests.conftest", fromlist=["load_reference"]).load_reference()
    s = load_structure(PLATE)
    t_asm = best_time(lambda: assemble(s.beam, s.sections, s.expansion, s.materials, "reduced"), repeat=3)
    t_impl = best_time(lambda: ImplicitCondensation(partition(s)), repeat=3)
    t_modes = best_time(lambda: s.modal(10), repeat=2)
    t0 = time.perf_counter()
    ExplicitCondensation(partition(s))
    t_expl = time.perf_counter() - t0
    speed = table(["step", "time (s)", "target"], [
        ["assembly of K (5733 DOFs, potentials included) and M", f"{t_asm:.3f}", "< 2 s"],
        ["implicit condensation (sparse saddle LU + G_act)", f"{t_impl:.3f}", "< 2 s"],
        ["first 10 modes (open circuit, implicit condensation)", f"{t_modes:.3f}", "< 2 s"],
        ["baseline: explicit condensation, dense K_cond (eq. 2.58)", f"{t_expl:.2f}",
         f"implicit is {t_expl / t_impl:.0f}x faster"]])
    sizes = (f"DOFs {s.n_dofs} ({len(s.dofmap.mechanical)} displacements, {len(s.dofmap.electric)} potentials); "
             f"nnz(K) = {s.K.nnz:,}, nnz(M) = {s.M.nnz:,}.")
    rows = []
    tab24 = ref["plate"]["mesh_convergence"]
    for k, (nx, n1, n2, n3) in enumerate(MESHES):
        t0 = time.perf_counter()
        m = load_structure(PLATE, [("section.nx", nx), ("beam.breaks_mm", breaks(n1, n2, n3))])
        tip = m.static({"actuator": 1.0}).probes["tip"][2]
        f = m.modal(10, electrodes="thesis").first("bending", 3)
        t = time.perf_counter() - t0
        rows.append([m.n_dofs, tab24["dofs"][k], f"{tip:.3e}", f"{tab24['tip_displacement_1V_m'][k]:.2e}",
                     *(f"{v:.2f}" for v in f), "/".join(f"{tab24[c][k]:g}" for c in ("f1_hz", "f2_hz", "f3_hz")),
                     f"{t:.2f}"])
        print(rows[-1], flush=True)
    conv = table(["DOFs", "Table 24 DOFs", "tip, 1 V (m)", "Table 24 tip (m)", "f1 (Hz)", "f2 (Hz)", "f3 (Hz)",
                  "Table 24 f1/f2/f3", "build + static + 10 modes (s)"], rows)
    body = (f"`models/thesis_plate.toml`: {sizes}\n\n{speed}\n\n"
            "Mesh study in the spirit of Table 24: tip displacement for 1 V on the actuator (open circuit, "
            "sensor floating) and the first three bending frequencies with the thesis's electrical "
            "conditions (every potential free but the grounded planes).  The thesis's times are for 400 "
            "HHT steps in MATLAB, not comparable with these.\n\n" + conv)
    write_section("bench_piezo", "Thesis plate: assembly, condensation, modes and mesh study (issue 3)", body)


if __name__ == "__main__":
    main()
