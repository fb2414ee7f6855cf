"""Carrera Unified Formulation (CUF) beam finite elements.

A structure is a beam along ``y`` meshed with Lagrange elements B2, B3 or B4;
each beam element carries a cross-section in the ``xz`` plane whose
displacement field is expanded with Taylor (TE) or Lagrange (LE) functions.
The fundamental nucleus (thesis eq. 2.27, eq. 2.50 with the potential) is
written once, for any number of fields per node, and assembled into sparse
matrices by :mod:`avc.cuf.assembly`.

The entry point is :class:`avc.cuf.structure.Structure`, built from a model
file by :func:`avc.cuf.structure.build_structure`.
"""

from avc.cuf.structure import Structure, build_structure, load_structure  # noqa: F401
