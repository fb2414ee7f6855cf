"""Candidate effects: physical, bounded parameterisations of a model file.

An :class:`Effect` changes the raw (parsed, not yet validated) model dict;
:func:`apply_effects` returns the modified copy, which the FEM then assembles
as usual, so any effect a model file can express is a candidate.  Adding one
takes a few lines::

    def heavier_tape(raw, v):
        raw.setdefault("masses", []).append({"at_mm": [30, 100, 1], "mass": v["mass"]})

    register(Effect("tape", (Param("mass", 0.0, 2e-3, 0.0, unit="kg"),), heavier_tape,
                    "reflective tape near the tip"))

Parameters are bounded; a value outside its bounds is an
:class:`~avc.errors.InvalidRequestError`; a parameter left out of a values dict
takes its nominal value (``{"mass": 1e-3}`` for a tip mass at the end).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

from avc.errors import InvalidRequestError
from avc.io.model import unit_base
from avc.io.schema import UNITS


@dataclass(frozen=True)
class Param:
    """A bounded parameter; ``log`` parameters are fitted in log scale."""

    name: str
    lo: float
    hi: float
    nominal: float
    log: bool = False
    unit: str = ""

    def to_unit(self, value: float) -> float:
        """Map a value into [0, 1] (log scale for ``log`` parameters)."""
        if self.log:
            return (math.log(value) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (value - self.lo) / (self.hi - self.lo)

    def from_unit(self, u: float) -> float:
        if self.log:
            value = math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))
        else:
            value = self.lo + u * (self.hi - self.lo)
        return min(max(value, self.lo), self.hi)          # no round-off outside the bounds


@dataclass
class Effect:
    """A named candidate effect: its parameters and the change it makes to a raw model dict."""

    name: str
    params: tuple
    apply: object                  # fn(raw_model_dict, values: dict) -> None, modifies in place;
    #                                for kind "chain": fn(s, values, context) -> FRF factor (avc.gap.frf)
    doc: str = ""
    kind: str = "structure"        # "structure" (re-assembled FEM), "damping" (modal damping only), "chain"
    meta: dict = field(default_factory=dict)

    def complete(self, values: dict) -> dict:
        """``values`` with every parameter left out at its nominal value (unknown names refused)."""
        unknown = set(values) - {p.name for p in self.params}
        if unknown:
            raise InvalidRequestError(f"unknown parameter {sorted(unknown)[0]!r}; expected "
                                      f"{', '.join(p.name for p in self.params)}", key=self.name)
        return {p.name: values.get(p.name, p.nominal) for p in self.params}

    def check(self, values: dict) -> None:
        for p in self.params:
            if p.name not in values:
                raise InvalidRequestError(f"missing parameter {p.name!r}", key=f"{self.name}.{p.name}")
            v = values[p.name]
            if not (p.lo <= v <= p.hi) or not math.isfinite(v):
                raise InvalidRequestError(f"{v:g} {p.unit} is outside the physical bounds "
                                          f"[{p.lo:g}, {p.hi:g}] {p.unit}", key=f"{self.name}.{p.name}")


REGISTRY: dict[str, Effect] = {}


def register(effect: Effect) -> Effect:
    REGISTRY[effect.name] = effect
    return effect


def compatible(names) -> bool:
    """False when two of the effects ``names`` replace the same part of the model (``meta["replaces"]``:
    a uniform and a partial clamp both replace the clamp)."""
    seen = [REGISTRY[n].meta.get("replaces") for n in names]
    seen = [x for x in seen if x]
    return len(seen) == len(set(seen))


def apply_effects(raw: dict, effects) -> dict:
    """A copy of ``raw`` with every (effect, values) of ``effects`` applied, in order."""
    out = copy.deepcopy(raw)
    for effect, values in effects:
        values = effect.complete(values)
        effect.check(values)
        if effect.kind == "structure":
            effect.apply(out, values)
    return out


def build(raw: dict, effects, file=None):
    """The assembled structure of ``raw`` with the structural ``effects`` applied."""
    from avc.cuf.structure import build_structure
    from avc.io.model import validate_model
    return build_structure(validate_model(apply_effects(raw, [(e, v) for e, v in effects if e.kind == "structure"]),
                                          file=file))


# -- helpers on raw model dicts -------------------------------------------------------------------
def _mm(d: dict, key: str) -> float | list | None:
    """A length from a raw table in metres, whichever unit spelling it uses."""
    for suffix, f in UNITS["length"].items():
        name = f"{key}_{suffix}" if suffix else key
        if name in d:
            v = d[name]
            return [x * f for x in v] if isinstance(v, list) else v * f
    return None


def _set_length(d: dict, key: str, value) -> None:
    """Set a length in metres, removing the key in any other unit spelling."""
    for k in [k for k in d if unit_base(k) == key]:
        del d[k]
    d[key] = value


def piezo_layers(raw: dict) -> list[int]:
    mats = raw.get("materials", {})
    return [i for i, la in enumerate(raw.get("layers", []))
            if mats.get(la["material"], {}).get("type") == "piezoelectric"]


def substrate_layer(raw: dict) -> int:
    datum = raw.get("geometry", {}).get("datum")
    names = [la["name"] for la in raw.get("layers", [])]
    if datum in names:
        return names.index(datum)
    elastic = [i for i in range(len(names)) if i not in piezo_layers(raw)]
    if not elastic:
        raise InvalidRequestError("the model has no elastic substrate layer", key="layers")
    return elastic[0]


def _clamp_bcs(raw: dict) -> list[dict]:
    """The boundary conditions that fix displacements on the plane of smallest y."""
    return [bc for bc in raw.get("bc", []) if bc.get("type", "fixed") == "fixed"
            and "phi" not in bc.get("fields", ["ux", "uy", "uz"]) and _mm(bc.get("where", {}), "y") is not None]


# -- the built-in candidates ----------------------------------------------------------------------
def _clamp_compliance(raw, v):
    bcs = _clamp_bcs(raw)
    if not bcs:
        raise InvalidRequestError("no clamp (a fixed plane y = ...) to make compliant", key="bc")
    for bc in bcs:
        y = _mm(bc["where"], "y")
        bc.clear()
        bc.update({"type": "spring", "stiffness": v["stiffness"], "where": {"y": y if not isinstance(y, list) else y[0]}})


#: bolt lines of a partial clamp, as fractions of the plate width: the lines the thesis's adjusted model
#: holds (x = 0, 15, 30, 45, 60 mm of the 60 mm plate, Section 3.3.1)
BOLT_FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)
#: length of the soft-root zone (m): short against every wavelength, so that only its compliance
#: ``length (1 / scale - 1)`` matters and one scale parameter represents a soft root of any length
ROOT_LENGTH = 2e-3


def _partial_clamp(raw, v):
    """Held only on the bolt lines of the clamp plane, elastic (``stiffness``) on the rest of it."""
    bcs = _clamp_bcs(raw)
    if not bcs:
        raise InvalidRequestError("no clamp (a fixed plane y = ...) to make partial", key="bc")
    geo = raw.get("geometry", {})
    width, x0 = _mm(geo, "width"), _mm(geo, "x0") or 0.0
    if not width:
        raise InvalidRequestError("a partial clamp needs geometry.width", key="geometry.width")
    sec = raw.get("section", {})
    order = {"L3": 2, "L4": 1, "L6": 2, "L9": 2, "L16": 3}.get(sec.get("element", "L9"), 2)
    la = raw["layers"][substrate_layer(raw)]
    spacing = width / (order * la.get("nx", sec.get("nx", 1)))       # section node spacing across the width
    # the section nodes nearest to the bolt lines (the section mesh is uniform across each layer)
    held = sorted({x0 + round(f * width / spacing) * spacing for f in BOLT_FRACTIONS})
    for bc in bcs:
        y = _mm(bc["where"], "y")
        y = y if not isinstance(y, list) else y[0]
        bc.clear()
        bc.update({"type": "spring", "stiffness": v["stiffness"], "where": {"y": y}})
        raw["bc"].append({"where": {"y": y, "x": held}})


def _soft_root(raw, v):
    """The first :data:`ROOT_LENGTH` of the substrate at ``scale`` times its elastic constants."""
    sub = substrate_layer(raw)
    la = raw["layers"][sub]
    mats = raw["materials"]
    soft = {k: (val * v["scale"] if unit_base(k) in _MODULI else val) for k, val in mats[la["material"]].items()}
    mats["soft_root"] = soft
    br = _mm(raw["beam"], "breaks")
    if br is None:
        n, length = raw["beam"]["elements"], _mm(raw["beam"], "length")
        br = [length * i / n for i in range(n + 1)]
    y_root = br[0] + ROOT_LENGTH
    if len(br) < 2 or br[1] < y_root + 1e-9:
        raise InvalidRequestError(f"the first beam element must be longer than the {ROOT_LENGTH * 1e3:g} mm root zone",
                                  key="beam.breaks")
    _set_length(raw["beam"], "breaks", sorted(br + [y_root]))
    for k in ("length", "elements"):
        raw["beam"].pop(k, None)
    z = _layer_z(raw, sub)
    span = _mm(la, "y") or [br[0], br[-1]]
    _set_length(la, "y", [y_root, span[1]])
    geo = raw.get("geometry", {})
    x = _mm(la, "x") or [_mm(geo, "x0") or 0.0, (_mm(geo, "x0") or 0.0) + _mm(geo, "width")]
    region = {"name": "soft_root", "material": "soft_root", "x": x, "z": z, "y": [br[0], y_root],
              "nx": la.get("nx", raw.get("section", {}).get("nx", 1)), "nz": la.get("nz", 1)}
    raw.setdefault("section", {}).setdefault("regions", []).append(region)


_MODULI = {"E", "E1", "E2", "E3", "G12", "G13", "G23"}


def _layer_z(raw, i) -> list:
    """z extent of layer ``i`` (m), as :func:`avc.cuf.structure.section_regions` stacks the layers."""
    t = [_mm(la, "thickness") for la in raw["layers"]]
    z = [sum(t[:k]) for k in range(len(t) + 1)]
    datum = raw.get("geometry", {}).get("datum")
    names = [la["name"] for la in raw["layers"]]
    if datum in names:
        k = names.index(datum)
        mid = (z[k] + z[k + 1]) / 2
        z = [zz - mid for zz in z]
    return [z[i], z[i + 1]]


def _bond_layer(raw, v):
    """An epoxy layer of thickness t and modulus E between each patch and the substrate."""
    raw.setdefault("materials", {})["bond_epoxy"] = {"type": "isotropic", "E": v["E"], "nu": 0.35, "rho": 1150.0}
    sub = substrate_layer(raw)
    layers = raw["layers"]
    t = v["thickness"]
    new = []
    for i, la in enumerate(layers):
        if i in piezo_layers(raw) and i == sub + 1:
            new.append(_bond_like(la, t, "bond_top"))
        new.append(la)
        if i in piezo_layers(raw) and i == sub - 1:
            new.append(_bond_like(la, t, "bond_bottom"))
    raw["layers"] = new
    # grounded planes on the faces bonded to the substrate move out by t
    for bc in raw.get("bc", []):
        if "phi" in bc.get("fields", []) and _mm(bc.get("where", {}), "z") is not None:
            z = _mm(bc["where"], "z")
            _set_length(bc["where"], "z", [zz + math.copysign(t, zz) for zz in (z if isinstance(z, list) else [z])])


def _bond_like(layer, t, name):
    out = {"name": name, "material": "bond_epoxy", "thickness": t}
    for key in ("x", "y"):
        val = _mm(layer, key)
        if val is not None:
            out[key] = val
    for key in ("nx",):
        if key in layer:
            out[key] = layer[key]
    return out


def _tip_mass(raw, v):
    """A point mass on the centre line, ``inset`` from the free end (a body's centroid is never at the edge)."""
    length = _beam_end(raw)
    width = _mm(raw.get("geometry", {}), "width") or 0.0
    x0 = _mm(raw.get("geometry", {}), "x0") or 0.0
    raw.setdefault("masses", []).append({"at": [x0 + width / 2, length - v.get("inset", 0.0), 0.0],
                                          "mass": v["mass"]})


def _beam_end(raw) -> float:
    beam = raw["beam"]
    br = _mm(beam, "breaks")
    return br[-1] if br is not None else _mm(beam, "length")


def _layer_thickness(which):
    def apply(raw, v):
        idx = [substrate_layer(raw)] if which == "substrate" else piezo_layers(raw)
        for i in idx:
            _set_length(raw["layers"][i], "thickness", v["thickness"])
        if which == "substrate":     # grounded planes sit on the substrate's faces
            for bc in raw.get("bc", []):
                if "phi" in bc.get("fields", []) and _mm(bc.get("where", {}), "z") is not None:
                    z = _mm(bc["where"], "z")
                    _set_length(bc["where"], "z", [math.copysign(v["thickness"] / 2, zz) for zz in
                                                   (z if isinstance(z, list) else [z])])
    return apply


def _patch_position(raw, v):
    """Move the patches along y so that they start at ``offset`` (their length is kept)."""
    patches = piezo_layers(raw)
    y0, y1 = _mm(raw["layers"][patches[0]], "y")
    shift = v["offset"] - y0
    # the patches and every layer spanning them (a bond layer) move together
    idx = [i for i, la in enumerate(raw["layers"]) if _mm(la, "y") is not None
           and all(abs(a - b) < 1e-9 for a, b in zip(_mm(la, "y"), (y0, y1)))]
    for i in idx:
        ya, yb = _mm(raw["layers"][i], "y")
        _set_length(raw["layers"][i], "y", [ya + shift, yb + shift])
    br = _mm(raw["beam"], "breaks")
    if br is None:
        raise InvalidRequestError("moving the patches needs beam.breaks", key="beam.breaks")
    _set_length(raw["beam"], "breaks", [b + shift if y0 - 1e-12 <= b <= y1 + 1e-12 else b for b in br])


def _pzt_scale(kind):
    def apply(raw, v):
        for m in raw["materials"].values():
            if m.get("type") != "piezoelectric":
                continue
            for key in list(m):
                base = key.split("_")[0]
                if (kind == "stiffness" and base[:1] == "c" and base[1:].isdigit()) or \
                        (kind == "coupling" and base[:1] == "e" and base[1:].isdigit()):
                    m[key] = m[key] * v["scale"]
    return apply


def _rayleigh(_raw, _v):
    """Damping only: applied to the modal table, not to the FEM."""


register(Effect("clamp_compliance", (Param("stiffness", 1e11, 1e17, 1e17, log=True, unit="N/m^3"),),
                _clamp_compliance, "elastic clamp: distributed springs on the clamped plane (translation and, "
                "through u_y, rotation)", meta={"replaces": "clamp"}))
register(Effect("partial_clamp", (Param("stiffness", 1e10, 1e17, 1e17, log=True, unit="N/m^3"),),
                _partial_clamp, "clamp holding the bolt lines (x at 0, 1/4, 1/2, 3/4, 1 of the width) and, elastically, "
                "the rest of the clamped plane (stiffness to 0: the thesis's adjusted model)", meta={"replaces": "clamp"}))
register(Effect("soft_root", (Param("scale", 0.01, 1.0, 1.0, log=True),), _soft_root,
                "soft root: the first 2 mm of the substrate at a fraction of its moduli (a damaged, annealed or "
                "shimmed root; a zone of length l at scale s is about a 2 mm zone at 2 / (2 + l (1/s - 1)))"))
# thickness box: below about 30 um the layered section's thin bond is numerically erratic (bending 1 of
# thesis_plate -20 % at 10 um and 3 GPa, +6 % at 20 um; negative eigenvalues at 10 GPa), docs/gap.md
register(Effect("bond_layer", (Param("thickness", 0.03e-3, 0.15e-3, 0.07e-3, unit="m"),
                               Param("E", 0.5e9, 10e9, 3e9, log=True, unit="Pa")),
                _bond_layer, "epoxy bond between each patch and the substrate (Table 5: 0.06-0.08 mm)"))
register(Effect("tip_mass", (Param("mass", 1e-5, 5e-3, 1e-5, log=True, unit="kg"),
                             Param("inset", 0.0, 10e-3, 0.0, unit="m")), _tip_mass,
                "point mass near the free end (wires, reflective tape, a sensor), on the centre line, inset from "
                "the end by up to 10 mm"))
register(Effect("substrate_thickness", (Param("thickness", 0.9e-3, 1.15e-3, 1.0e-3, unit="m"),),
                _layer_thickness("substrate"), "substrate thickness deviation (Table 5: 1.03-1.04 mm)"))
register(Effect("patch_thickness", (Param("thickness", 0.4e-3, 0.6e-3, 0.5e-3, unit="m"),),
                _layer_thickness("patch"), "piezo patch thickness deviation (Table 5: 0.48-0.53 mm)"))
register(Effect("patch_position", (Param("offset", 6e-3, 11e-3, 8e-3, unit="m"),), _patch_position,
                "distance from the clamp to the patches (Table 5: 8.05-8.65 mm)"))
register(Effect("pzt_stiffness", (Param("scale", 0.6, 1.4, 1.0),), _pzt_scale("stiffness"),
                "scale of the PZT elastic constants c^E"))
register(Effect("pzt_coupling", (Param("scale", 0.5, 1.5, 1.0),), _pzt_scale("coupling"),
                "scale of the PZT piezoelectric constants e"))
register(Effect("rayleigh_damping", (Param("alpha", 0.1, 50.0, 4.5, log=True, unit="1/s"),
                                     Param("beta", 1e-8, 1e-5, 2.25e-6, log=True, unit="s")),
                _rayleigh, "Rayleigh damping 2 zeta w = alpha + beta w^2 (eq. 2.61)", kind="damping"))
