"""Shared test fixtures.

``reference`` is the table of thesis and literature figures,
``tests/data/thesis_reference.toml`` (docs/references.md describes the thesis and
every entry).  Every test that checks a number names the entry it uses.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
REFERENCE = Path(__file__).resolve().parent / "data" / "thesis_reference.toml"


def load_reference() -> dict:
    with open(REFERENCE, "rb") as fh:
        return tomllib.load(fh)


@pytest.fixture(scope="session")
def reference() -> dict:
    return load_reference()


@pytest.fixture(scope="session")
def models_dir() -> Path:
    return MODELS
