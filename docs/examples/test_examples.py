"""Run every example of docs/examples as a user would: ``python docs/examples/NAME.py``.

Each example ends with assertions on its own result (each naming its source and tolerance), so
a zero exit status means the example still reproduces what it claims.  They run in a fresh
process (dask's workers import the script again) with a temporary working folder for the files
they write.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


def run_example(name, cwd):
    proc = subprocess.run([sys.executable, str(HERE / name)], check=False, cwd=cwd, capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, f"{name} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc.stdout


def test_netlist_example(tmp_path):
    # PD, RLC and loop decks from a fit, run in ngspice and compared with python-control
    out = run_example("netlist.py", tmp_path)
    assert {p.name for p in (tmp_path / "netlists").iterdir()} >= {"plant.cir", "pd.cir", "loop.cir", "fit.json"}
    assert "loop step NRMSE" in out


def test_identification_example(tmp_path):
    # measured-FRF CSV -> tfest -> modal table -> Rayleigh fit (Tables 11-13)
    out = run_example("identification.py", tmp_path)
    assert (tmp_path / "prototype3_frf.csv").read_text().startswith("freq_hz,re,im")
    assert "Rayleigh fit" in out


@pytest.mark.slow
def test_controller_design_example(tmp_path):
    # model -> FRF -> ROM -> margins -> tuned PD -> verified on the full model
    assert "full model: stable True" in run_example("controller_design.py", tmp_path)


@pytest.mark.slow
def test_gap_diagnosis_example(tmp_path):
    # prototype 1 of Table 8: the elastic clamp ranks first
    assert run_example("gap_diagnosis.py", tmp_path).splitlines()[1].startswith("clamp_compliance")


@pytest.mark.slow
def test_sweep_example(tmp_path):
    # patch position -> f1..f3 through avc.parallel.sweep (dask)
    assert "offset (mm)" in run_example("sweep.py", tmp_path)
