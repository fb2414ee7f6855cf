"""Matrix sets to and from systems: a structure's matrices out, another FEM program's in.

:func:`structure_matrices` gives the :class:`~avc.io.matrices.MatrixSet` of a
:class:`~avc.cuf.structure.Structure` (all DOFs, potentials included) and its
constrained DOFs, for :func:`avc.io.matrices.write_matrices`;
:func:`system_from_matrices` turns an imported set (constrained DOFs already
removed, thesis Section 2.4.2) into a :class:`SecondOrderSystem` whose potentials
(zero mass) stay in as algebraic unknowns, like :class:`~avc.systems.plant.PiezoPlant`.

References
----------
Thesis Sections 2.4.1-2.4.2 (MUL2 matrices imported into MATLAB), eq. 2.98.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from avc.errors import InvalidRequestError
from avc.io.matrices import MatrixSet
from avc.systems.second_order import SecondOrderSystem


def structure_matrices(structure, F=None) -> tuple[MatrixSet, np.ndarray]:
    """(MatrixSet of all DOFs, constrained DOFs) of a structure; ``F`` replaces its load vector.

    Only constraints to zero can be written as a large diagonal: a prescribed nonzero
    value raises :class:`InvalidRequestError`.
    """
    if np.any(structure.fixed_values != 0):
        raise InvalidRequestError("the structure prescribes nonzero values; a large diagonal constrains to zero only")
    dm = structure.dofmap
    mset = MatrixSet(sp.csr_matrix(structure.K), sp.csr_matrix(structure.M),
                     np.asarray(structure.F if F is None else F, float), dm.dof_node, dm.dof_field, dm.node_xyz)
    return mset, structure.fixed


def system_from_matrices(mset: MatrixSet, outputs: dict | None = None, damping=None) -> SecondOrderSystem:
    """A SecondOrderSystem with the load vector F as its one input (N per unit input).

    Parameters
    ----------
    mset : MatrixSet
        Imported matrices (constrained DOFs removed).
    outputs : dict, optional
        Output name -> DOF in the *original* numbering (before the removal); by
        default the DOF where |F| is largest, named ``dof<k>`` (1-based).
    damping : (alpha, beta), optional
        Rayleigh damping ``alpha M + beta K_uu`` (thesis eq. 2.60).
    """
    keep = np.setdiff1d(np.arange(mset.n + len(mset.constrained)), mset.constrained)
    if outputs is None:
        k = int(keep[np.argmax(np.abs(mset.F))])
        outputs = {f"dof{k + 1}": k}
    rows = []
    for name, dof in outputs.items():
        pos = np.searchsorted(keep, dof)
        if pos >= len(keep) or keep[pos] != dof:
            raise InvalidRequestError(f"output {name!r}: DOF {dof + 1} is constrained or outside the model",
                                      key="outputs")
        rows.append(pos)
    C = sp.csr_matrix((np.ones(len(rows)), (np.arange(len(rows)), rows)), shape=(len(rows), mset.n))
    sys = SecondOrderSystem(mset.M, None, mset.K, mset.F[:, None], C_d=C, inputs=["F"], outputs=list(outputs))
    if damping is not None:
        from avc.systems.damping import rayleigh
        sys = rayleigh(sys, *damping, stiffness="K_uu")
    return sys
