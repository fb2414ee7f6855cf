"""Modal predictions of a model with candidate effects applied.

:class:`Predictor` keeps the parsed model file, applies effects to a copy,
re-assembles the FEM (a fraction of a second for the thesis plate) and returns
the frequencies of the requested modes (``("bending", 3)`` = the first three
bending modes) and their Rayleigh damping ratios.  Predictions are cached by
parameter values, so a fit never assembles the same model twice.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avc.cuf.structure import build_structure
from avc.errors import ModelFileError
from avc.gap.effects import apply_effects
from avc.io.model import _apply_override, validate_model


def read_raw(model, overrides=()) -> dict:
    """The raw (parsed, not yet validated) dict of a model file with ``--set``-style overrides applied."""
    path = Path(model)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ModelFileError(f"cannot read model: {exc}", file=path) from None
    for key, value in overrides:
        _apply_override(raw, key, value, path)
    return raw


@dataclass
class ModalTable:
    """Frequencies (Hz) and damping ratios of an ordered list of modes."""

    f_hz: np.ndarray
    zeta: np.ndarray
    labels: list


class Predictor:
    """Predict a modal table from ``model`` (path) with overrides and candidate effects.

    Parameters
    ----------
    modes : sequence of (kind, count)
        The modes compared, e.g. ``[("bending", 3), ("torsion", 2)]``.
    electrodes : str
        Electrical condition of the modal analysis (``open`` by default: sensor floating).
    damping : (alpha, beta)
        Nominal Rayleigh coefficients (Table 11's implementation values by default).
    """

    def __init__(self, model, overrides=(), modes=(("bending", 3),), electrodes="open", n_modes=12,
                 damping=(4.5, 2.25e-6)):
        self.path = Path(model)
        self.raw = read_raw(self.path, overrides)
        self.modes = list(modes)
        self.electrodes = electrodes
        self.n_modes = n_modes
        self.damping = damping
        self._cache: dict = {}
        self.evaluations = 0

    @property
    def labels(self) -> list:
        return [f"{kind} {i + 1}" for kind, n in self.modes for i in range(n)]

    def predict(self, effects=()) -> ModalTable:
        structural = tuple((e.name, tuple(sorted(v.items()))) for e, v in effects if e.kind == "structure")
        if structural not in self._cache:
            raw = apply_effects(self.raw, [(e, v) for e, v in effects if e.kind == "structure"])
            structure = build_structure(validate_model(raw, file=self.path))
            result = structure.modal(self.n_modes, electrodes=self.electrodes)
            f = []
            for kind, n in self.modes:
                got = result.first(kind, n)
                if len(got) < n:
                    raise ModelFileError(f"only {len(got)} {kind} modes among the first {self.n_modes}; "
                                         "raise n_modes", file=self.path)
                f.extend(got)
            self._cache[structural] = np.array(f)
            self.evaluations += 1
        f = self._cache[structural]
        alpha, beta = self.damping
        for e, v in effects:
            if e.kind == "damping":
                alpha, beta = v["alpha"], v["beta"]
        w = 2 * np.pi * f
        return ModalTable(f, (alpha / w + beta * w) / 2, self.labels)
