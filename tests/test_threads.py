"""Thread control (avc.threads): one BLAS thread inside factorisations and solves unless asked,
the same in the command, the API and dask workers; the command line is as fast as the API under load."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from avc.errors import InvalidRequestError
from avc.threads import limited, set_threads, threads

THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "AVC_THREADS")


def _blas_threads():
    from threadpoolctl import threadpool_info
    return sorted({i["num_threads"] for i in threadpool_info() if i["user_api"] in ("blas", "openmp")})


def test_default_environment_and_settings(monkeypatch):
    monkeypatch.delenv("AVC_THREADS", raising=False)
    assert threads() == 1
    monkeypatch.setenv("AVC_THREADS", "2")
    assert threads() == 2
    monkeypatch.setenv("AVC_THREADS", "default")
    assert threads() == 0
    monkeypatch.setenv("AVC_THREADS", "-3")
    with pytest.raises(InvalidRequestError, match="AVC_THREADS"):
        threads()
    monkeypatch.delenv("AVC_THREADS")
    previous = set_threads(2)
    try:
        assert threads() == 2
    finally:
        set_threads(previous)
    assert threads() == 1


def test_limited_applies_to_libraries_loaded_inside():
    """The limit covers the libraries loaded before the block and those a nested block finds newly
    loaded (scipy's own BLAS loads with scipy.sparse.linalg; MKL with avc.cuf.pardiso)."""
    script = ("import numpy, avc.threads as t, threadpoolctl as tp\n"
              "with t.limited():\n"
              "    import scipy.sparse.linalg, avc.cuf.pardiso\n"
              "    with t.limited():\n"
              "        print(sorted({i['num_threads'] for i in tp.threadpool_info()}))\n")
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[1]"


def test_factorisations_run_on_one_thread_from_the_api(monkeypatch):
    """A script that sets nothing: inside a sparse solve avc's BLAS runs on one thread."""
    import scipy.sparse as sp

    import avc.cuf.solvers as solvers
    seen = []
    original = solvers.ScaledLU._factor

    def spy(self, B):
        seen.append(_blas_threads())
        return original(self, B)
    monkeypatch.setattr(solvers.ScaledLU, "_factor", spy)
    solvers.factorize(sp.identity(5, format="csc") * 2.0, "I", solver="superlu")
    assert seen == [[1]]


def test_dask_workers_get_the_thread_count():
    from avc.parallel import sweep
    assert sweep(lambda _i: _blas_threads(), [0, 1], n_workers=1, progress=False) == [[1], [1]]
    previous = set_threads(2)
    try:
        assert sweep(lambda _i: _blas_threads(), [0], n_workers=1, progress=False) == [[2]]
    finally:
        set_threads(previous)


def test_threads_option_is_checked(tmp_path):
    from avc.cli import main
    assert main(["frf", "models/thesis_plate.toml", "--threads", "many", "-n", "10"]) == 2


@pytest.mark.slow
def test_command_under_load_is_as_fast_as_the_api(tmp_path):
    """Issue 14: `avc frf thesis_plate -n 2000 --method fast` as a subprocess in a default environment,
    while two busy processes load both cores, takes at most 1.5x the same work in this process plus
    the command's start-up (Python and the imports, measured in the same run); before the thread
    control the command took 15-45x."""
    from avc.cuf.structure import load_structure
    from avc.io.frf import write_frf
    from avc.systems.plant import PiezoPlant
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    out = tmp_path / "f.csv"
    args = [sys.executable, "-m", "avc", "frf", "models/thesis_plate.toml", "--rayleigh", "4.5,2.25e-6",
            "-n", "2000", "--method", "fast", "-o", str(out)]

    def in_process():
        t0 = time.perf_counter()
        s = load_structure("models/thesis_plate.toml")
        sys_ = PiezoPlant(s, rayleigh=(4.5, 2.25e-6)).select(["actuator"], ["sensor"])
        write_frf(out, sys_.frequency_response(2 * np.pi * np.geomspace(45.0, 2000.0, 2000), "fast"))
        return time.perf_counter() - t0

    def command(argv):
        t0 = time.perf_counter()
        subprocess.run(argv, env=env, check=True, capture_output=True, timeout=900)
        return time.perf_counter() - t0

    in_process()
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        time.sleep(0.5)
        startup = min(command([sys.executable, "-c", "import avc.cli, avc.systems.plant, control, scipy.sparse.linalg"])
                      for _ in range(2))
        t_cmd = min(command(args) for _ in range(2))
        t_api = min(in_process() for _ in range(2))
    finally:
        for p in busy:
            p.kill()
            p.wait()
    assert t_cmd <= 1.5 * t_api + startup, (t_cmd, t_api, startup)
