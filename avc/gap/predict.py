"""Modal predictions of a model with candidate effects applied.

:class:`Predictor` keeps the parsed model file, applies effects to a copy,
re-assembles the FEM (a fraction of a second for the thesis plate) and returns
the frequencies of the requested modes, each named by its kind and its rank
among the modes of that kind (``"bending 1"``, ``"torsion 2"``: labels, see
:func:`parse_modes`), in the stated electrical condition
(:data:`CONDITIONS`), with their Rayleigh damping ratios and, when measurement
points are given, the modal displacements there.  Predictions are cached by
parameter values, so a fit never assembles the same model twice.

A mode the model does not show among its first ``n_modes`` (a large effect
can push a kind out of the window) is searched among twice as many modes, up
to :data:`MAX_MODES`; a mode that is still missing raises
:class:`MissingModeError`, which a fit treats as an infeasible parameter set.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from avc.cuf.modes import KINDS
from avc.errors import InvalidRequestError, ModelFileError, NumericalError
from avc.gap.effects import build
from avc.io.model import _apply_override

#: Electrical conditions a measurement states, and the FEM's electrode mode for each
#: (:mod:`avc.cuf.electrodes`): every patch short-circuited, every patch open-circuited, or as
#: wired in the test (actuators held by their voltage source, sensors read by a high impedance).
CONDITIONS = {"short": "short", "open": "floating", "as_wired": "open"}
#: the condition assumed when a measurement does not state one (a modal test on the wired plate)
DEFAULT_CONDITION = "as_wired"
MAX_MODES = 48


class Mode(NamedTuple):
    """A mode named by its kind and its rank among the modes of that kind (1-based)."""

    kind: str
    rank: int


class MissingModeError(NumericalError):
    """A requested mode (kind and rank) is not among the model's computed modes."""


def read_raw(model, overrides=()) -> dict:
    """The raw (parsed, not yet validated) dict of a model file with ``--set``-style overrides applied."""
    from avc.io.files import read_text
    path = Path(model)
    text = read_text(path, "model file", ModelFileError)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelFileError(f"not valid TOML: {exc}", file=path) from None
    except RecursionError:
        raise ModelFileError("not valid TOML: arrays or tables nested too deeply", file=path) from None
    for key, value in overrides:
        _apply_override(raw, key, value, path)
    return raw


_LABEL = re.compile(r"^\s*([a-z]+)(?:\s+(\d+))?\s*$")


def parse_modes(modes, key: str = "modes") -> list[Mode]:
    """Mode labels as :class:`Mode` (kind, rank) pairs.

    ``modes`` is a list of labels (``"bending 1"``, ``"torsion"``: a bare kind takes the next
    unused rank of that kind), of :class:`Mode` instances, or of ``(kind, count)`` pairs (the first
    ``count`` modes of the kind).
    An unknown kind, a rank below 1 or a repeated label is an :class:`~avc.errors.InvalidRequestError`
    naming ``key``.
    """
    out: list[Mode] = []
    used: dict[str, set] = {}
    for i, m in enumerate(modes):
        if isinstance(m, Mode):
            _check_kind(m.kind, f"{key}[{i}]")
            if m.rank in used.setdefault(m.kind, set()):
                raise InvalidRequestError(f"mode {label(m)!r} given twice", key=f"{key}[{i}]")
            used[m.kind].add(m.rank)
            out.append(m)
            continue
        if isinstance(m, (tuple, list)) and len(m) == 2 and isinstance(m[1], (int, np.integer)):
            kind, count = m
            _check_kind(kind, f"{key}[{i}]")
            for r in range(1, int(count) + 1):
                out.append(Mode(kind, r))
                used.setdefault(kind, set()).add(r)
            continue
        match = _LABEL.match(m) if isinstance(m, str) else None
        if match is None:
            raise InvalidRequestError(f"mode label {m!r}: expected '<kind>' or '<kind> <rank>' with kind one of "
                                      f"{', '.join(KINDS)}", key=f"{key}[{i}]")
        kind, rank = match.group(1), match.group(2)
        _check_kind(kind, f"{key}[{i}]")
        taken = used.setdefault(kind, set())
        r = int(rank) if rank is not None else next(k for k in range(1, len(modes) + 2) if k not in taken)
        if r < 1 or r in taken:
            raise InvalidRequestError(f"mode label {m!r}: {'rank must be >= 1' if r < 1 else 'given twice'}",
                                      key=f"{key}[{i}]")
        taken.add(r)
        out.append(Mode(kind, r))
    return out


def _check_kind(kind, key):
    if kind not in KINDS:
        raise InvalidRequestError(f"mode kind {kind!r}: expected one of {', '.join(KINDS)}", key=key)


def label(mode: tuple[str, int]) -> str:
    return f"{mode[0]} {mode[1]}"


def check_condition(condition: str, key: str = "electrodes") -> str:
    if condition not in CONDITIONS:
        raise InvalidRequestError(f"electrical condition {condition!r}: expected one of {', '.join(CONDITIONS)}",
                                  key=key)
    return condition


@dataclass
class ModalTable:
    """Frequencies (Hz) and damping ratios of an ordered list of modes (and shapes at points)."""

    f_hz: np.ndarray
    zeta: np.ndarray
    labels: list
    shapes: np.ndarray | None = None       # (n_points, n_modes) displacement components at the points


@dataclass(frozen=True)
class Points:
    """Measurement points (m, model coordinates) and the component measured at each (0, 1, 2 = x, y, z)."""

    xyz: np.ndarray
    dirs: np.ndarray


class Predictor:
    """Predict a modal table from ``model`` (path) with overrides and candidate effects.

    Parameters
    ----------
    modes : labels or (kind, count) pairs (:func:`parse_modes`), e.g. ``["bending 1", "torsion 1"]``
        or ``[("bending", 3)]``.
    electrodes : electrical condition of the measurement, one of :data:`CONDITIONS`
        (``as_wired`` by default: actuators held by their source, sensors floating).
    damping : nominal Rayleigh coefficients (Table 11's implementation values by default).
    points : :class:`Points` where modal displacements are returned (mass-normalised shapes).
    """

    def __init__(self, model, overrides=(), modes=(("bending", 3),), electrodes=DEFAULT_CONDITION, n_modes=12,
                 damping=(4.5, 2.25e-6), points: Points | None = None):
        self.path = Path(model)
        self.overrides = tuple(overrides)
        self.raw = read_raw(self.path, overrides)
        self.modes = parse_modes(modes)
        self.electrodes = check_condition(electrodes)
        self.n_modes = n_modes
        self.damping = damping
        self.points = points
        self._cache: dict = {}
        self.evaluations = 0

    @property
    def labels(self) -> list:
        return [label(m) for m in self.modes]

    def with_(self, **changes) -> "Predictor":
        """A predictor of the same model with other ``modes``, ``electrodes`` or ``points``."""
        kw = {"modes": self.modes, "electrodes": self.electrodes, "n_modes": self.n_modes, "damping": self.damping,
              "points": self.points, **changes}
        return Predictor(self.path, self.overrides, **kw)

    def structural_key(self, effects) -> tuple:
        return tuple((e.name, tuple(sorted(v.items()))) for e, v in effects if e.kind == "structure")

    def predict(self, effects=()) -> ModalTable:
        key = self.structural_key(effects)
        if key not in self._cache:
            structure = build(self.raw, effects, self.path)
            self._cache[key] = self._solve(structure)
            self.evaluations += 1
        f, shapes = self._cache[key]
        alpha, beta = self.damping
        for e, v in effects:
            if e.kind == "damping":
                alpha, beta = v["alpha"], v["beta"]
        w = 2 * np.pi * f
        return ModalTable(f, (alpha / w + beta * w) / 2, self.labels, shapes)

    def _solve(self, structure):
        n = self.n_modes
        while True:
            result = structure.modal(n, electrodes=CONDITIONS[self.electrodes])
            picked = pick(result.kinds, self.modes)
            if picked is not None or n >= MAX_MODES:
                break
            n = min(2 * n, MAX_MODES)
        if picked is None:
            missing = [label(m) for m, i in zip(self.modes, pick(result.kinds, self.modes, partial=True)) if i < 0]
            raise MissingModeError(f"the model shows no {', '.join(missing)} among its first {n} modes "
                                   f"({self.electrodes})")
        f = result.frequencies_hz[picked]
        shapes = None
        if self.points is not None:
            N = sample_matrix(structure, self.points)
            shapes = N @ result.shapes[:, picked]
        return f, shapes


def pick(kinds, modes, partial: bool = False):
    """Indices of ``modes`` ((kind, rank) pairs) among modes of ``kinds``; None (or -1 entries) if missing."""
    seen: dict[str, list] = {}
    for i, k in enumerate(kinds):
        seen.setdefault(k, []).append(i)
    idx = [seen.get(kind, [])[rank - 1] if rank <= len(seen.get(kind, [])) else -1 for kind, rank in modes]
    if partial:
        return idx
    return None if min(idx, default=0) < 0 else np.array(idx, int)


def sample_matrix(structure, points: Points):
    """Rows mapping the DOF vector to the measured component at each point."""
    import scipy.sparse as sp
    rows = [structure.interpolation(x, key="shapes")[int(d)] for x, d in zip(points.xyz, points.dirs)]
    return sp.vstack(rows).tocsr()
