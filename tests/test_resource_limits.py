"""Resources (issue 16, item 7): every request is sized before anything is allocated.

The issue's requests that grew past 3 GB or hung are run as a user would, under a 1.5 GB address
space limit: each must be refused within seconds by its estimate (the message names the limit's
environment variable, not a memory failure).  The DOF estimate is checked against the DOFs of
the assembled models (it is computed before meshing); raising a limit by its variable lets a
refused request through.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest

from avc.circuits.decks import analysis_points, spice_number
from avc.cuf.expansions import parse_expansion
from avc.cuf.size import estimate
from avc.cuf.structure import _beam_breaks, build_materials, load_structure, section_regions
from avc.io import limits
from avc.io.limits import ResourceLimitError
from avc.io.model import load_model

ROOT = Path(__file__).resolve().parent.parent
PLATE = str(ROOT / "models" / "thesis_plate.toml")
BOX = str(ROOT / "models" / "box_beam.toml")


def _small_address_space():
    resource.setrlimit(resource.RLIMIT_AS, (1_500_000_000, 1_500_000_000))


HEAVY = [
    (["modal", PLATE, "--set", "section.nx=3000"], "AVC_MAX_DOFS"),
    (["modal", BOX, "--set", "beam.elements=200000"], "AVC_MAX_DOFS"),
    (["modal", PLATE, "--set", "section.expansion=TE40"], "AVC_MAX_MATRIX_ENTRIES"),
    (["modal", PLATE, "--set", "layers.1.nz=100000000"], "AVC_MAX_SECTION_CELLS"),
    (["frf", PLATE, "-n", "200000000", "-o", "f.csv"], "AVC_MAX_FRF_POINTS"),
    (["run", PLATE, "--set", "run.points=100000000", "--out", "r"], "AVC_MAX_FRF_POINTS"),
    (["run", PLATE, "--set", "run.steps=100000000000", "--out", "r"], "AVC_MAX_STEPS"),
    (["simulate", PLATE, "--duration", "1e6", "--dt", "1e-6", "-o", "s.csv"], "AVC_MAX_STEPS"),
    (["simulate", PLATE, "--method", "modal", "--modes", "100000"], "AVC_MAX_MODES"),
    (["modal", PLATE, "--modes", "100000"], "AVC_MAX_MODES"),
    (["spice", "d.cir", "--tran", "1e-12,10"], "AVC_MAX_SPICE_POINTS"),
    (["tolerance", PLATE, "--samples", "100000000", "--out", "t"], "AVC_MAX_SAMPLES"),
]


@pytest.mark.parametrize("args,variable", HEAVY, ids=[" ".join(a[:1] + a[2:4]) for a, _ in HEAVY])
def test_heavy_requests_are_refused_by_their_estimate(args, variable, tmp_path):
    """Each request of the issue: status 2 in one line naming the limit, under 1.5 GB, within 30 s,
    nothing written."""
    (tmp_path / "d.cir").write_text("* rc\n* output: out\nV1 in 0 DC 0 PWL(0 0 1n 1)\nR1 in out 1k\n"
                                    "C1 out 0 1u\n.end\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for name in list(env):
        if name.startswith("AVC_MAX"):
            del env[name]
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "avc", *args], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=120, preexec_fn=_small_address_space)
    assert r.returncode == 2, r.stderr[-2000:]
    assert len(r.stderr.strip().splitlines()) == 1 and variable in r.stderr, r.stderr
    assert time.perf_counter() - t0 < 30
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.cir"]


@pytest.mark.parametrize("model,overrides", [
    (PLATE, []), (BOX, []), (BOX, [("section.expansion", "TE8")]), (PLATE, [("section.nx", 12)]),
    (str(ROOT / "models" / "pvdf_bimorph.toml"), []), (str(ROOT / "models" / "aluminium_plate.toml"), [])])
def test_dof_estimate_matches_the_assembled_model(model, overrides):
    """The estimate made before meshing against the assembled DOF count: within 5 % (the section
    points shared at the beam node where two sections meet are not merged by the estimate)."""
    spec = load_model(model, overrides)
    regions = section_regions(spec)
    piezo = {n for n, m in build_materials(spec).items() if m.piezoelectric}
    est = estimate(spec, regions, _beam_breaks(spec, regions, None), parse_expansion(spec["section"]["expansion"]),
                   piezo)
    s = load_structure(model, overrides)
    assert est.dofs == pytest.approx(s.n_dofs, rel=0.05)
    assert est.entries >= s.K.nnz + s.M.nnz         # the blocks before summing hold every entry


def test_a_limit_is_raised_by_its_variable(monkeypatch):
    """AVC_MAX_DOFS=1000 refuses the 5733-DOF plate, naming the key that sized it; unset, it is built."""
    monkeypatch.setenv("AVC_MAX_DOFS", "1000")
    with pytest.raises(ResourceLimitError, match="AVC_MAX_DOFS"):
        load_structure(PLATE)
    monkeypatch.setenv("AVC_MAX_DOFS", "1e6")
    assert load_structure(PLATE).n_dofs == 5733
    monkeypatch.setenv("AVC_MAX_DOFS", "-3")
    with pytest.raises(limits.InvalidRequestError, match="AVC_MAX_DOFS"):
        limits.limit("dofs")


@pytest.mark.parametrize("card,points", [
    (".tran 1u 1m", 1000), (".tran 1e-12 10", 1e13), (".tran 10u 1m 0 1u", 1000), (".tran 1m 10m", 50),
    (".ac dec 100 1 1meg", 601), (".ac oct 10 1k 8k", 31), (".ac lin 50 1 2", 50),
    (".dc V1 0 1 0.1", 11), (".dc V1 0 1 0.5 V2 0 2 1", 9), (".op", 1)])
def test_spice_point_estimate(card, points):
    """Points of an analysis card against a count by hand (tmax defaults to min(step, span/50),
    ngspice's rule)."""
    assert analysis_points(card) == pytest.approx(points)


def test_spice_numbers():
    for text, value in (("1meg", 1e6), ("10u", 1e-5), ("2.5e-3s", 2.5e-3), ("1mil", 25.4e-6), ("3k3", None)):
        if value is None:
            with pytest.raises(ValueError):
                spice_number(text)
        else:
            assert spice_number(text) == pytest.approx(value)


def test_limits_page_is_current():
    """docs/limits.md holds the table of limits exactly as avc.io.limits defines them."""
    assert limits.markdown_table() in (ROOT / "docs" / "limits.md").read_text()
