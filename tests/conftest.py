"""Shared test fixtures.

``reference`` is the table of thesis and literature figures
(``shared/reference/thesis.toml``; a copy is kept in ``tests/data`` for runs
without the shared folder beside the clone).  Every test that checks a number
names the entry it uses.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
_SHARED = ROOT.parent / "shared" / "reference" / "thesis.toml"
_COPY = Path(__file__).resolve().parent / "data" / "thesis_reference.toml"


def load_reference() -> dict:
    path = _SHARED if _SHARED.exists() else _COPY
    with open(path, "rb") as fh:
        return tomllib.load(fh)


@pytest.fixture(scope="session")
def reference() -> dict:
    return load_reference()


@pytest.fixture(scope="session")
def models_dir() -> Path:
    return MODELS
