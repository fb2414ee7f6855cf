"""The diagnosis model's own error, per mode: what the likelihood adds to the measurement's uncertainty.

A diagnosis must not claim an effect when the only difference between model
and measurement is the model itself.  :func:`estimate` measures the model's
error on each requested mode in the stated electrical condition, from the
model file alone:

``beam``     every beam element split in two;
``section``  every layer and section region with twice the elements across
             (``nx``) and through (``nz``);
``rule``     the other Gauss rule along the beam (``full`` <-> ``reduced``) on
             the split beam mesh.

Each part is the relative frequency change ``f_variant / f_model - 1`` (and, when
shapes are measured, the relative change of each shape at the measured points,
:func:`avc.gap.attribution.shape_error`, combined the same way).  The
discretisation error of the model is taken as

    sigma_disc = sqrt((4/3 d_beam)^2 + (4/3 d_section)^2 + (d_rule / 2)^2):

a single refinement of an order-2 method leaves a third of the change
(Richardson: the error of the coarse model is ``2^p / (2^p - 1) = 4/3`` times
the change), and the two Gauss rules bracket the converged value of a
locking-prone element (reduced soft, full stiff), so half their difference
bounds the error of either.  ``floor`` (0.1 % by default) stands for what no
refinement sees (kinematic assumptions of the section, material data).

A *calibration* compares the model's nominal with an independent nominal of
the same structure (a 3D solid, another code, a measured reference specimen:
a manifest whose modal tables carry the same labels and conditions).  Its
relative difference ``e_cal`` per mode is a measured model-class error, and
the form error used is ``max(sigma_disc, |e_cal|, floor)``: the calibration
raises the estimate where the independent nominal shows more than the
refinements do, never lowers it.

The result (:class:`ModelForm`) is reported per mode and enters every
residual (``Measured.sigma_model``), so the significance test and the
held-out check are made against it.

References
----------
Thesis Sections 3.1 (mesh of 11 B3 elements and L9 sections), 3.6.3 (Table 24:
the mesh study); L. F. Richardson (1911) and P. J. Roache, *Verification and
Validation in Computational Science and Engineering* (1998), its fifth chapter (error of a
coarse solution from one refinement); docs/validation-solid.md (the 3D solid
nominal of the thesis plate).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from avc.errors import InvalidRequestError
from avc.gap.effects import _mm, _set_length
from avc.gap.predict import Predictor

FLOOR = 1e-3
PARTS = ("beam", "section", "rule")


@dataclass
class ModelForm:
    """Per-mode relative form error of a model: its parts, the calibration and the sigma used."""

    labels: list
    electrodes: str
    parts: dict                    # part -> per-mode relative change (variant / model - 1)
    sigma_disc: np.ndarray
    sigma: np.ndarray              # what the likelihood uses
    floor: float = FLOOR
    calibration: dict = field(default_factory=dict)   # {"source", "f_hz", "error"} when given
    shape_sigma: np.ndarray | None = None             # form error of the shapes at the measured points

    def to_dict(self) -> dict:
        out = {"labels": self.labels, "electrodes": self.electrodes, "floor": self.floor,
               "parts": {k: np.asarray(v).tolist() for k, v in self.parts.items()},
               "sigma_disc": self.sigma_disc.tolist(), "sigma": self.sigma.tolist()}
        if self.shape_sigma is not None:
            out["shape_sigma"] = self.shape_sigma.tolist()
        if self.calibration:
            out["calibration"] = {k: (np.asarray(v).tolist() if not isinstance(v, str) else v)
                                  for k, v in self.calibration.items()}
        return out


def variants(raw: dict) -> dict[str, dict]:
    """The refined raw model dicts of :data:`PARTS` (beam split, section doubled, other rule on the split beam)."""
    beam = copy.deepcopy(raw)
    br = _mm(beam["beam"], "breaks")
    if br is None:
        n = beam["beam"].get("elements")
        length = _mm(beam["beam"], "length")
        if not n or length is None:
            raise InvalidRequestError("the model's beam has neither breaks nor length and elements", key="beam")
        br = [length * i / n for i in range(n + 1)]
    fine = sorted(set(br) | {(a + b) / 2 for a, b in zip(br[:-1], br[1:])})
    _set_length(beam["beam"], "breaks", fine)
    for k in ("length", "elements"):
        beam["beam"].pop(k, None)
    section = copy.deepcopy(raw)
    sec = section.setdefault("section", {})
    sec["nx"] = 2 * sec.get("nx", 1)
    for la in section.get("layers", []):
        if "nx" in la:
            la["nx"] = 2 * la["nx"]
        la["nz"] = 2 * la.get("nz", 1)
    for r in sec.get("regions", []):
        r["nx"] = 2 * r.get("nx", 1)
        r["nz"] = 2 * r.get("nz", 1)
    rule = copy.deepcopy(beam)
    rule["beam"]["integration"] = "full" if raw["beam"].get("integration", "full") == "reduced" else "reduced"
    return {"beam": beam, "section": section, "rule": rule}


class _RawPredictor(Predictor):
    """A :class:`Predictor` on an already modified raw dict."""

    def __init__(self, base: Predictor, raw: dict):
        self.__dict__.update({k: v for k, v in base.__dict__.items() if k not in ("_cache", "evaluations")})
        self.raw = raw
        self._cache = {}
        self.evaluations = 0


def estimate(predictor: Predictor, calibration=None, floor: float = FLOOR, progress=None) -> ModelForm:
    """The form error of ``predictor``'s model on its modes and condition (module docstring).

    ``calibration``: the independent nominal's frequencies, a dict ``{"f_hz": [...], "source": str}``
    in the predictor's mode order, or None.
    """
    from avc.gap.attribution import shape_error
    from avc.progress import messages
    say = messages(progress)
    t0 = predictor.predict([])
    f0 = t0.f_hz
    parts, shape_parts = {}, {}
    for name, raw in variants(predictor.raw).items():
        say(f"model-form error: {name} refinement")
        t = _RawPredictor(predictor, raw).predict([])
        parts[name] = t.f_hz / f0 - 1
        if t0.shapes is not None:
            shape_parts[name] = np.array([shape_error(t.shapes[:, j], t0.shapes[:, j]) for j in range(f0.size)])
    if "rule" in parts:                     # the rule's change is measured on the split beam
        parts["rule"] = (1 + parts["rule"]) / (1 + parts["beam"]) - 1
    disc = np.sqrt((4 / 3 * parts["beam"]) ** 2 + (4 / 3 * parts["section"]) ** 2 + (parts["rule"] / 2) ** 2)
    sigma = np.maximum(disc, floor)
    cal = {}
    if calibration is not None:
        fc = np.asarray(calibration["f_hz"], float)
        if fc.shape != f0.shape:
            raise InvalidRequestError(f"the calibration has {fc.size} frequencies for {f0.size} modes",
                                      key="calibration")
        err = f0 / fc - 1
        sigma = np.maximum(sigma, np.abs(err))
        cal = {"source": calibration.get("source", ""), "f_hz": fc, "error": err}
    shape_sigma = None
    if shape_parts:
        shape_sigma = np.sqrt((4 / 3 * shape_parts["beam"]) ** 2 + (4 / 3 * shape_parts["section"]) ** 2
                              + (shape_parts["rule"] / 2) ** 2)
    return ModelForm(predictor.labels, predictor.electrodes, parts, disc, sigma, floor, cal, shape_sigma)


def cached(predictor: Predictor, path, floor: float = FLOOR, progress=None) -> ModelForm:
    """:func:`estimate` (no calibration) from ``path`` when it was made for this model, modes and
    condition; else estimated and written there."""
    import hashlib
    import json
    from pathlib import Path

    from avc.errors import UserError
    from avc.io.files import atomic_write, read_text
    path = Path(path)
    key = {"raw": predictor.raw, "labels": predictor.labels, "electrodes": predictor.electrodes,
           "n_modes": predictor.n_modes, "version": 1}
    fp = hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()
    if path.is_file():
        try:
            data = json.loads(read_text(path, "model-form cache"))
        except (UserError, ValueError, RecursionError):
            data = {}                       # not a cache avc wrote: estimated again and replaced
        if isinstance(data, dict) and data.get("fingerprint") == fp:
            parts = {k: np.array(v) for k, v in data["parts"].items()}
            disc = np.array(data["sigma_disc"])
            return ModelForm(data["labels"], data["electrodes"], parts, disc, np.maximum(disc, floor), floor)
    mf = estimate(predictor, floor=floor, progress=progress)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, json.dumps({"fingerprint": fp, **mf.to_dict()}, indent=1) + "\n")
    return mf
