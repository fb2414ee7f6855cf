"""Model files (TOML): schema, validation, ``--set`` overrides.

:func:`load_model` returns a plain, validated specification: nested dicts and
lists with every key present (defaults filled) and every quantity in SI
units under its base name (``thickness_mm = 0.5`` becomes
``thickness = 0.0005``).  Errors are :class:`~avc.errors.ModelFileError`
naming the file, the dotted key and, where it can be found, the line.
"""

from __future__ import annotations

import copy
import re
import tomllib
from pathlib import Path

from avc.errors import ModelFileError
from avc.io.schema import PHYSICAL, SI_NAME, UNITS, Array, Key, MapOf, Table, Validator, markdown

FIELD_NAMES = ("ux", "uy", "uz", "phi")

_ISOTROPIC = Table({
    "type": Key("str", "Material model.", default="isotropic", choices=("isotropic",)),
    "E": Key("float", "Young's modulus.", dim="stress", exclusive_minimum=0),
    "nu": Key("float", "Poisson's ratio (-1 < nu < 0.5).", minimum=-0.999, maximum=0.4999),
    "rho": Key("float", "Density.", dim="density", exclusive_minimum=0),
}, doc="Isotropic elastic material (thesis eq. 2.18).")

_ORTHOTROPIC = Table({
    "type": Key("str", "Material model.", choices=("orthotropic",)),
    **{k: Key("float", f"Young's modulus {k[1]}.", dim="stress", exclusive_minimum=0) for k in ("E1", "E2", "E3")},
    **{k: Key("float", f"Shear modulus {k[1:]}.", dim="stress", exclusive_minimum=0) for k in ("G12", "G13", "G23")},
    **{k: Key("float", f"Poisson's ratio {k[2:]} (-eps_j / eps_i under sigma_i).") for k in ("nu12", "nu13", "nu23")},
    "rho": Key("float", "Density.", dim="density", exclusive_minimum=0),
    "angle": Key("float", "Rotation of the material axes about z (counter-clockwise).", dim="angle", default=0.0),
}, doc="Orthotropic elastic material given by engineering constants in its own axes 1, 2, 3 "
       "(aligned with x, y, z before the rotation by `angle`).")

_PIEZO = Table({
    "type": Key("str", "Material model.", choices=("piezoelectric",)),
    **{k: Key("float", f"Elastic stiffness {k} at constant electric field (material axes, 3 = poling).",
              dim="stress", exclusive_minimum=0 if k in ("c11", "c33", "c44") else None)
       for k in ("c11", "c12", "c13", "c33", "c44")},
    **{k: Key("float", f"Elastic stiffness {k} (default: transverse isotropy, {d}).", dim="stress", default=None)
       for k, d in (("c22", "c11"), ("c23", "c13"), ("c55", "c44"), ("c66", "(c11 - c12)/2"))},
    **{k: Key("float", f"Piezoelectric stress constant {k}.", dim="charge_density") for k in ("e31", "e33", "e15")},
    **{k: Key("float", f"Piezoelectric stress constant {k} (default {d}).", dim="charge_density", default=None)
       for k, d in (("e32", "e31"), ("e24", "e15"))},
    "eps11": Key("float", "Permittivity at constant strain, in-plane.", dim="permittivity", exclusive_minimum=0),
    "eps33": Key("float", "Permittivity at constant strain, along the poling axis.", dim="permittivity",
                 exclusive_minimum=0),
    "eps22": Key("float", "Permittivity eps22 (default eps11).", dim="permittivity", default=None),
    "rho": Key("float", "Density.", dim="density", exclusive_minimum=0),
    "poling": Key("str", "Global direction of the poling (material 3) axis.", default="+z",
                  choices=("+x", "-x", "+y", "-y", "+z", "-z")),
}, doc="Piezoelectric material: c^E, e and eps^S in the material frame (3 = poling axis).")

_MATERIAL_TYPES = {"isotropic": _ISOTROPIC, "orthotropic": _ORTHOTROPIC, "piezoelectric": _PIEZO}


def _material_schema(raw, path, err):
    kind = raw.get("type", "isotropic") if isinstance(raw, dict) else None
    if kind not in _MATERIAL_TYPES:
        err(f"expected type one of {', '.join(map(repr, _MATERIAL_TYPES))}, got {kind!r}", f"{path}.type")
    return _MATERIAL_TYPES[kind]


_ELEMENTS = ("L3", "L4", "L6", "L9", "L16")

_REGION = Table({
    "name": Key("str", "Region name (reported in errors and exports).", default=""),
    "material": Key("str", "Material name (a key of [materials])."),
    "x": Key("pair", "Extent along x, [start, end].", dim="length"),
    "z": Key("pair", "Extent along z, [start, end].", dim="length"),
    "y": Key("pair", "Extent along the beam; default the whole beam.", dim="length", default=None),
    "nx": Key("int", "Section elements along x.", default=1, minimum=1),
    "nz": Key("int", "Section elements along z.", default=1, minimum=1),
    "element": Key("str", "Section element type (default `section.element`).", default=None, choices=_ELEMENTS),
}, doc="A rectangular region of the cross-section, meshed into nx by nz elements of one material.")

_LAYER = Table({
    "name": Key("str", "Layer name; electrodes and `geometry.datum` refer to it."),
    "material": Key("str", "Material name (a key of [materials])."),
    "thickness": Key("float", "Thickness (layers stack upwards in z in file order).", dim="length",
                     exclusive_minimum=0),
    "x": Key("pair", "Extent along x; default [geometry.x0, geometry.x0 + geometry.width].", dim="length",
             default=None),
    "y": Key("pair", "Extent along the beam; default the whole beam.", dim="length", default=None),
    "nx": Key("int", "Section elements along x (default `section.nx`).", default=None, minimum=1),
    "nz": Key("int", "Section elements through the thickness.", default=1, minimum=1),
    "element": Key("str", "Section element type (default `section.element`).", default=None, choices=_ELEMENTS),
}, doc="A layer of a laminate: a region whose z extent follows from the thicknesses of the layers below.")

_WHERE = Table({
    "x": Key("scalar_or_floats", "x coordinate(s) selected.", dim="length", default=None),
    "y": Key("scalar_or_floats", "y coordinate(s) selected.", dim="length", default=None),
    "z": Key("scalar_or_floats", "z coordinate(s) selected.", dim="length", default=None),
}, doc="Node selection: nodes whose coordinates equal one of the given values on every axis given "
       "(a plane, a line or a point set).")

_BC = Table({
    "type": Key("str", "`fixed`: the selected fields are zero; `prescribed`: they take `value`; `spring`: "
                       "an elastic foundation of `stiffness` per unit area on a cross-section plane (select it "
                       "with `y` only), e.g. a compliant clamp.",
                default="fixed", choices=("fixed", "prescribed", "spring")),
    "where": _WHERE,
    "fields": Key("strs", "Fields constrained.", default=["ux", "uy", "uz"], choices=FIELD_NAMES),
    "value": Key("float", "Prescribed value (m for displacements, V for the potential).", default=0.0,
                 minimum=-1e6, maximum=1e6),
    "stiffness": Key("float", "Spring stiffness per unit area of the plane, N/m^3 (type `spring`).", default=0.0,
                     minimum=0.0, maximum=1e20),
    "tol": Key("float", "Coordinate matching tolerance.", dim="length", default=1e-9, exclusive_minimum=0,
               physical=False),
}, doc="Boundary condition on a set of nodes. Constrained DOFs are eliminated exactly.")

_LOAD = Table({
    "type": Key("str", "Load type.", default="point", choices=("point",)),
    "at": Key("vec3", "Point of application [x, y, z].", dim="length"),
    "force": Key("vec3", "Force [Fx, Fy, Fz].", dim="force"),
}, doc="A point load, distributed to the DOFs by the shape and expansion functions at the point.")

_ELECTRODE = Table({
    "name": Key("str", "Electrode name, used by --volts and in outputs.", pattern=r"[A-Za-z0-9_]+"),
    "layer": Key("str", "The layer (or section region) whose face is electroded."),
    "face": Key("str", "Which face of the layer: `top` (largest z) or `bottom`.", choices=("top", "bottom")),
    "role": Key("str", "`actuator`: driven by a voltage input (grounded when not driven); `sensor`: floating, "
                       "its voltage is an output; `ground`: always 0 V.", default="sensor",
                choices=("actuator", "sensor", "ground")),
}, doc="An electroded face: one equipotential carried by one electric DOF (Section 2.2.6).")

_MASS = Table({
    "at": Key("vec3", "Point [x, y, z] of the added mass.", dim="length"),
    "mass": Key("float", "Mass, kg (a wire, a reflective tape, an accelerometer).", exclusive_minimum=0,
                maximum=1e6),
}, doc="A point mass added to the mass matrix through the shape and expansion functions at the point.")

_PROBE = Table({
    "name": Key("str", "Probe name, used in reports and JSON.", pattern=r"[A-Za-z0-9_]+"),
    "at": Key("vec3", "Point [x, y, z] whose displacements are reported.", dim="length"),
}, doc="A named point whose displacements (and potential, in piezo regions) are reported.")


def _beam_check(beam, path, err):
    if beam["breaks"] is None and (beam["length"] is None or beam["elements"] is None):
        err("give either `breaks` or both `length` and `elements`", path)
    if beam["breaks"] is not None:
        b = beam["breaks"]
        if len(b) < 2 or any(b2 - b1 < PHYSICAL["length"][0] for b1, b2 in zip(b, b[1:])):
            err(f"breaks must be at least two increasing coordinates, {PHYSICAL['length'][0]:g} m apart "
                "or more", f"{path}.breaks")


def _section_check(section, path, err):
    try:
        from avc.cuf.expansions import parse_expansion
        parse_expansion(section["expansion"])
    except ValueError as exc:
        err(f"{exc}, got {section['expansion']!r}", f"{path}.expansion")


SCHEMA = Table({
    "model": Table({
        "name": Key("str", "Model name (default: the file name).", default=None),
        "description": Key("str", "Free text.", default=""),
    }, doc="Identification of the model."),
    "materials": MapOf(_material_schema, doc="Materials by name.", min_items=1, variants=_MATERIAL_TYPES),
    "geometry": Table({
        "width": Key("float", "Width (x extent) of the layers.", dim="length", default=None, exclusive_minimum=0),
        "x0": Key("float", "x of the layers' left edge.", dim="length", default=0.0),
        "datum": Key("str", "Layer whose mid-plane is z = 0 (default: z = 0 at the bottom of the first layer).",
                     default=""),
    }, doc="Laminate geometry, used by [[layers]]."),
    "beam": Table({
        "length": Key("float", "Beam length along y (with `elements`).", dim="length", default=None,
                      exclusive_minimum=0),
        "elements": Key("int", "Number of equal beam elements (with `length`).", default=None, minimum=1),
        "breaks": Key("floats", "Element boundaries along y, increasing (instead of length/elements).",
                      dim="length", default=None),
        "element": Key("str", "Beam element: Lagrange along y with 2, 3 or 4 nodes.", default="B4",
                       choices=("B2", "B3", "B4")),
        "integration": Key("str", "Gauss rule along the beam: `full` (n points, exact) or `reduced` (n - 1).",
                           default="full", choices=("full", "reduced")),
    }, doc="Beam mesh along the y axis (starting at y = 0 unless `breaks` say otherwise).",
        required=True, validator=_beam_check),
    "section": Table({
        "expansion": Key("str", "Cross-section expansion: `LE` (Lagrange) or `TE<N>` (Taylor of order N >= 1).",
                         default="LE"),
        "element": Key("str", "Default section element type.", default="L9", choices=_ELEMENTS),
        "nx": Key("int", "Default number of section elements across the width of a layer.", default=1,
                  minimum=1),
        "regions": Array(_REGION, doc="rectangular regions of the section"),
    }, doc="Cross-section: expansion and mesh.", validator=_section_check),
    "layers": Array(_LAYER, doc="laminate layers, bottom to top"),
    "bc": Array(_BC, doc="boundary conditions"),
    "loads": Array(_LOAD, doc="loads"),
    "masses": Array(_MASS, doc="added point masses"),
    "electrodes": Array(_ELECTRODE, doc="electroded faces of piezoelectric layers"),
    "probes": Array(_PROBE, doc="named output points"),
    "modal": Table({
        "modes": Key("int", "Number of modes computed by `avc modal` and `avc run`.", default=10, minimum=1),
    }, doc="Modal analysis settings."),
})


def reference_markdown() -> str:
    """The model-file key reference (the body of ``docs/model-files.md``)."""
    return markdown(SCHEMA)


def load_model(path, overrides=()) -> dict:
    """Read, override and validate a model file.

    Parameters
    ----------
    path : str or Path
        TOML model file.
    overrides : sequence of (dotted_key, value)
        Applied to the raw file before validation (``--set`` on the command line).
        A unit-suffixed override (``thickness_mm``) replaces the key in any unit.
    """
    from avc.io.files import read_text
    text = read_text(path, "model file", ModelFileError)
    path = Path(path)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise ModelFileError(f"not valid TOML: {exc}", file=path,
                             line=int(m.group(1)) if m else None) from None
    except RecursionError:
        raise ModelFileError("not valid TOML: arrays or tables nested too deeply", file=path) from None
    return validate_model(raw, file=path, text=text, overrides=overrides)


def validate_model(raw: dict, file=None, text: str | None = None, overrides=()) -> dict:
    """Validate an already parsed model (see :func:`load_model`)."""
    raw = copy.deepcopy(raw)
    for key, value in overrides:
        _apply_override(raw, key, value, file)

    overridden = [k for k, _v in overrides]

    def err(msg, key):
        if any(key == k or key.startswith(k + ".") or k.startswith(key + ".") for k in overridden):
            raise ModelFileError(msg, file=file, key=f"{key} (from --set)")
        line = _find_line(text, key) if text else None
        raise ModelFileError(msg, file=file, key=key, line=line)

    from avc.io import limits
    for group, name in (("section", "regions"), ("layers", "regions"), ("bc", "items"), ("loads", "items"),
                        ("masses", "items"), ("electrodes", "items"), ("probes", "items")):
        items = raw.get(group, [])
        items = items.get("regions", []) if group == "section" and isinstance(items, dict) else items
        if isinstance(items, list):
            limits.check(name, len(items), f"the model's {group}", file=file,
                         key=f"{group}.regions" if group == "section" else group)
    spec = Validator(err).table(raw, SCHEMA, "")
    if spec["model"]["name"] is None:
        spec["model"]["name"] = Path(file).stem if file else "model"
    _cross_check(spec, err)
    spec["_file"] = str(file) if file else None
    return spec


def _cross_check(spec, err):
    mats = spec["materials"]

    def material(item, key):
        if item["material"] not in mats:
            err(f"unknown material {item['material']!r}; defined: {', '.join(mats)}", f"{key}.material")

    def unique(items, group, what):
        seen = set()
        for i, item in enumerate(items):
            if item["name"] in seen:
                err(f"duplicate {what} name {item['name']!r}", f"{group}.{i}.name")
            seen.add(item["name"])
        return seen

    for i, r in enumerate(spec["section"]["regions"]):
        material(r, f"section.regions.{i}")
    names = unique(spec["layers"], "layers", "layer")
    for i, layer in enumerate(spec["layers"]):
        material(layer, f"layers.{i}")
        if layer["x"] is None and spec["geometry"]["width"] is None:
            err("a layer without `x` needs geometry.width", f"layers.{i}.x")
    if spec["geometry"]["datum"] and spec["geometry"]["datum"] not in names:
        err(f"no layer named {spec['geometry']['datum']!r}", "geometry.datum")
    if not spec["section"]["regions"] and not spec["layers"]:
        err("the section has no elements: give [[section.regions]] or [[layers]]", "section.regions")
    region_names = names | {r["name"] for r in spec["section"]["regions"] if r["name"]}
    unique(spec["electrodes"], "electrodes", "electrode")
    for i, el in enumerate(spec["electrodes"]):
        if el["layer"] not in region_names:
            err(f"no layer or region named {el['layer']!r}", f"electrodes.{i}.layer")
    unique(spec["probes"], "probes", "probe")
    for i, bc in enumerate(spec["bc"]):
        if all(bc["where"][a] is None for a in "xyz"):
            err("select nodes with at least one of x, y, z", f"bc.{i}.where")
        if bc["type"] == "spring":
            w = bc["where"]
            if w["x"] is not None or w["z"] is not None or isinstance(w["y"], list):
                err("a spring acts on one cross-section plane: give `where = { y = ... }` only", f"bc.{i}.where")
            if "phi" in bc["fields"]:
                err("springs act on displacement fields only", f"bc.{i}.fields")


def _apply_override(raw, key, value, file):
    parts = key.split(".")
    node = raw
    for n, part in enumerate(parts[:-1]):
        where = ".".join(parts[:n + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ModelFileError(f"no entry {part!r} in this array (it has {len(node)})", file=file,
                                     key=f"--set {where}")
            node = node[int(part)]
        elif isinstance(node, dict):
            node = node.setdefault(part, {})
        else:
            raise ModelFileError("cannot set a key inside a value", file=file, key=f"--set {where}")
    last = parts[-1]
    if not isinstance(node, dict):
        raise ModelFileError("cannot set this key", file=file, key=f"--set {key}")
    base = unit_base(last)
    for k in list(node):
        if k != last and unit_base(k) == base:
            del node[k]
    node[last] = value


_SUFFIX = re.compile("_(" + "|".join(sorted({s for table in UNITS.values() for s in table if s}, key=len,
                                              reverse=True)) + ")$")


def unit_base(key: str) -> str:
    """The base name of a possibly unit-suffixed key: ``thickness_mm`` -> ``thickness``."""
    return _SUFFIX.sub("", key)


def _find_line(text: str, key: str):
    """Best-effort line number of a dotted key (``section.regions.2.nx``) in TOML text."""
    parts = key.split(".")
    lines = text.splitlines()
    table: list[str] = []
    counts: dict[str, int] = {}
    best = None
    for n, line in enumerate(lines, start=1):
        s = line.split("#", 1)[0].strip()
        m = re.fullmatch(r"\[\[\s*([^\]]+?)\s*\]\]", s)
        if m:
            name = m.group(1)
            counts[name] = counts.get(name, -1) + 1
            table = name.split(".") + [str(counts[name])]
            if _matches(table, parts) and len(table) == len(parts):
                best = n
            continue
        m = re.fullmatch(r"\[\s*([^\]]+?)\s*\]", s)
        if m:
            table = m.group(1).split(".")
            if table == parts:
                best = n
            continue
        m = re.match(r"([A-Za-z0-9_\-\"]+)\s*=", s)
        if m:
            full = table + [m.group(1).strip('"')]
            if full == parts:
                return n
            if len(parts) > len(full) - 1 and full[:len(parts)] == parts[:len(full)] and best is None:
                best = n
    return best


def _matches(table, parts):
    return table == parts[:len(table)]


def markdown_reference_page() -> str:
    head = ("# Model files\n\nA model is a TOML file. Quantities are SI unless the key names its unit "
            "(`thickness_mm`); each key below lists the spellings it accepts. Every command accepts "
            "`--set KEY=VALUE` to override any key (dotted path; array entries by 0-based index, e.g. "
            "`--set section.expansion=TE8`, `--set layers.1.thickness_mm=1.03`). Bad files give one "
            "line naming the file, line and key, and exit status 2.\n\n"
            "This page is generated from the schema in `avc/io/model.py` "
            "(`python -m avc.io.model > docs/model-files.md`); a test checks it is current.\n\n"
            "Every quantity must also lie in the plausible range of its dimension (after conversion to "
            "SI; 0 is allowed where the key allows it): a value outside is a typo or a unit mistake that "
            "would only end in a singular or overflowing matrix, and is refused with the key named.\n\n"
            "| dimension | smallest non-zero magnitude | largest magnitude |\n|---|---|---|\n"
            + "".join(f"| {dim.replace('_', ' ')} | {lo:g} {SI_NAME[dim]} | {hi:g} {SI_NAME[dim]} |\n"
                      for dim, (lo, hi) in PHYSICAL.items())
            + "\nThe size of a model (DOFs, matrix entries, section elements) is checked before meshing "
            "against the limits of `docs/limits.md`.\n\n" + _SECTIONS_AND_NODES)
    return head + reference_markdown() + "\n"


_SECTIONS_AND_NODES = """\
## Sections, regions and what `nodes` counts

The cross-section is a set of rectangular regions (`[[section.regions]]`, or the `[[layers]]` of a
laminate), each meshed into `nx` by `nz` cells of one material (a section element holds one
material: thesis Section 2.2.6).

* **Lagrange expansion (`expansion = "LE"`)**: the cells are the LE elements (`L4`, `L9`, ...). Their
  nodes are points of the section, merged where cells meet; the displacement is interpolated between
  them, so `nx`/`nz` refine the kinematics.
* **Taylor expansion (`expansion = "TE<N>"`)**: the displacement over the *whole* section is one
  polynomial of order `N` in `x` and `z` ((N + 1)(N + 2)/2 terms per field, thesis Section 2.2.4). The
  regions and their cells are then only **integration domains**: each cell is integrated with its own
  Gauss rule (`N + 1` points per direction) and its own material, and the integrals are summed. Refining
  `nx`/`nz` changes how accurately a section with several materials is integrated, not the kinematics;
  a region's boundary is where the material changes. A Taylor section has no section nodes, so boundary
  conditions and probes select whole beam planes (`y` only).

The `nodes` of `avc modal --json`, `avc static --json`, `results.json` (step `build`) and the exports
are the CUF nodes: pairs (beam node, section point) for LE, (beam node, expansion term) for TE. A
region that covers only part of the beam (`y`) adds its section points only at the beam nodes it
spans, so `nodes` is at most beam nodes x section points (thesis plate: 23 beam nodes of 11 B3
elements; 1573 nodes, the patches covering 8-68 mm). `dofs` is 3 displacements per node plus one
electric potential per node of a piezoelectric cell (node-dependent kinematics, Section 2.2.6), counted
before the constraints are removed (thesis plate: 5733 DOFs, 5278 of them free).
"""


if __name__ == "__main__":  # pragma: no cover
    print(markdown_reference_page(), end="")
