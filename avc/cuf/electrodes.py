"""Electrodes and electrical conditions.

An electrode is an electroded face of a piezoelectric layer: all the
potential DOFs of its nodes are tied into one electric DOF (an equipotential),
so that a patch has one voltage input or one voltage output.  The tie is a
sparse transformation ``q_full = T q`` applied as ``T^T K T``; the summed
equation of a tied DOF states that the electrode's net charge is zero unless a
voltage is prescribed on it (a floating electrode).

Four electrical conditions are offered (``--electrodes``; ``floating`` through the API only):

``open``
    sensor electrodes floating, actuator electrodes grounded unless a voltage
    drives them, ground electrodes at 0 V;
``short``
    every electrode at 0 V (unless driven);
``floating``
    every electrode floating except ground electrodes and driven ones (all patches open-circuited);
``thesis``
    no ties: every potential DOF is free except the grounded planes of the
    model's boundary conditions, a driven electrode prescribes the voltage on
    every node of its face, and a sensor is read at the central node of its
    face (thesis Sections 2.3.1 and 3.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from avc.errors import InvalidRequestError, ModelFileError

MODES = ("open", "short", "thesis", "floating")


@dataclass
class Electrode:
    name: str
    role: str
    dofs: np.ndarray          # potential DOFs of the face's nodes (full numbering)
    center_dof: int           # potential DOF of the node nearest the face centre


def find_electrodes(structure, regions) -> dict[str, Electrode]:
    """Electrodes of the model file, located on the nodes of their faces."""
    spec, dm = structure.spec, structure.dofmap
    file = spec.get("_file")
    by_name = {r["name"]: r for r in regions}
    out: dict[str, Electrode] = {}
    owner: dict[int, str] = {}
    for i, el in enumerate(spec["electrodes"]):
        key = f"electrodes.{i}"
        r = by_name[el["layer"]]
        if not structure.materials[r["material"]].piezoelectric:
            raise ModelFileError(f"layer {el['layer']!r} is {r['material']!r}, not piezoelectric: "
                                 "an electrode needs a face of a piezoelectric element", file=file, key=f"{key}.layer")
        if dm.taylor:
            raise ModelFileError("electrodes need a Lagrange expansion (section.expansion = 'LE')",
                                 file=file, key=key)
        zf = r["z"][1] if el["face"] == "top" else r["z"][0]
        y = r["y"] or [structure.beam.y.min(), structure.beam.y.max()]
        tol = 1e-9
        xyz = dm.node_xyz
        nodes = np.flatnonzero((np.abs(xyz[:, 2] - zf) <= tol) & (xyz[:, 0] >= r["x"][0] - tol) &
                               (xyz[:, 0] <= r["x"][1] + tol) & (xyz[:, 1] >= y[0] - tol) &
                               (xyz[:, 1] <= y[1] + tol) & (dm.node_nfields == 4))
        if len(nodes) == 0:
            raise ModelFileError(f"no potential DOF on the {el['face']} face of {el['layer']!r}", file=file,
                                 key=f"{key}.face")
        for n in nodes:
            if n in owner:
                raise ModelFileError(f"electrodes {owner[n]!r} and {el['name']!r} share nodes (at "
                                     f"{tuple(np.round(xyz[n], 6))} m)", file=file, key=f"{key}.layer")
            owner[n] = el["name"]
        center = np.array([(r["x"][0] + r["x"][1]) / 2, (y[0] + y[1]) / 2, zf])
        c = nodes[np.argmin(np.linalg.norm(xyz[nodes] - center, axis=1))]
        out[el["name"]] = Electrode(el["name"], el["role"], dm.dofs(nodes, 3), int(dm.dofs([c], 3)[0]))
    return out


@dataclass
class ElectricSetup:
    """A reduced numbering q_full = T q with the fixed reduced DOFs and their values.

    ``electrode_dof`` maps each electrode to its reduced DOF (tied modes) and
    ``readout`` to the reduced DOF its voltage is read from.
    """

    mode: str
    T: sp.csr_matrix
    fixed: np.ndarray
    values: np.ndarray
    electrode_dof: dict
    readout: dict
    driven: dict

    def reduce(self, A):
        return (self.T.T @ A @ self.T).tocsr()


def electric_setup(structure, mode: str = "open", volts: dict | None = None) -> ElectricSetup:
    """Tie, ground and drive the electrodes of ``structure`` for an electrical ``mode``."""
    if mode not in MODES:
        raise InvalidRequestError(f"expected one of {', '.join(MODES)}, got {mode!r}", key="--electrodes")
    volts = dict(volts or {})
    electrodes = structure.electrodes
    for name in volts:
        if name not in electrodes:
            known = ", ".join(electrodes) or "none"
            raise InvalidRequestError(f"unknown electrode {name!r} (electrodes: {known})", key="--volts")
        if electrodes[name].role == "ground":
            raise InvalidRequestError(f"electrode {name!r} is a ground electrode", key="--volts")
    n = structure.n_dofs
    rep = np.arange(n)
    tied = [] if mode == "thesis" else list(electrodes.values())
    for el in tied:
        rep[el.dofs] = el.dofs[0]
    keep = np.unique(rep)
    red = np.searchsorted(keep, rep)
    T = sp.csr_matrix((np.ones(n), (np.arange(n), red)), shape=(n, len(keep)))
    fixed = {int(red[d]): float(v) for d, v in zip(structure.fixed, structure.fixed_values)}
    electrode_dof, readout = {}, {}
    for name, el in electrodes.items():
        if mode == "thesis":
            readout[name] = int(red[el.center_dof])
            if name in volts:
                fixed.update({int(red[d]): float(volts[name]) for d in el.dofs})
            continue
        k = int(red[el.dofs[0]])
        electrode_dof[name] = readout[name] = k
        if name in volts:
            value = float(volts[name])
        elif mode == "short" or el.role == "ground" or (el.role == "actuator" and mode != "floating"):
            value = 0.0
        else:
            continue
        if k in fixed and fixed[k] != value:
            raise InvalidRequestError(f"electrode {name!r} lies on DOFs fixed by a boundary condition "
                                      f"at {fixed[k]:g} V", key="--volts")
        fixed[k] = value
    idx = np.array(sorted(fixed), dtype=np.int64)
    return ElectricSetup(mode, T, idx, np.array([fixed[i] for i in idx]), electrode_dof, readout, volts)
