"""A small declarative schema for TOML model files.

Each key is declared once with its kind, SI unit, default and documentation;
the same declaration validates a file (with errors naming file, key and
line), fills defaults, converts unit-suffixed keys (``length_mm``) to SI, and
writes the model-file reference in ``docs/model-files.md``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

REQUIRED = object()

#: Accepted unit suffixes per dimension: suffix -> factor to SI ("" = the SI key itself).
UNITS = {
    "length": {"": 1.0, "mm": 1e-3, "um": 1e-6},
    "stress": {"": 1.0, "GPa": 1e9, "MPa": 1e6},
    "density": {"": 1.0, "kg_m3": 1.0, "g_cm3": 1e3},
    "permittivity": {"": 1.0, "F_m": 1.0, "nF_m": 1e-9},
    "charge_density": {"": 1.0, "C_m2": 1.0},
    "angle": {"deg": math.pi / 180, "": 1.0},
    "force": {"": 1.0, "N": 1.0},
    "voltage": {"": 1.0, "V": 1.0},
    "frequency": {"hz": 1.0, "": 1.0},
}
#: Physically plausible magnitudes per dimension, in SI: (smallest non-zero, largest).  A value
#: outside them is a typo or a unit mistake (a thickness of 1e-300 m, a modulus that overflows)
#: that would only end in a singular or overflowing matrix; documented in docs/model-files.md.
PHYSICAL = {
    "length": (1e-9, 1e4),
    "stress": (1.0, 1e13),
    "density": (1e-3, 1e5),
    "permittivity": (1e-15, 1e-3),
    "charge_density": (1e-12, 1e4),
    "angle": (0.0, 1e4),
    "force": (0.0, 1e15),
    "voltage": (0.0, 1e9),
    "frequency": (0.0, 1e12),
}
SI_NAME = {"length": "m", "stress": "Pa", "density": "kg/m^3", "permittivity": "F/m",
           "charge_density": "C/m^2", "angle": "rad", "force": "N", "voltage": "V",
           "frequency": "Hz", None: ""}


@dataclass
class Key:
    """A scalar or list key.

    kind: float, int, str, bool, floats (list), pair (2 floats, increasing),
    vec3 (3 floats), strs (list of str), scalar_or_floats.
    """

    kind: str
    doc: str
    dim: str | None = None
    default: object = REQUIRED
    choices: tuple | None = None
    minimum: float | None = None
    exclusive_minimum: float | None = None
    maximum: float | None = None
    pattern: str | None = None
    physical: bool = True      # check the dimension's plausible range (PHYSICAL)


@dataclass
class Table:
    keys: dict
    doc: str = ""
    required: bool = False
    validator: object = None   # fn(value_dict, path, err) -> None


@dataclass
class Array:
    """An array of tables ``[[name]]``."""

    item: Table
    doc: str = ""
    min_items: int = 0


@dataclass
class MapOf:
    """A table of named sub-tables ``[name.NAME]``; ``select`` picks the schema from the item."""

    item: object       # Table or callable(raw_item) -> Table
    doc: str = ""
    min_items: int = 0
    variants: dict = field(default_factory=dict)  # documentation: variant -> Table


class Validator:
    """Validate a raw TOML dict against a schema; raise errors through ``err(msg, path)``."""

    def __init__(self, err):
        self.err = err

    def table(self, raw, schema: Table, path: str) -> dict:
        if not isinstance(raw, dict):
            self.err(f"expected a table, got {type(raw).__name__}", path)
        out = {}
        consumed = set()
        for name, spec in schema.keys.items():
            sub = f"{path}.{name}" if path else name
            if isinstance(spec, Key):
                present = self._present_variants(raw, name, spec)
                if len(present) > 1:
                    self.err(f"given more than once as {', '.join(present)}: keep one", sub)
                if present:
                    k = present[0]
                    consumed.add(k)
                    suffix = k[len(name) + 1:] if k != name else ""
                    out[name] = self.scalar(raw[k], spec, f"{path}.{k}" if path else k, suffix)
                elif spec.default is REQUIRED:
                    self.err(f"missing required key ({self._describe(spec, name)})", sub)
                else:
                    out[name] = spec.default
            else:
                if name in raw:
                    consumed.add(name)
                    out[name] = self.node(raw[name], spec, sub)
                elif isinstance(spec, Table) and spec.required:
                    self.err("missing required table", sub)
                elif isinstance(spec, Table):
                    out[name] = self.table({}, spec, sub)
                elif isinstance(spec, (Array, MapOf)):
                    if spec.min_items:
                        self.err(f"needs at least {spec.min_items} entr{'y' if spec.min_items == 1 else 'ies'}", sub)
                    out[name] = [] if isinstance(spec, Array) else {}
        unknown = [k for k in raw if k not in consumed]
        if unknown:
            k = unknown[0]
            self.err(f"unknown key; expected one of: {', '.join(self._names(schema))}",
                     f"{path}.{k}" if path else k)
        if schema.validator is not None:
            schema.validator(out, path, self.err)
        return out

    def node(self, raw, spec, path):
        if isinstance(spec, Table):
            return self.table(raw, spec, path)
        if isinstance(spec, Array):
            if not isinstance(raw, list) or not all(isinstance(r, dict) for r in raw):
                self.err("expected an array of tables ([[...]])", path)
            if len(raw) < spec.min_items:
                self.err(f"needs at least {spec.min_items} entries", path)
            return [self.table(r, spec.item, f"{path}.{i}") for i, r in enumerate(raw)]
        if isinstance(spec, MapOf):
            if not isinstance(raw, dict):
                self.err("expected a table of named tables", path)
            if len(raw) < spec.min_items:
                self.err(f"needs at least {spec.min_items} entries", path)
            out = {}
            for name, item in raw.items():
                schema = spec.item(item, f"{path}.{name}", self.err) if callable(spec.item) else spec.item
                out[name] = self.table(item, schema, f"{path}.{name}")
            return out
        raise TypeError(spec)

    @staticmethod
    def _present_variants(raw, name, spec):
        suffixes = UNITS[spec.dim] if spec.dim else {"": 1.0}
        return [(name if s == "" else f"{name}_{s}") for s in suffixes
                if (name if s == "" else f"{name}_{s}") in raw]

    @staticmethod
    def _names(schema):
        names = []
        for name, spec in schema.keys.items():
            if isinstance(spec, Key) and spec.dim:
                names.extend(name if s == "" else f"{name}_{s}" for s in UNITS[spec.dim])
            else:
                names.append(name)
        return names

    @staticmethod
    def _describe(spec, name):
        if spec.dim:
            return "as " + " or ".join(
                (name if s == "" else f"{name}_{s}") + (f" [{SI_NAME[spec.dim]}]" if s == "" else "")
                for s in UNITS[spec.dim])
        return spec.doc

    def scalar(self, value, spec: Key, path, suffix=""):
        factor = UNITS[spec.dim][suffix] if spec.dim else 1.0
        kind = spec.kind

        def num(v, p):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                self.err(f"expected a number, got {_short(v)}", p)
            if not math.isfinite(v):
                self.err(f"expected a finite number, got {v!r}", p)
            try:
                si = float(v) * factor
            except OverflowError:
                si = math.inf
            if not math.isfinite(si):
                self.err(f"{v!r} {suffix} overflows after conversion to {SI_NAME[spec.dim]}", p)
            if spec.dim in PHYSICAL and spec.physical and si != 0:
                low, high = PHYSICAL[spec.dim]
                if not low <= abs(si) <= high:
                    self.err(f"{v!r}{' ' + suffix if suffix else ''} is outside the plausible range "
                             f"of a {spec.dim.replace('_', ' ')}: |value| from {low:g} to {high:g} "
                             f"{SI_NAME[spec.dim]} (or 0)", p)
            return si

        def check_range(v, p):
            # bounds are in SI units, as the value is after conversion
            if spec.minimum is not None and v < spec.minimum:
                self.err(f"must be >= {spec.minimum:g} {SI_NAME[spec.dim]}, got {_short(value)}", p)
            if spec.exclusive_minimum is not None and v <= spec.exclusive_minimum:
                self.err(f"must be > {spec.exclusive_minimum:g} {SI_NAME[spec.dim]}, got {_short(value)}", p)
            if spec.maximum is not None and v > spec.maximum:
                self.err(f"must be <= {spec.maximum:g} {SI_NAME[spec.dim]}, got {_short(value)}", p)
            return v

        if kind == "float":
            return check_range(num(value, path), path)
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                self.err(f"expected an integer, got {_short(value)}", path)
            return int(check_range(value, path))
        if kind == "bool":
            if not isinstance(value, bool):
                self.err(f"expected true or false, got {_short(value)}", path)
            return value
        if kind == "str":
            if not isinstance(value, str):
                self.err(f"expected a string, got {_short(value)}", path)
            if spec.choices and value not in spec.choices:
                self.err(f"expected one of {', '.join(map(repr, spec.choices))}, got {_short(value)}", path)
            if spec.pattern and not re.fullmatch(spec.pattern, value):
                self.err(f"{_short(value)} is not of the expected form ({spec.doc})", path)
            return value
        if kind == "strs":
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                self.err("expected a list of strings", path)
            if spec.choices:
                for v in value:
                    if v not in spec.choices:
                        self.err(f"expected items among {', '.join(map(repr, spec.choices))}, got {_short(v)}", path)
            return list(value)
        if kind == "scalar_or_floats":
            if isinstance(value, list):
                return [check_range(num(v, path), path) for v in value]
            return check_range(num(value, path), path)
        if kind in ("floats", "pair", "vec3"):
            if not isinstance(value, list):
                self.err(f"expected a list of numbers, got {_short(value)}", path)
            vals = [check_range(num(v, path), path) for v in value]
            if kind == "pair":
                if len(vals) != 2 or not vals[0] < vals[1]:
                    self.err(f"expected [start, end] with start < end, got {_short(value)}", path)
                if spec.dim in PHYSICAL and spec.physical and vals[1] - vals[0] < PHYSICAL[spec.dim][0]:
                    self.err(f"the extent {_short(value)} is below {PHYSICAL[spec.dim][0]:g} "
                             f"{SI_NAME[spec.dim]}", path)
            if kind == "vec3" and len(vals) != 3:
                self.err(f"expected [x, y, z], got {_short(value)}", path)
            return vals
        raise TypeError(kind)


def _short(value, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters (a value may be a whole array or a long text)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def markdown(schema: Table, title_path: str = "") -> str:
    """The reference documentation of a schema, one table per section."""
    lines: list[str] = []
    _md_table(schema, title_path, lines)
    return "\n".join(lines)


def _md_table(schema: Table, path: str, lines: list[str], header: str | None = None):
    keys = [(n, s) for n, s in schema.keys.items() if isinstance(s, Key)]
    if keys:
        lines.append(f"\n### `{header or path or '(top level)'}`\n")
        if schema.doc:
            lines.append(schema.doc + "\n")
        lines.append("| key | unit (accepted spellings) | default | meaning |")
        lines.append("|---|---|---|---|")
        for name, spec in keys:
            if spec.dim:
                spell = ", ".join(f"`{name}`" + (f" [{SI_NAME[spec.dim]}]" if s == "" else "")
                                  if s == "" else f"`{name}_{s}`" for s in UNITS[spec.dim])
            else:
                spell = f"`{name}`"
            default = "required" if spec.default is REQUIRED else f"`{spec.default!r}`"
            doc = spec.doc + (f" One of {', '.join(map(repr, spec.choices))}." if spec.choices else "")
            lines.append(f"| `{name}` | {spell} | {default} | {doc} |")
    for name, spec in schema.keys.items():
        sub = f"{path}.{name}" if path else name
        if isinstance(spec, Table):
            _md_table(spec, sub, lines)
        elif isinstance(spec, Array):
            _md_table(spec.item, sub, lines, header=f"[[{sub}]]" + (f" — {spec.doc}" if spec.doc else ""))
        elif isinstance(spec, MapOf):
            if spec.variants:
                for variant, table in spec.variants.items():
                    _md_table(table, sub, lines, header=f"[{sub}.NAME] with type = \"{variant}\"")
            else:
                _md_table(spec.item, sub, lines, header=f"[{sub}.NAME]")
