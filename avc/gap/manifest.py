"""Measured data in: a TOML manifest naming the data files of one or several prototypes.

Layout (paths are relative to the manifest and must stay in its folder or below it, unless the
command is told otherwise: ``avc diagnose --allow-outside``, ``load_manifest(..., allow_outside=True)``)::

    [manifest]
    description = "..."

    [[prototype]]
    name = "prot3"

    [[prototype.modal]]            # a modal table: inline arrays or a CSV file
    name = "harmonic"
    electrodes = "as_wired"        # short, open or as_wired (actuator on its source, sensor floating)
    modes = ["bending 1", "bending 2", "bending 3"]   # each row's kind and rank (default bending 1..n)
    f_hz = [85.4, 516.5, 1374.3]
    zeta = [14.47e-3, 5.98e-3, 7.83e-3]      # optional
    sigma = [0.005, 0.005, 0.005]            # optional relative uncertainty of f
    # or: file = "prot3_modes.csv"           # columns f_hz,zeta[,sigma]
    shapes = "prot3_shapes.csv"              # optional measured shapes: x_mm,y_mm,z_mm,dir,<one per mode>
    sigma_shape = 0.03                       # their relative RMS uncertainty (default 0.03)

    [[prototype.frf]]              # an FRF: CSV freq_hz,re,im or UFF 58 (avc.io.frf)
    name = "act_sen"
    kind = "voltage"               # voltage (actuator -> sensor), displacement or velocity (base -> tip)
    electrodes = "as_wired"        # base -> tip FRFs: the patches' condition (a voltage FRF is as wired)
    input = "actuator"             # an actuator electrode, or base_<x|y|z> for base motion
    output = "sensor"              # a sensor electrode, or <probe>_u<axis> / <probe>_v<axis>
    file = "prot3_act_sen.csv"

    [[prototype.time]]             # a time record: CSV with time_s and one column per channel
    name = "decay"
    file = "prot3_decay.csv"
    channels = ["sensor"]

Mode labels (``modes``) are ``"<kind> <rank>"`` or a bare ``"<kind>"`` (the next rank of that kind),
with kinds ``bending``, ``torsion``, ``lateral``, ``axial`` and ``other`` (the FEM's classification,
:mod:`avc.cuf.modes`); a missing mode is simply not listed (``["bending 1", "bending 3"]``).  The
frequencies of one kind must increase with its rank; across kinds any order is accepted.  Without
``modes`` the rows are taken as bending 1..n and the report says so; without ``electrodes`` the
condition is taken as ``as_wired`` and the report says so.

A shapes file holds one measured displacement component (``dir`` x, y or z)
at a point (mm, model coordinates) per row and one column per mode of the
table, in the table's order; :func:`avc.gap.diagnose.diagnose` samples the
model's modes there and pairs modes by MAC (:func:`avc.gap.localise.pair_modes`).

:func:`load_manifest` checks every key, file and shape and raises a
:class:`~avc.errors.DataFileError` naming the file and the key (files are read through
:func:`avc.io.files.read_text`: regular files only, size-capped; what the messages quote of a
file is a short :func:`~avc.errors.excerpt`);
:func:`check_channels` checks the FRF channels against a model's electrodes
and probes.

References
----------
Thesis Section 2.6 (measured FRFs, 45-2000 Hz) and Tables 8-10 (modal tables).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from avc.errors import DataFileError, InvalidRequestError, excerpt
from avc.gap.attribution import Measured
from avc.gap.predict import CONDITIONS, DEFAULT_CONDITION, Mode, label, parse_modes
from avc.io.files import read_text, resolve_under

FRF_KINDS = ("voltage", "displacement", "velocity")
SHAPE_DIRS = ("x", "y", "z")
_KEYS = {
    "manifest": {"description", "model"},
    "prototype": {"name", "description", "modal", "frf", "time"},
    "modal": {"name", "f_hz", "zeta", "sigma", "file", "modes", "source", "shapes", "electrodes", "sigma_shape"},
    "frf": {"name", "kind", "input", "output", "file", "source", "electrodes"},
    "time": {"name", "file", "channels", "source"},
}


@dataclass
class ShapeData:
    """Measured mode shapes: one displacement component per point, one column per mode."""

    file: Path
    key: str                 # the manifest key naming the file
    points_m: np.ndarray     # (n_points, 3) in the model's coordinates (m)
    dirs: np.ndarray         # (n_points,) component measured: 0, 1, 2 for x, y, z
    values: np.ndarray       # (n_points, n_modes)
    lines: np.ndarray        # line of each point in ``file``


@dataclass
class ModalData:
    name: str
    f_hz: np.ndarray
    zeta: np.ndarray | None
    sigma: np.ndarray | None
    source: str = ""
    shapes: ShapeData | None = None
    modes: list = field(default_factory=list)       # (kind, rank) of each row
    electrodes: str = DEFAULT_CONDITION
    stated: tuple = ()                              # which of "modes", "electrodes" the manifest stated
    sigma_shape: float = 0.03                       # relative RMS uncertainty of the measured shapes

    @property
    def labels(self) -> list:
        return [label(m) for m in self.modes]

    def measured(self, sigma_f: float = 0.005, sigma_zeta: float = 0.25, use_zeta: bool = True) -> Measured:
        """The table as an :class:`~avc.gap.attribution.Measured` (per-mode sigma when given)."""
        return Measured(self.f_hz, self.zeta if use_zeta else None,
                        self.sigma if self.sigma is not None else sigma_f, sigma_zeta,
                        labels=self.labels, electrodes=self.electrodes,
                        shapes=None if self.shapes is None else self.shapes.values, sigma_shape=self.sigma_shape)


@dataclass
class FrfData:
    name: str
    kind: str
    input: str
    output: str
    freq_hz: np.ndarray
    H: np.ndarray
    file: Path
    source: str = ""
    electrodes: str = DEFAULT_CONDITION


@dataclass
class TimeData:
    name: str
    t: np.ndarray
    channels: dict
    file: Path


@dataclass
class Prototype:
    name: str
    description: str = ""
    modal: list = field(default_factory=list)
    frf: list = field(default_factory=list)
    time: list = field(default_factory=list)


@dataclass
class Manifest:
    path: Path
    description: str
    prototypes: list
    model: Path | None = None

    def prototype(self, name: str | None = None) -> Prototype:
        if name is None:
            return self.prototypes[0]
        for p in self.prototypes:
            if p.name == name:
                return p
        raise DataFileError(f"no prototype {excerpt(name)}; the manifest has "
                            f"{', '.join(excerpt(p.name) for p in self.prototypes)}", file=self.path,
                            key="prototype")


class _Source:
    """The manifest being read: its path and whether its data files may lie outside its folder."""

    def __init__(self, path: Path, allow_outside: bool):
        self.path, self.allow_outside = path, allow_outside

    def file(self, value, key: str) -> Path:
        """The data file named by ``key = value``, relative to the manifest, kept in its folder."""
        return resolve_under(self.path, value, key, DataFileError, self.allow_outside)


def load_manifest(path, allow_outside: bool = False) -> Manifest:
    """Read and validate a manifest and every data file it names.

    Data paths (``model``, ``file``, ``shapes``) are relative to the manifest's folder and must stay
    in it (:func:`avc.io.files.resolve_under`) unless ``allow_outside``.
    """
    path = Path(path)
    try:
        raw = tomllib.loads(read_text(path, "manifest", DataFileError))
    except tomllib.TOMLDecodeError as exc:
        raise DataFileError(f"not valid TOML: {exc}", file=path) from None
    except RecursionError:
        raise DataFileError("not valid TOML: arrays or tables nested too deeply", file=path) from None
    src = _Source(path, allow_outside)
    _known(raw, {"manifest", "prototype"}, path, "")
    head = raw.get("manifest", {})
    _known(head, _KEYS["manifest"], path, "manifest")
    description = _string(head, "description", path, "manifest", "")
    protos = raw.get("prototype")
    if not isinstance(protos, list) or not protos:
        raise DataFileError("expected at least one [[prototype]] table", file=path, key="prototype")
    out = [_prototype(p, src, f"prototype[{i}]") for i, p in enumerate(protos)]
    names = [p.name for p in out]
    if len(set(names)) != len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise DataFileError(f"prototype {excerpt(twice)} is named twice", file=path, key="prototype.name")
    model = src.file(head["model"], "manifest.model") if "model" in head else None
    return Manifest(path, description, out, model)


def _string(table, key, path, where, default=None):
    """``table[key]`` as a string (``default`` when absent); a DataFileError naming the key otherwise."""
    value = table.get(key, default)
    if not isinstance(value, str):
        raise DataFileError(f"expected a string, got {excerpt(repr(value))}", file=path,
                            key=f"{where}.{key}" if where else key)
    return value


def _known(table, allowed, path, where):
    if not isinstance(table, dict):
        raise DataFileError("expected a table", file=path, key=where or None)
    unknown = sorted(set(table) - allowed)
    if unknown:
        key = f"{where}.{unknown[0]}" if where else unknown[0]
        raise DataFileError(f"unknown key; expected one of {', '.join(sorted(allowed))}", file=path, key=key)


def _prototype(raw, src, where) -> Prototype:
    path = src.path
    _known(raw, _KEYS["prototype"], path, where)
    if not isinstance(raw.get("name"), str) or not raw["name"]:
        raise DataFileError("expected a name (string)", file=path, key=f"{where}.name")
    where = f"prototype.{raw['name']}"
    proto = Prototype(raw["name"], _string(raw, "description", path, where, ""))
    for kind, reader in (("modal", _modal), ("frf", _frf), ("time", _time)):
        entries = raw.get(kind, [])
        if not isinstance(entries, list):
            raise DataFileError(f"expected [[prototype.{kind}]] tables", file=path, key=f"{where}.{kind}")
        for i, entry in enumerate(entries):
            sub = f"{where}.{kind}[{i}]"
            _known(entry, _KEYS[kind], path, sub)
            for key in ("name", "source"):
                _string(entry, key, path, sub, "")
            getattr(proto, kind).append(reader(entry, src, sub))
    if not (proto.modal or proto.frf):
        raise DataFileError("a prototype needs a modal table or an FRF", file=path, key=where)
    return proto


def _data_file(entry, src, where, key="file") -> Path:
    """The data file of ``entry[key]``: in the manifest's folder (:class:`_Source`) and present."""
    if key not in entry:
        raise DataFileError("expected a file", file=src.path, key=f"{where}.{key}")
    f = src.file(entry[key], f"{where}.{key}")
    if not f.exists():            # anything but a regular file is refused when it is read (avc.io.files)
        raise DataFileError(f"data file {excerpt(entry[key])} not found", file=src.path, key=f"{where}.{key}")
    return f


def _vector(value, path, key, n=None):
    try:
        v = np.asarray(value, float)
    except (TypeError, ValueError):
        raise DataFileError("expected an array of numbers", file=path, key=key) from None
    if v.ndim != 1 or v.size == 0 or (n is not None and v.size != n) or not np.all(np.isfinite(v)):
        want = f"{n} finite numbers" if n is not None else "a non-empty 1-D array of finite numbers"
        raise DataFileError(f"expected {want}, got shape {v.shape}", file=path, key=key)
    return v


def _modal(entry, src, where) -> ModalData:
    path = src.path
    name = entry.get("name", where)
    if "file" in entry:
        if "f_hz" in entry:
            raise DataFileError("give f_hz inline or a file, not both", file=path, key=f"{where}.file")
        f, zeta, sigma = _modal_csv(_data_file(entry, src, where))
    else:
        if "f_hz" not in entry:
            raise DataFileError("expected f_hz (array) or a file", file=path, key=f"{where}.f_hz")
        f = _vector(entry["f_hz"], path, f"{where}.f_hz")
        zeta = _vector(entry["zeta"], path, f"{where}.zeta", f.size) if "zeta" in entry else None
        sigma = _vector(entry["sigma"], path, f"{where}.sigma", f.size) if "sigma" in entry else None
    modes = _mode_labels(entry, path, where, f.size)
    if np.any(f <= 0):
        raise DataFileError("frequencies must be positive", file=path, key=f"{where}.f_hz")
    for kind in {k for k, _ in modes}:
        rows = sorted((r, fi) for (k, r), fi in zip(modes, f) if k == kind)
        if any(b[1] <= a[1] for a, b in zip(rows, rows[1:])):
            raise DataFileError(f"the {kind} frequencies must increase with the mode's rank", file=path,
                                key=f"{where}.f_hz")
    for label_, v in (("zeta", zeta), ("sigma", sigma)):
        if v is not None and (np.any(v <= 0) or np.any(v >= 1)):
            raise DataFileError(f"{label_} must lie in (0, 1)", file=path, key=f"{where}.{label_}")
    shapes = _shapes(entry, src, where, f.size) if "shapes" in entry else None
    stated = tuple(k for k in ("modes", "electrodes") if k in entry)
    sigma_shape = entry.get("sigma_shape", 0.03)
    if not isinstance(sigma_shape, (int, float)) or not 0 < sigma_shape < 1:
        raise DataFileError("sigma_shape must be a number in (0, 1)", file=path, key=f"{where}.sigma_shape")
    return ModalData(name, f, zeta, sigma, entry.get("source", ""), shapes, modes,
                     _condition(entry, path, where), stated, float(sigma_shape))


def _condition(entry, path, where) -> str:
    value = entry.get("electrodes", DEFAULT_CONDITION)
    if not isinstance(value, str) or value not in CONDITIONS:
        raise DataFileError(f"electrodes {excerpt(value)}: expected one of {', '.join(CONDITIONS)} (short: every patch "
                            "shorted; open: every patch open; as_wired: actuators held by their source, sensors "
                            "floating)", file=path, key=f"{where}.electrodes")
    return value


def _mode_labels(entry, path, where, n) -> list:
    """(kind, rank) of each row: the ``modes`` labels, or bending 1..n."""
    if "modes" not in entry:
        return [Mode("bending", i + 1) for i in range(n)]
    labels = entry["modes"]
    if not isinstance(labels, list) or len(labels) != n:
        raise DataFileError(f"expected {n} mode labels (one per frequency), got "
                            f"{len(labels) if isinstance(labels, list) else type(labels).__name__}", file=path,
                            key=f"{where}.modes")
    try:
        return parse_modes(labels, key=f"{where}.modes")
    except InvalidRequestError as exc:
        raise DataFileError(exc.message, file=path, key=exc.key) from None


def _shapes(entry, src, where, n_modes) -> ShapeData:
    """The shapes file of a modal table: header x_mm,y_mm,z_mm,dir and one column per mode."""
    key = f"{where}.shapes"
    file = _data_file(entry, src, where, "shapes")
    lines = _lines(file)
    (head_line, head), body = lines[0], lines[1:]
    header = [c.strip().lower() for c in head.split(",")]
    if header[:4] != ["x_mm", "y_mm", "z_mm", "dir"]:
        raise DataFileError(f"expected header x_mm,y_mm,z_mm,dir,<one column per mode>, got {excerpt(head)}",
                            file=file, key=key, line=head_line)
    if len(header) - 4 != n_modes:
        raise DataFileError(f"expected {n_modes} mode columns (one per mode of the table), got "
                            f"{len(header) - 4}", file=file, key=key, line=head_line)
    if not body:
        raise DataFileError("a header but no points", file=file, key=key)
    points, dirs, values = [], [], []
    for n, s in body:
        cells = [c.strip() for c in s.split(",")]
        if len(cells) != len(header):
            raise DataFileError(f"expected {len(header)} columns, got {len(cells)}", file=file, key=key, line=n)
        if cells[3].lower() not in SHAPE_DIRS:
            raise DataFileError(f"dir {excerpt(cells[3])}: expected one of {', '.join(SHAPE_DIRS)}", file=file,
                                key=key, line=n)
        try:
            row = [float(c) for c in cells[:3] + cells[4:]]
        except ValueError:
            raise DataFileError(f"non-numeric entry in {excerpt(s)}", file=file, key=key, line=n) from None
        if not np.all(np.isfinite(row)):
            raise DataFileError("NaN or infinite value", file=file, key=key, line=n)
        points.append(row[:3])
        dirs.append(SHAPE_DIRS.index(cells[3].lower()))
        values.append(row[3:])
    values = np.array(values)
    zero = np.flatnonzero(~np.any(values != 0, axis=0))
    if zero.size:
        raise DataFileError(f"mode column {excerpt(header[4 + zero[0]])} is zero at every point", file=file, key=key,
                            line=head_line)
    return ShapeData(file, key, 1e-3 * np.array(points), np.array(dirs), values, np.array([n for n, _ in body]))


def _modal_csv(file):
    header, rows = _csv(file, None)
    if header[:1] != ["f_hz"] or not (1 <= len(header) <= 3) or not set(header[1:]) <= {"zeta", "sigma"}:
        raise DataFileError(f"expected header f_hz[,zeta][,sigma], got {excerpt(','.join(header))}", file=file,
                            line=1)
    cols = {h: rows[:, i] for i, h in enumerate(header)}
    return cols["f_hz"], cols.get("zeta"), cols.get("sigma")


def _csv(file, first):
    """(header, rows) of a numeric CSV; comments start with '#'."""
    lines = _lines(file)
    header = [c.strip().lower() for c in lines[0][1].split(",")]
    if first is not None and header[:1] != [first]:
        raise DataFileError(f"expected the first column {first!r}, got {excerpt(header[0])}", file=file,
                            line=lines[0][0])
    rows = []
    for n, s in lines[1:]:
        cells = s.split(",")
        if len(cells) != len(header):
            raise DataFileError(f"expected {len(header)} columns, got {len(cells)}", file=file, line=n)
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise DataFileError(f"non-numeric entry in {excerpt(s)}", file=file, line=n) from None
    if not rows:
        raise DataFileError("a header but no data rows", file=file)
    rows = np.array(rows)
    if not np.all(np.isfinite(rows)):
        raise DataFileError("NaN or infinite value", file=file)
    return header, rows


def _lines(file):
    """(line number, text) of the non-empty lines of a text file that are not comments ('#')."""
    lines = [(n, s.strip()) for n, s in enumerate(read_text(file, "data file", DataFileError).splitlines(), 1)]
    lines = [(n, s) for n, s in lines if s and not s.startswith("#")]
    if not lines:
        raise DataFileError("empty file", file=file)
    return lines


def _frf(entry, src, where) -> FrfData:
    from avc.io.frf import frd_arrays, read_frf
    path = src.path
    kind = entry.get("kind", "voltage")
    if not isinstance(kind, str) or kind not in FRF_KINDS:
        raise DataFileError(f"kind {excerpt(kind)}: expected one of {', '.join(FRF_KINDS)}", file=path, key=f"{where}.kind")
    default_in, default_out = ("actuator", "sensor") if kind == "voltage" else ("base_z", None)
    inp, out = entry.get("input", default_in), entry.get("output", default_out)
    if not isinstance(inp, str):
        raise DataFileError(f"expected an input channel (string), got {excerpt(repr(inp))}", file=path,
                            key=f"{where}.input")
    if not isinstance(out, str):
        raise DataFileError("expected output = '<probe>_u<axis>' for a base -> tip FRF", file=path,
                            key=f"{where}.output")
    if kind == "voltage" and entry.get("electrodes", "as_wired") != "as_wired":
        raise DataFileError("an actuator -> sensor FRF is measured as wired (the actuator driven, the sensor "
                            "read): electrodes must be 'as_wired'", file=path, key=f"{where}.electrodes")
    file = _data_file(entry, src, where)
    freq, H = frd_arrays(read_frf(file))
    if freq.size < 8:
        raise DataFileError(f"an FRF needs at least 8 frequencies, got {freq.size}", file=path, key=f"{where}.file")
    return FrfData(entry.get("name", where), kind, inp, out, freq, H, file,
                   entry.get("source", ""), _condition(entry, path, where))


def _time(entry, src, where) -> TimeData:
    path = src.path
    file = _data_file(entry, src, where)
    header, rows = _csv(file, "time_s")
    if len(header) < 2:
        raise DataFileError("expected time_s and at least one channel column", file=file, line=1)
    channels = entry.get("channels", header[1:])
    if (not isinstance(channels, list) or not channels or not all(isinstance(c, str) for c in channels)):
        raise DataFileError(f"expected a non-empty list of channel names (strings), got "
                            f"{excerpt(repr(channels))}", file=path, key=f"{where}.channels")
    missing = [c for c in channels if c not in header[1:]]
    if missing:
        raise DataFileError(f"channel {excerpt(missing[0])} not among the columns "
                            f"{', '.join(map(excerpt, header[1:]))}", file=path, key=f"{where}.channels")
    t = rows[:, 0]
    if np.any(np.diff(t) <= 0):
        raise DataFileError("time_s must increase", file=file)
    return TimeData(entry.get("name", where), t, {c: rows[:, header.index(c)] for c in channels}, file)


def model_channels(raw_model: dict) -> tuple[set, set, set]:
    """(actuator electrodes, sensor electrodes, probes) of a raw model dict."""
    el = raw_model.get("electrodes", [])
    return ({e["name"] for e in el if e.get("role", "actuator") == "actuator"},
            {e["name"] for e in el if e.get("role") == "sensor"},
            {p["name"] for p in raw_model.get("probes", [])})


def check_channels(manifest: Manifest, raw_model: dict, model_path) -> None:
    """Every FRF's input and output must exist in the model; DataFileError naming the key otherwise."""
    actuators, sensors, probes = model_channels(raw_model)
    for proto in manifest.prototypes:
        for i, frf in enumerate(proto.frf):
            key = f"prototype.{proto.name}.frf[{i}]"
            if frf.kind == "voltage":
                ok_in, ok_out = frf.input in actuators, frf.output in sensors
                want_in, want_out = sorted(actuators), sorted(sensors)
            else:
                ok_in = frf.input in ("base_x", "base_y", "base_z")
                name, _, comp = frf.output.rpartition("_")
                letter = "u" if frf.kind == "displacement" else "v"
                ok_out = name in probes and len(comp) == 2 and comp[0] == letter and comp[1] in "xyz"
                want_in = ["base_x", "base_y", "base_z"]
                want_out = [f"{p}_{letter}<x|y|z>" for p in sorted(probes)]
            if not ok_in:
                raise DataFileError(f"channel {excerpt(frf.input)}: model {str(model_path)!r} has no such input; "
                                    f"expected one of {', '.join(want_in) or 'none'}", file=manifest.path,
                                    key=f"{key}.input")
            if not ok_out:
                raise DataFileError(f"channel {excerpt(frf.output)}: model {str(model_path)!r} has no such output; "
                                    f"expected one of {', '.join(want_out) or 'none'}", file=manifest.path,
                                    key=f"{key}.output")

