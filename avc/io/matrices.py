"""Matrix files: MatrixMarket, numpy ``.npz`` and MUL2-style text triplets.

A :class:`MatrixSet` holds the stiffness ``K`` (potentials included), the mass
``M``, an optional load vector ``F`` and the connectivity: for every DOF its node
and field (0-2 displacements ux, uy, uz, 3 the potential) and for every node its
coordinates (m).

Formats (``write_matrices`` / ``read_matrices``; ``fmt`` ``"mtx"``, ``"npz"`` or ``"mul2"``):

``mtx``
    A folder with ``K.mtx``, ``M.mtx`` (coordinate, real, general), ``F.mtx``
    (array) and ``connectivity.txt``.
``npz``
    One file with the triplets of K and M, F and the connectivity arrays.
``mul2``
    A folder as the MUL2 Fortran application writes it (thesis Section 2.4.1):
    ``K.txt`` and ``M.txt`` with one ``row col value`` triplet per line (1-based),
    ``F.txt`` with one value per line, and ``connectivity.txt`` with one
    ``dof node field x y z`` line per DOF (1-based dof and node).  A DOF
    constrained to zero has its stiffness row replaced by a large diagonal
    (``LARGE`` = 1e20, "order of magnitude around 20").  On reading, DOFs whose
    diagonal exceeds ``1e9`` times the median diagonal are detected, and their
    rows and columns removed from K, M and F, as the MATLAB code of Section 2.4.2
    does; ``MatrixSet.constrained`` lists them (0-based, original numbering).

Every reader checks what it reads: a non-numeric entry, an index outside the
matrix, matrices of different sizes, a connectivity that does not match, an
asymmetric mass matrix or a missing file raise :class:`~avc.errors.DataFileError`
naming the file, the line and the reason.

References
----------
Thesis Sections 2.4.1 (MUL2 output and constraints by a large diagonal) and 2.4.2
(import and removal of the constrained DOFs); Boisvert, Pozo and Remington, *The
Matrix Market exchange formats* (NIST, 1996).
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from avc.errors import DataFileError, InvalidRequestError, UserError, excerpt
from avc.io import limits
from avc.io.files import Outputs, atomic_path, atomic_write, check_regular, read_text

FORMATS = ("mtx", "npz", "mul2")
LARGE = 1e20
CONSTRAINED_RATIO = 1e9
SYMMETRY_TOL = 1e-9


@dataclass
class MatrixSet:
    """K, M (sparse, n x n), load F (n,), connectivity ``dof_node``, ``dof_field`` (n,), ``node_xyz``
    (n_nodes, 3), and the constrained DOFs removed on import (original numbering)."""

    K: sp.csr_matrix
    M: sp.csr_matrix
    F: np.ndarray
    dof_node: np.ndarray
    dof_field: np.ndarray
    node_xyz: np.ndarray
    constrained: np.ndarray = field(default_factory=lambda: np.zeros(0, int))

    @property
    def n(self) -> int:
        return self.K.shape[0]


# -- writing -----------------------------------------------------------------------------
def write_matrices(path, mset: MatrixSet, fmt: str, constrained=None):
    """Write ``mset`` to ``path`` (a folder for ``mtx`` and ``mul2``, a file for ``npz``).

    ``constrained`` (``mul2`` only): DOFs to mark by a large diagonal, as MUL2 does.  A folder is
    written whole and replaces only a folder avc wrote as matrices (:class:`avc.io.files.Outputs`).
    """
    if fmt not in FORMATS:
        raise InvalidRequestError(f"matrix format {fmt!r}: expected one of {', '.join(FORMATS)}", key="format")
    path = Path(path)
    if fmt == "npz":
        K, M = sp.coo_matrix(mset.K), sp.coo_matrix(mset.M)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, n=mset.n, K_row=K.row, K_col=K.col, K_val=K.data, M_row=M.row, M_col=M.col,
                         M_val=M.data, F=mset.F, dof_node=mset.dof_node, dof_field=mset.dof_field,
                         node_xyz=mset.node_xyz)
        return path
    with Outputs() as outputs:
        _write_folder(outputs.folder(path, "matrices", key="path").staging, mset, fmt, constrained)
    return path


def _write_folder(path, mset, fmt, constrained):
    _write_connectivity(path / "connectivity.txt", mset)
    if fmt == "mtx":
        import io
        import scipy.io
        for name, A in (("K", mset.K), ("M", mset.M)):
            buf = io.BytesIO()
            scipy.io.mmwrite(buf, sp.coo_matrix(A), symmetry="general", precision=17)
            atomic_write(path / f"{name}.mtx", buf.getvalue())
        buf = io.BytesIO()
        scipy.io.mmwrite(buf, mset.F.reshape(-1, 1), precision=17)
        atomic_write(path / "F.mtx", buf.getvalue())
        return
    K = sp.lil_matrix(mset.K)
    F = mset.F.copy()
    for d in np.asarray(constrained if constrained is not None else [], int):
        K.rows[d], K.data[d] = [d], [LARGE]
        F[d] = 0.0
    for name, A in (("K", K), ("M", mset.M)):
        A = sp.coo_matrix(A)
        atomic_write(path / f"{name}.txt", "".join(f"{r + 1} {c + 1} {v:.17g}\n" for r, c, v in
                                                  zip(A.row, A.col, A.data)))
    atomic_write(path / "F.txt", "".join(f"{v:.17g}\n" for v in F))


def _write_connectivity(path, mset):
    xyz = mset.node_xyz[mset.dof_node]
    atomic_write(path, "# dof node field x y z (1-based dof and node; field 0-2 ux uy uz, 3 phi; m)\n" +
                 "".join(f"{i + 1} {n + 1} {f} {x:.17g} {y:.17g} {z:.17g}\n"
                         for i, (n, f, (x, y, z)) in enumerate(zip(mset.dof_node, mset.dof_field, xyz))))


# -- reading -----------------------------------------------------------------------------
def read_matrices(path, fmt: str | None = None) -> MatrixSet:
    """Read a matrix set written by :func:`write_matrices` (or by MUL2, ``fmt="mul2"``).

    ``fmt`` defaults to ``npz`` for a file (or a name ending in ``.npz``), else ``mtx`` if the
    folder holds ``K.mtx``, else ``mul2``.
    """
    path = Path(path)
    if fmt is None:
        folder = path.is_dir() or not os.path.lexists(path)
        fmt = "npz" if path.suffix == ".npz" or not folder else "mtx" if (path / "K.mtx").exists() else "mul2"
    if fmt not in FORMATS:
        raise InvalidRequestError(f"matrix format {fmt!r}: expected one of {', '.join(FORMATS)}", key="format")
    if fmt == "npz":
        check_regular(path, "matrix file")
    elif not path.is_dir():
        raise DataFileError("matrix folder not found" if not path.exists() else "is not a folder", file=path)
    reader = {"npz": _read_npz, "mtx": _read_mtx, "mul2": _read_mul2}[fmt]
    return reader(path)


def _need(path):
    return check_regular(path, "matrix file (the set needs it)")


def _check_size(n, path, key=None):
    """A matrix size from a file, refused above the DOF limit before anything of that size exists."""
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise DataFileError(f"expected a positive matrix size, got {n!r}", file=path, key=key)
    limits.check("dofs", int(n), "the matrix set", file=path, key=key)
    return int(n)


def _read_npz(path) -> MatrixSet:
    import zipfile
    try:
        with zipfile.ZipFile(path) as zf:        # the arrays' size before any is decompressed
            unpacked = sum(info.file_size for info in zf.infolist())
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise DataFileError(f"not a readable .npz file ({excerpt(exc, 60)})", file=path) from None
    limits.check("file_bytes", unpacked, "the arrays of the .npz file", file=path)
    try:
        z = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise DataFileError(f"not a readable .npz file ({excerpt(exc, 60)})", file=path) from None
    try:
        return _npz_set(path, z)
    except UserError:
        raise
    except (ValueError, TypeError, IndexError, EOFError, zipfile.BadZipFile) as exc:
        raise DataFileError(f"not a matrix set written by avc ({excerpt(exc, 60)})", file=path) from None
    finally:
        z.close()


def _npz_set(path, z) -> MatrixSet:
    with z:
        missing = [k for k in ("n", "K_row", "K_col", "K_val", "M_row", "M_col", "M_val", "F", "dof_node",
                               "dof_field", "node_xyz") if k not in z.files]
        if missing:
            raise DataFileError(f"missing arrays {', '.join(missing)}", file=path, key=missing[0])
        n = _check_size(z["n"].item() if z["n"].size == 1 else None, path, "n")
        mats = {}
        for name in ("K", "M"):
            r, c, v = z[f"{name}_row"], z[f"{name}_col"], z[f"{name}_val"]
            if len(r) and (r.min() < 0 or c.min() < 0 or max(r.max(), c.max()) >= n):
                raise DataFileError(f"{name} has an index outside its size {n}", file=path, key=f"{name}_row")
            if not np.all(np.isfinite(v)):
                raise DataFileError(f"{name} has a non-finite entry", file=path, key=f"{name}_val")
            mats[name] = sp.csr_matrix((v, (r, c)), shape=(n, n))
        conn = (z["dof_node"], z["dof_field"], z["node_xyz"])
        return _finish(path, mats["K"], mats["M"], z["F"].astype(float), conn, {})


def _read_mtx(path) -> MatrixSet:
    import scipy.io
    mats = {}
    for name in ("K", "M", "F"):
        f = _need(path / f"{name}.mtx")
        _mtx_header(f)
        try:
            A = scipy.io.mmread(f)
        except (ValueError, IndexError, OSError) as exc:
            raise DataFileError(f"not a valid MatrixMarket file ({exc})", file=f) from None
        mats[name] = A
    F = np.asarray(mats["F"].toarray() if sp.issparse(mats["F"]) else mats["F"], float).ravel()
    conn = _read_connectivity(_need(path / "connectivity.txt"))
    return _finish(path, sp.csr_matrix(mats["K"]), sp.csr_matrix(mats["M"]), F, conn, {})


def _mtx_header(path):
    """Refuse a MatrixMarket file whose declared size is above the limits, before scipy reads it."""
    with open(check_regular(path, "matrix file"), "rb") as fh:
        text = fh.read(4096).decode("ascii", "replace")
    sizes = next((line.split() for line in text.splitlines()[1:] if line.strip() and not line.startswith("%")),
                 [])
    try:
        rows, cols, *entries = (int(v) for v in sizes)
    except ValueError:
        raise DataFileError("not a valid MatrixMarket file (no size line)", file=path) from None
    _check_size(max(rows, cols), path)
    if entries:
        limits.check("entries", entries[0], "the matrix file", file=path)


def _parse_lines(path, ncols, kinds):
    """Table of numbers of a text file (n_rows, ncols) and the line of each row; '#' starts a comment.

    A well-formed file is read by ``np.loadtxt``; otherwise line by line, which names
    the first bad line.
    """
    import io
    text = read_text(path, "matrix file", limit="file_bytes")
    limits.check("entries", text.count("\n"), "the matrix file's lines", file=path)
    rows = _DataLines(text)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)       # empty file
            data = np.loadtxt(io.StringIO(text), comments="#", ndmin=2)
        ints = [i for i, k in enumerate(kinds) if k is int]
        if data.shape == (len(rows), ncols) and np.all(np.isfinite(data)) and \
                np.all(data[:, ints] == np.round(data[:, ints])):
            return data, rows
    except ValueError:
        pass
    return _parse_slowly(path, text, ncols, kinds), rows


class _DataLines:
    """The line number of each data row of a text (comments and blank lines skipped), found only
    when an error needs it: a list of every line would take more memory than the matrix."""

    def __init__(self, text):
        self.text = text
        self._n = None

    def _numbers(self):
        return (i for i, t in enumerate(self.text.splitlines(), 1) if t.split("#", 1)[0].strip())

    def __len__(self):
        if self._n is None:
            self._n = sum(1 for _ in self._numbers())
        return self._n

    def __getitem__(self, k):
        k = int(k)
        return next(n for i, n in enumerate(self._numbers()) if i == k)


def _parse_slowly(path, text, ncols, kinds):
    rows = []
    for lineno, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        cells = line.replace(",", " ").split()
        if len(cells) != ncols:
            raise DataFileError(f"expected {ncols} columns, found {len(cells)}", file=path, line=lineno)
        try:
            vals = [k(c) for k, c in zip(kinds, cells)]
        except ValueError:
            raise DataFileError(f"non-numeric entry in {excerpt(line)}", file=path, line=lineno) from None
        if not all(np.isfinite(v) for v in vals):
            raise DataFileError(f"non-finite entry in {excerpt(line)}", file=path, line=lineno)
        rows.append(vals)
    return np.array(rows, float).reshape(-1, ncols)


def _read_triplets(path, n):
    rows, lines = _parse_lines(path, 3, (int, int, float))
    if not len(rows):
        raise DataFileError("no entries", file=path)
    r = rows[:, 0].astype(np.int64) - 1
    c = rows[:, 1].astype(np.int64) - 1
    v = rows[:, 2]
    bad = np.flatnonzero((r < 0) | (c < 0) | (r >= n) | (c >= n))
    if len(bad):
        k = bad[0]
        raise DataFileError(f"entry ({r[k] + 1}, {c[k] + 1}) outside the {n} DOFs of the connectivity file",
                            file=path, line=int(lines[k]))
    A = sp.csr_matrix((v, (r, c)), shape=(n, n))
    return A, (r, c, lines)


def _read_connectivity(path):
    rows, lines = _parse_lines(path, 6, (int, int, int, float, float, float))
    if not len(rows):
        raise DataFileError("no DOFs", file=path)
    dof = rows[:, 0].astype(np.int64) - 1
    if not np.array_equal(dof, np.arange(len(dof))):
        k = int(np.flatnonzero(dof != np.arange(len(dof)))[0])
        raise DataFileError(f"DOF {dof[k] + 1} out of order (expected {k + 1})", file=path, line=int(lines[k]))
    node = rows[:, 1].astype(np.int64) - 1
    fld = rows[:, 2].astype(np.int64)
    if node.min() < 0 or fld.min() < 0 or fld.max() > 3:
        k = int(np.flatnonzero((node < 0) | (fld < 0) | (fld > 3))[0])
        raise DataFileError("node must be >= 1 and field 0-3", file=path, line=int(lines[k]))
    if node.max() >= len(node):
        k = int(np.argmax(node))
        raise DataFileError(f"node {node[k] + 1} but only {len(node)} DOFs: nodes are numbered 1 to the "
                            "number of nodes", file=path, line=int(lines[k]))
    xyz = np.zeros((node.max() + 1, 3))
    xyz[node] = rows[:, 3:]
    return node, fld, xyz


def _read_mul2(path) -> MatrixSet:
    conn = _read_connectivity(_need(path / "connectivity.txt"))
    n = len(conn[0])
    K, _ = _read_triplets(_need(path / "K.txt"), n)
    M, m_entries = _read_triplets(_need(path / "M.txt"), n)
    f = _need(path / "F.txt")
    rows, _lines = _parse_lines(f, 1, (float,))
    if len(rows) != n:
        raise DataFileError(f"{len(rows)} load values for {n} DOFs", file=f)
    F = rows[:, 0]
    diag = np.abs(K.diagonal())
    ref = np.median(diag[diag > 0]) if np.any(diag > 0) else 1.0
    constrained = np.flatnonzero(diag > CONSTRAINED_RATIO * ref)
    return _finish(path, K, M, F, conn, {"M": (path / "M.txt", m_entries)}, constrained)


def _finish(path, K, M, F, conn, sources, constrained=np.zeros(0, int)) -> MatrixSet:
    """Check sizes, connectivity and the symmetry of M; remove the constrained DOFs."""
    n = K.shape[0]
    if K.shape != (n, n) or M.shape != K.shape:
        raise DataFileError(f"K is {K.shape[0]} x {K.shape[1]} but M is {M.shape[0]} x {M.shape[1]}", file=path)
    if F.shape != (n,):
        raise DataFileError(f"the load vector has {F.size} values for {n} DOFs", file=path)
    dof_node, dof_field, xyz = conn
    if len(dof_node) != n:
        raise DataFileError(f"the connectivity lists {len(dof_node)} DOFs, the matrices have {n}", file=path)
    _check_symmetric(M, "mass matrix", path, sources.get("M"))
    keep = np.setdiff1d(np.arange(n), constrained)
    return MatrixSet(sp.csr_matrix(K[keep][:, keep]), sp.csr_matrix(M[keep][:, keep]), F[keep],
                     dof_node[keep], dof_field[keep], xyz, constrained)


def _check_symmetric(A, what, path, source):
    diff = sp.coo_matrix(abs(A - A.T))
    scale = abs(A).max() if A.nnz else 0.0
    bad = diff.data > SYMMETRY_TOL * max(scale, 1e-300)
    if not np.any(bad):
        return
    k = int(np.argmax(np.where(bad, diff.data, -1)))
    i, j = int(diff.row[k]), int(diff.col[k])
    msg = (f"the {what} is not symmetric: entry ({i + 1}, {j + 1}) = {A[i, j]:.6g} but ({j + 1}, {i + 1}) = "
           f"{A[j, i]:.6g}")
    if source is not None:
        f, (r, c, lines) = source
        at = np.flatnonzero(((r == i) & (c == j)) | ((r == j) & (c == i)))
        raise DataFileError(msg, file=f, line=int(lines[at[0]]) if len(at) else None)
    raise DataFileError(msg, file=path)
