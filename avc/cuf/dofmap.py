"""The DOF map: which node, where, and which field each global unknown is."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FIELDS = ("ux", "uy", "uz", "phi")
MECHANICAL = (0, 1, 2)


@dataclass
class DofMap:
    """Nodes and DOFs of an assembled structure.

    A node is a pair (beam node, section point): for a Lagrange expansion the
    section point is a physical point of the cross-section, for a Taylor
    expansion it is an expansion term (``x`` and ``z`` are NaN and ``term``
    holds its exponents).  A node carries ``ux, uy, uz`` and, if it belongs
    to at least one piezoelectric element, ``phi`` (node-dependent
    kinematics, thesis Section 2.2.6).  DOFs are numbered node by node.
    """

    node_beam: np.ndarray      # (n_nodes,) beam node index
    node_xyz: np.ndarray       # (n_nodes, 3)
    node_term: np.ndarray      # (n_nodes, 2) Taylor exponents, -1 for Lagrange nodes
    node_nfields: np.ndarray   # (n_nodes,) 3 or 4
    node_offset: np.ndarray    # (n_nodes,) first DOF of the node

    @property
    def n_nodes(self) -> int:
        return len(self.node_beam)

    @property
    def n_dofs(self) -> int:
        return int(self.node_offset[-1] + self.node_nfields[-1]) if self.n_nodes else 0

    @property
    def dof_node(self) -> np.ndarray:
        return np.repeat(np.arange(self.n_nodes), self.node_nfields)

    @property
    def dof_field(self) -> np.ndarray:
        return np.arange(self.n_dofs) - np.repeat(self.node_offset, self.node_nfields)

    @property
    def mechanical(self) -> np.ndarray:
        """Indices of the displacement DOFs."""
        return np.flatnonzero(self.dof_field < 3)

    @property
    def electric(self) -> np.ndarray:
        """Indices of the potential DOFs."""
        return np.flatnonzero(self.dof_field == 3)

    @property
    def taylor(self) -> bool:
        return bool(self.n_nodes and self.node_term[0, 0] >= 0)

    def dofs(self, nodes, field: int) -> np.ndarray:
        """Global DOF of ``field`` at each node (``-1`` where the node lacks the field)."""
        nodes = np.asarray(nodes)
        out = self.node_offset[nodes] + field
        return np.where(self.node_nfields[nodes] > field, out, -1)

    def select_nodes(self, x=None, y=None, z=None, tol: float = 1e-9) -> np.ndarray:
        """Nodes whose coordinates match: each of x, y, z is None, a number or a list."""
        mask = np.ones(self.n_nodes, bool)
        for axis, values in enumerate((x, y, z)):
            if values is None:
                continue
            vals = np.atleast_1d(np.asarray(values, float))
            coord = self.node_xyz[:, axis]
            mask &= np.any(np.abs(coord[:, None] - vals[None, :]) <= tol, axis=1)
        return np.flatnonzero(mask)

    def table(self) -> list[dict]:
        """One row per DOF: index, node, field, x, y, z (and Taylor exponents)."""
        rows = []
        node, field = self.dof_node, self.dof_field
        for i in range(self.n_dofs):
            n = node[i]
            row = {"dof": i, "node": int(n), "field": FIELDS[field[i]],
                   "x": float(self.node_xyz[n, 0]), "y": float(self.node_xyz[n, 1]),
                   "z": float(self.node_xyz[n, 2])}
            if self.node_term[n, 0] >= 0:
                row["term"] = [int(v) for v in self.node_term[n]]
            rows.append(row)
        return rows
