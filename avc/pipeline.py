"""The main job behind ``avc run``: model -> ROM -> controller -> circuits, a report folder.

Every step is a call of :mod:`avc.api`. A step that raises a :class:`~avc.errors.UserError` or
:class:`~avc.errors.NumericalError` is recorded as failed with its message; the steps that need it
are skipped with the reason; the others still run. Every run option is checked before any work
(:func:`run_options`). The folder is built in a temporary sibling and moved onto ``out`` only
when the report is complete (:class:`avc.io.files.FolderOutput`): an existing folder is replaced
whole or not at all, and only if avc wrote it as a run report and it holds nothing else. A run
that fails does not replace a good report: it goes to ``OUT-failed`` unless ``replace_failed``.
A model that cannot be built raises before anything is written.

References
----------
Thesis Sections 3.1-3.6 (the workflow of the case study); ``docs/pipeline.md``.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from avc import api
from avc.errors import InvalidRequestError, NumericalError, UserError
from avc.io.files import atomic_write
from avc.progress import quiet, silenced
from avc.threads import limited
from avc.tuning.defaults import DESIGN

#: Run options, settable with ``--set run.NAME=VALUE``; the design's come from
#: :data:`avc.tuning.defaults.DESIGN` (``prototypes``: 1 designs for the diagnosed prototypes too,
#: 0 for the nominal model only; ``controllers``: 1 designs D, PPF, IRC and the H2 sweep beside the
#: PD; ``tradeoff_points``: Ms limits of the PD trade-off curve, 0 for none).
OPTIONS = {"poles": 8, "zeros": None, "fmin_hz": 45.0, "fmax_hz": 2000.0, "points": 2000,
           "ms_max": DESIGN["ms_max"], "starts": DESIGN["starts"], "scan": DESIGN["scan"], "prototypes": 1,
           "controllers": 1, "tradeoff_points": 9, "dt_s": 20e-6, "steps": 10_000,
           "sim_modes": 40, "full_steps": 1000, "step_volts": DESIGN["disturbance"], "mode_pictures": 3,
           "parallel": 1, "settling_max": DESIGN["settling_max"]}
#: What ``--quick`` changes.
QUICK = {"points": 400, "steps": 2500, "full_steps": 200, "starts": 2, "scan": 64, "tradeoff_points": 5}
#: The values each option may take: (integer?, smallest, largest, why); a limit name of
#: :mod:`avc.io.limits` as the largest is read from there.
RULES = {
    "poles": (True, 1, 40, "poles of the ROM"),
    "zeros": (True, 0, 39, "zeros of the ROM (fewer than the poles)"),
    "fmin_hz": (False, 1e-3, 1e9, "lowest FRF frequency (Hz)"),
    "fmax_hz": (False, 1e-3, 1e9, "highest FRF frequency (Hz), above fmin_hz"),
    "points": (True, 20, "frf_points", "FRF points"),
    "ms_max": (False, 1.0, 100.0, "sensitivity limit: Ms >= 1 for every loop whose gain falls off, so "
                                  "it must exceed 1"),
    "kp_max": (False, 0.0, 1e9, "upper bound of Kp (> 0)"),
    "kd_max": (False, 0.0, 1e3, "upper bound of Kd in s (> 0)"),
    "dt_s": (False, 1e-9, 1e-2, "sample time of the simulated loop (s)"),
    "steps": (True, 10, "steps", "simulated steps"),
    "sim_modes": (True, 1, "modes", "modes of the simulated modal path"),
    "full_steps": (True, 10, "steps", "full-order steps of the check"),
    "step_volts": (False, -1e3, 1e3, "disturbance step (V)"),
    "mode_pictures": (True, 0, 50, "mode-shape pictures"),
    "parallel": (True, 0, 1, "1: work beside the steps in worker processes (Linux, 2 or more cores); 0: none"),
    "settling_max": (False, 0.0, 1e3, "settling-time limit (s) of the sensor voltage within 70 mV after the step, "
                                      "for every design (default: none)"),
}
_OPEN = {"ms_max", "kp_max", "kd_max", "settling_max"}          # the smallest value itself is not allowed


@dataclass
class StepRecord:
    """One step of the run: status ``ok``, ``failed`` or ``skipped``, time, message, summary."""

    name: str
    title: str
    needs: tuple
    status: str = "pending"
    seconds: float = 0.0
    message: str = ""
    summary: dict = field(default_factory=dict)
    numerical: bool = False

    def to_dict(self) -> dict:
        return {"title": self.title, "status": self.status, "seconds": round(self.seconds, 3),
                "message": self.message, "needs": list(self.needs), "result": self.summary}


@dataclass
class RunResult:
    """The outcome of :func:`run_pipeline`: step records, the folder and the exit status."""

    out: Path
    steps: list
    values: dict
    exit_status: int

    def step(self, name) -> StepRecord:
        return next(s for s in self.steps if s.name == name)


class _Jobs:
    """Work done beside the steps in forked worker processes (Linux with two or more cores): each job's
    outcome (its value, or the ``UserError``/``NumericalError`` it raised) comes back pickled through a
    pipe; at most :data:`WORKERS` run at once, and a job started while they are busy runs at once in
    the run's own process (the run never waits for a free worker). Disabled (``run.parallel = 0``, no
    ``fork``, one core), every job runs when it is started. A job's inputs are the parent's memory at
    the fork: it may use any object, and returns only what pickles."""

    def __init__(self, enabled):
        self.enabled = bool(enabled) and hasattr(os, "fork") and sys.platform.startswith("linux") \
            and (os.cpu_count() or 1) > 1
        self.jobs, self.running = {}, []

    def start(self, key, fn):
        self._reap()
        if not self.enabled or len(self.running) >= WORKERS:
            self.jobs[key] = _outcome(fn)
            return
        sys.stdout.flush()
        sys.stderr.flush()
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:                                    # the worker: do the job, send the outcome, end
            os.close(r)
            for k in self.running:                      # the other workers' pipes are the parent's
                os.close(self.jobs[k][1])
            self.enabled, self.jobs, self.running = False, {}, []     # its own jobs run in it
            try:
                data = pickle.dumps(_outcome(fn))
            except BaseException:                       # noqa: B036 - a bug (or an interrupt) goes back as text
                data = pickle.dumps(("bug", traceback.format_exc()))
            with os.fdopen(w, "wb") as f:
                f.write(data)
            os._exit(0)
        os.close(w)
        self.jobs[key] = (pid, r)
        self.running.append(key)

    def _reap(self):
        """Collect the workers that have sent their outcome (without waiting for the others)."""
        import select
        for key in list(self.running):
            ready, _, _ = select.select([self.jobs[key][1]], [], [], 0)
            if ready:
                self._finish(key)

    def _finish(self, key):
        pid, r = self.jobs[key]
        with os.fdopen(r, "rb") as f:
            data = f.read()
        os.waitpid(pid, 0)
        self.running.remove(key)
        self.jobs[key] = pickle.loads(data) if data else ("bug", "the worker process ended without a result")

    def result(self, key):
        """The job's value; its ``UserError``/``NumericalError`` raised again; a bug as RuntimeError."""
        if key in self.running:
            self._finish(key)
        kind, value = self.jobs.pop(key)
        if kind == "ok":
            return value
        if kind == "error":
            raise value
        raise RuntimeError(f"a worker process of avc run failed:\n{value}")

    def pending(self):
        return list(self.jobs)


#: Worker processes at once beside the run's own (the run and its longest jobs share two cores).
WORKERS = 2


def _outcome(fn):
    try:
        return ("ok", fn())
    except (UserError, NumericalError) as exc:
        return ("error", exc)


class _Context:
    def __init__(self, folder, options, progress):
        self.dir, self.opt, self.progress = folder, options, progress
        self.values, self.files = {}, []
        self.jobs = _Jobs(options.get("parallel", 1))

    def write(self, name, text):
        atomic_write(self.dir / name, text)
        self.files.append(name)

    def added(self, *names):
        self.files.extend(names)
        return names

    def figure(self, name, fn, *args, **kwargs):
        """Figure ``name`` of the folder drawn by ``fn(*args, **kwargs)`` in a worker (:class:`_Jobs`);
        every figure is waited for before the report is written."""
        self.jobs.start(f"figure {name}", lambda: fn(*args, **kwargs) and None)
        self.files.append(name)

    def wait_figures(self):
        for key in [k for k in self.jobs.pending() if k.startswith("figure ")]:
            self.jobs.result(key)


def run_options(overrides, quick=False):
    """Split ``--set`` overrides into model keys and ``run.*`` options (defaults :data:`OPTIONS`),
    every option checked against :data:`RULES` before any work."""
    from avc.io import limits
    opt = dict(OPTIONS, **(QUICK if quick else {}))
    model_keys = []
    for key, value in overrides:
        if not key.startswith("run."):
            model_keys.append((key, value))
            continue
        name = key[4:]
        if name not in OPTIONS:
            raise InvalidRequestError(f"unknown run option; expected one of {', '.join(OPTIONS)}",
                                      key=f"--set {key}")
        integer, low, high, what = RULES[name]
        if isinstance(value, bool) or not isinstance(value, int if integer else (int, float)) \
                or not math.isfinite(value):
            raise InvalidRequestError(f"expected {'an integer' if integer else 'a finite number'} "
                                      f"({what}), got {value!r}", key=f"--set {key}")
        if isinstance(high, str):
            limits.check(high, value, f"run.{name} = {value}", key=f"--set {key}")
            high = math.inf
        if not (low < value if name in _OPEN else low <= value) or value > high:
            bound = f"> {low:g}" if name in _OPEN else f">= {low:g}"
            raise InvalidRequestError(f"expected {bound} and <= {high:g} ({what}), got {value!r}",
                                      key=f"--set {key}")
        opt[name] = value
    if not opt["fmin_hz"] < opt["fmax_hz"]:
        raise InvalidRequestError(f"fmin_hz ({opt['fmin_hz']:g}) must be below fmax_hz "
                                  f"({opt['fmax_hz']:g})", key="--set run.fmin_hz")
    if opt["zeros"] is not None and opt["zeros"] >= opt["poles"]:
        raise InvalidRequestError(f"zeros ({opt['zeros']}) must be fewer than poles ({opt['poles']})",
                                  key="--set run.zeros")
    return model_keys, opt


def run_pipeline(model, out: Path, overrides=(), quick=False, progress=True,
                 replace_failed=False) -> RunResult:
    """Run every step on ``model`` (default ``models/thesis_plate.toml``) into folder ``out``.

    ``out`` must be new, empty or a report avc wrote (and nothing else).  If the run fails and
    ``out`` holds a good report, that report is kept and this one goes to ``OUT-failed``, unless
    ``replace_failed``; :attr:`RunResult.out` says where it went.
    """
    from avc.commands.fem import default_model
    from avc.io.files import Outputs
    model = Path(model) if model else default_model()
    model_keys, opt = run_options(overrides, quick)
    with Outputs(inputs=[model]) as outputs:
        folder = outputs.folder(out, "run")
        keep_good = (folder.previous is not None and folder.previous["status"] == "ok"
                     and not replace_failed)
        failed_out = Path(out).with_name(Path(out).name + "-failed") if keep_good else None
        if failed_out is not None:
            folder.check(failed_out)                # where a failed run would go: checked now
        ctx = _Context(folder.staging, opt, progress and not quiet())     # AVC_QUIET: no step lines
        _import_libraries(ctx)
        # one BLAS/OpenMP thread in the run and in its workers (AVC_THREADS or --threads ask for
        # more): their threads would spin against each other on the shared cores
        with silenced(), limited():     # silenced: the run's own step lines, not the API's bars
            records = _run_steps(ctx, model, model_keys)
        status = _exit_status(records)
        _write_outputs(ctx, records, model, overrides, quick)
        folder.status = "ok" if status == 0 else "failed"
        if status and failed_out is not None:
            folder.retarget(failed_out)
    return RunResult(folder.path, records, ctx.values, status)


#: The modules the steps use (the figures' matplotlib, CasADi, python-control, the solvers): imported
#: before the first step, so that a step's time is its work, the same from the command as from a
#: script that has imported them (``bench_pipeline``), and the workers inherit them.
_LIBRARIES = ("avc.plots.modes", "avc.plots.systems", "avc.plots.identify", "avc.plots.control",
              "avc.plots.pipeline", "avc.plots.circuits", "avc.tuning.design", "avc.tuning.lqg",
              "avc.tuning.controllers", "avc.identify", "avc.simulate", "avc.circuits.realise",
              "avc.circuits.standard", "avc.circuits.ngspice", "avc.cuf.export", "avc.gap.control",
              "scipy.sparse.linalg", "casadi")


def _import_libraries(ctx):
    import importlib
    t0 = time.perf_counter()
    for name in _LIBRARIES:
        importlib.import_module(name)
    ctx.values["imports_s"] = time.perf_counter() - t0


def _run_steps(ctx, model, model_keys):
    records = [StepRecord(name, title, needs) for name, title, needs, _ in STEPS]
    by_name = {r.name: r for r in records}
    fns = {name: fn for name, _, _, fn in STEPS}
    t_run = time.perf_counter()
    number = {r.name: i for i, r in enumerate(records, 1)}

    def tag(rec):
        return f"{number[rec.name]:2d}/{len(records)}"

    def launch_ready():
        """Start the background steps whose needs are done (in a worker: see :data:`BACKGROUND`)."""
        for rec in records:
            if rec.name in BACKGROUND and rec.status == "pending" and ctx.jobs.enabled \
                    and all(by_name[n].status == "ok" for n in rec.needs):
                rec.status = "running"
                _say(ctx, f"{tag(rec)} {rec.title} (in a worker) ...")
                ctx.jobs.start(f"step {rec.name}", _step_job(ctx, fns[rec.name]))

    for rec in records:
        if rec.status == "running":
            continue
        missing = [n for n in rec.needs if by_name[n].status != "ok"]
        if missing:
            rec.status = "skipped"
            rec.message = "needs " + ", ".join(f"'{n}' ({by_name[n].status})" for n in missing)
            _say(ctx, f"{tag(rec)} {rec.name}: skipped ({rec.message})")
            continue
        if rec.name != "build":          # a model that cannot be built gives one error line only
            _say(ctx, f"{tag(rec)} {rec.title} ...")
        t0 = time.perf_counter()
        try:
            rec.summary = fns[rec.name](ctx, model, model_keys) if rec.name == "build" else fns[rec.name](ctx)
            rec.status = "ok"
        except (UserError, NumericalError) as exc:
            if rec.name == "build":
                raise
            rec.status, rec.message = "failed", f"{type(exc).__name__}: {exc}"
            rec.numerical = isinstance(exc, NumericalError)
        rec.seconds = time.perf_counter() - t0
        _say(ctx, f"{tag(rec)} {rec.name}: {rec.status} in {rec.seconds:.1f} s"
                  + (f" ({rec.message})" if rec.message else ""))
        if rec.name == "build" and ctx.jobs.enabled:
            _prefetch_design_plants(ctx)
        launch_ready()
    in_workers = [rec.name for rec in records if rec.status == "running"]
    for rec in records:
        if rec.status == "running":
            try:
                rec.summary, files, rec.seconds = ctx.jobs.result(f"step {rec.name}")
                ctx.files.extend(files)
                rec.status = "ok"
            except (UserError, NumericalError) as exc:
                rec.status, rec.message = "failed", f"{type(exc).__name__}: {exc}"
                rec.numerical = isinstance(exc, NumericalError)
            _say(ctx, f"{tag(rec)} {rec.name}: {rec.status} in {rec.seconds:.1f} s (in a worker)"
                      + (f" ({rec.message})" if rec.message else ""))
    ctx.wait_figures()
    ctx.values["wall_s"] = time.perf_counter() - t_run
    ctx.values["in_workers"] = in_workers
    _say(ctx, f"all steps: {ctx.values['wall_s']:.1f} s")
    return records


#: Steps run in a worker process beside the others when ``run.parallel`` is 1 (:class:`_Jobs`): no
#: later step reads what they leave in the context, only their files and their summary.
BACKGROUND = ("tradeoff", "loop_margins", "step_reduced", "full_check")


def _step_job(ctx, fn):
    """A background step as a job: ``(summary, files written, seconds)`` (its figures drawn in the
    worker)."""
    def job():
        t0 = time.perf_counter()
        first = len(ctx.files)
        summary = fn(ctx)
        return summary, ctx.files[first:], time.perf_counter() - t0
    return job


def _prefetch_design_plants(ctx):
    """Start the design plants (the full model and the diagnosed prototypes: four modal analyses, the
    ROM not needed) in a worker right after the build, for the tune step (:func:`_design_plants`)."""
    model = ctx.values["model"]
    use = "auto" if ctx.opt["prototypes"] else False
    ctx.jobs.start("design plants", lambda: _plants_data(api.design_plants(model, use_prototypes=use)))
    ctx.values["design plants prefetched"] = True


def _plants_data(plants):
    """The matrices of a :class:`avc.api.DesignPlants` (what pickles: python-control systems do not)."""
    def mats(sys):
        return None if sys is None else tuple(np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
    return {"plants": [mats(p) for p in plants.plants], "names": plants.names, "analog": mats(plants.analog),
            "sources": plants.sources}


def _design_plants(ctx):
    """The design plants of the run, from the worker that started after the build or built here."""
    import control
    use = "auto" if ctx.opt["prototypes"] else False
    rom = ctx.values["plant"]
    if not ctx.values.pop("design plants prefetched", False):
        return api.design_plants(ctx.values["model"], rom=rom, use_prototypes=use)
    d = ctx.jobs.result("design plants")
    return api.DesignPlants([control.ss(*m) for m in d["plants"]], d["names"],
                            None if d["analog"] is None else control.ss(*d["analog"]),
                            {"ROM": api.ROM_SOURCE, **d["sources"]}, rom)


def _say(ctx, text):
    if ctx.progress:
        print(f"[avc run] {text}", file=sys.stderr, flush=True)


def _exit_status(records) -> int:
    failed = [r for r in records if r.status == "failed"]
    if not failed:
        return 0
    return 3 if any(r.numerical for r in failed) else 2


# --- the steps: each calls avc.api, writes its files into ctx.dir, returns a JSON summary ---

def _build(ctx, model, model_keys):
    m = api.build(model, model_keys)
    ctx.values["model"] = m
    ctx.write(m.path.name, m.text)
    return {"model": m.name, "file": m.path.name, "overrides": [[k, v] for k, v in model_keys],
            "nodes": m.structure.n_nodes, "dofs": m.structure.n_dofs}


def _modes(ctx):
    from avc.cuf.export import write_mesh
    from avc.plots.modes import plot_mode
    m = ctx.values["model"]
    r = api.modes(m)
    ctx.values["modes"] = r
    for i in range(min(int(ctx.opt["mode_pictures"]), len(r.frequencies_hz))):
        name = f"mode{i + 1}.png"
        ctx.figure(name, plot_mode, m.structure, r.shapes[:, i], ctx.dir / name,
                   f"mode {i + 1}: {r.frequencies_hz[i]:.2f} Hz ({r.kinds[i]})")
    write_mesh(m.structure, ctx.dir / "modes.vtu", r.shapes)
    ctx.added("modes.vtu")
    return {"modes": [{"f_hz": float(f), "kind": k} for f, k in zip(r.frequencies_hz, r.kinds)],
            "electrodes": "open"}


def _frf(ctx):
    from avc.io.frf import write_frf
    from avc.plots.systems import plot_bode
    f = np.geomspace(ctx.opt["fmin_hz"], ctx.opt["fmax_hz"], int(ctx.opt["points"]))
    r = api.frf(ctx.values["model"], freqs_hz=f)
    ctx.values["frf"] = r
    write_frf(ctx.dir / "frf.csv", r.frd)
    modes = ctx.values.get("modes")
    marks = [] if modes is None else [x for x in modes.frequencies_hz if f[0] <= x <= f[-1]]
    ctx.added("frf.csv")
    ctx.figure("frf.png", plot_bode, r.frd, ctx.dir / "frf.png", f"{r.input} -> {r.output}, Rayleigh {r.rayleigh}",
               marks)
    return r.to_dict()


def _fit(ctx):
    import control

    from avc.io.tfjson import write_tf_json
    from avc.plots.identify import plot_fit
    frd = ctx.values["frf"].frd
    r = api.fit(frd, int(ctx.opt["poles"]), ctx.opt["zeros"])
    summary = r.to_dict()
    write_tf_json(ctx.dir / "fit.json", r.tf, **summary)
    ctx.added("fit.json")
    ctx.figure("fit.png", plot_fit, frd, r, ctx.dir / "fit.png", f"{r.n_poles}-pole ROM: fit {r.fit_percent:.2f} %")
    sign = api.polarity(r.tf)
    static = ctx.values["frf"].static_gain
    if sign * static <= 0:
        raise NumericalError(f"the ROM's static gain has the sign {sign:+d}, the model's ({static:.4g} V/V) "
                             "the other: the fit is wrong at low frequency; the loop polarity is undefined")
    ctx.values.update(fit=r, plant=sign * r.tf, polarity=sign)
    summary.update(dc_gain_raw=float(np.real(control.dcgain(r.tf))), polarity=sign,
                   dc_gain_loop=float(np.real(control.dcgain(sign * r.tf))))
    return summary


def _margins(ctx):
    from avc.plots.control import plot_margins
    a = api.margins(ctx.values["plant"])
    ctx.figure("margins_plant.png", plot_margins, a.loop, a.margins, a.sensitivity, ctx.dir / "margins_plant.png")
    return a.to_dict()


def _zn(ctx):
    d = api.ziegler_nichols(ctx.values["plant"])
    ctx.values["zn"] = d.controller
    return d.to_dict()


def _design_options(ctx) -> dict:
    o = ctx.opt
    return {"ms_max": o["ms_max"], "starts": int(o["starts"]), "scan": int(o["scan"]), "ts": o["dt_s"],
            "disturbance": o["step_volts"], "settling_max": o["settling_max"]}


def _tune(ctx):
    from avc.tuning.design import check_options
    check_options(**_design_options(ctx))          # refused before the plants are built
    plants = _design_plants(ctx)
    ctx.values["design_plants"] = plants
    r = api.tune(plants, controller="pd", **_design_options(ctx))
    ctx.values["designs"] = {"PD": r}
    ctx.values["tuned"] = r.controller
    rom = api.evaluate([plants.rom], r.controller, names=["ROM"], analog=plants.analog, ms_max=ctx.opt["ms_max"],
                       ts=ctx.opt["dt_s"], disturbance=ctx.opt["step_volts"])[0]
    return r.to_dict() | {"sources": plants.sources, "rom_check": rom.to_dict()}


def _designs(ctx):
    """D, PPF and IRC designed like the PD, the H2 sweep, and every controller evaluated on every
    plant: the comparison, the per-mode table and the closed-loop FRF overlay."""
    from avc.plots.control import plot_closed_loop_frf
    plants, designs = ctx.values["design_plants"], dict(ctx.values["designs"])
    failed = {}
    if ctx.opt["controllers"]:
        opts = _design_options(ctx)
        # the PPF (the longest) first, into a free worker if there is one; the others meanwhile here
        jobs = {"PPF": lambda: api.design(plants, controller="ppf", **opts),
                "D": lambda: api.design(plants, controller="d", **opts),
                "IRC": lambda: api.design(plants, controller="irc", **opts),
                "H2 (LQG)": lambda: api.h2_design(plants, **opts)}
        for name, job in jobs.items():
            ctx.jobs.start(f"design {name}", job)
        for name in ("D", "PPF", "IRC", "H2 (LQG)"):
            try:
                r = ctx.jobs.result(f"design {name}")
            except (UserError, NumericalError) as exc:
                failed[name] = f"{type(exc).__name__}: {exc}"
                continue
            if r is None:
                failed[name] = "no design of the sweep meets the limits"
            else:
                designs[name] = r
    ctx.values["designs"] = designs
    controllers = {name: r.controller for name, r in designs.items()}
    thesis, ratio = _thesis(ctx)
    others = dict(thesis)
    if ctx.values.get("zn") is not None and ctx.values["zn"].tau is not None:
        others["Ziegler-Nichols"] = ctx.values["zn"]
    evaluated = plants.with_rom()
    checks = {name: api.evaluate(evaluated, c, ms_max=ctx.opt["ms_max"], ts=ctx.opt["dt_s"],
                                 disturbance=ctx.opt["step_volts"])
              for name, c in {**controllers, **others}.items()}
    # the closed-loop FRF of the full model under every designed controller
    from avc.analysis.response import LoopResponse
    full = plants.plants[plants.names.index("full model")]
    w = 2 * np.pi * np.geomspace(ctx.opt["fmin_hz"], ctx.opt["fmax_hz"], 1500)
    g = LoopResponse(full)(w)
    closed = {name: g / (1 + c.response(w) * g) for name, c in controllers.items()
              if all(ch.stable for ch in checks[name])}
    ctx.figure("closed_loop_frf.png", plot_closed_loop_frf, w, g, closed, ctx.dir / "closed_loop_frf.png",
               "full model: disturbance at the actuator -> sensor, open loop and each design")
    ctx.write("closed_loop_frf.csv", _csv({"f_hz": w / (2 * np.pi), "open_dB": 20 * np.log10(np.abs(g))}
                                          | {f"{k.replace(' ', '_')}_dB": 20 * np.log10(np.abs(h))
                                             for k, h in closed.items()}))

    def worst(name):          # over the plants designed for (the ROM is evaluated, not designed for)
        return min(min(ch.target_zeta) for ch in checks[name] if ch.name in plants.names)
    pd = worst("PD")
    ok = [n for n in controllers if all(ch.ok for ch in checks[n] if ch.name in plants.names)]
    best = max(ok, key=worst) if ok else None
    return {"designs": {name: r.to_dict() for name, r in designs.items()}, "failed": failed,
            "evaluation": {name: [ch.to_dict() for ch in chs] for name, chs in checks.items()},
            "laws": {name: api.describe_controller(c) for name, c in {**controllers, **others}.items()},
            "plants": evaluated.names, "design_plants": plants.names, "plant_gain_ratio": ratio,
            "designed": list(controllers),
            "pd_worst_zeta": pd, "best": best, "best_worst_zeta": None if best is None else worst(best),
            "goal_met": best is not None and worst(best) >= 2 * pd}


def _thesis(ctx):
    """The thesis's PDs mapped by the plant-gain ratio (:func:`avc.api.thesis_controllers`), once."""
    if "thesis" not in ctx.values:
        ctx.values["thesis"] = api.thesis_controllers(ctx.values["model"], delay=ctx.opt["dt_s"])
    return ctx.values["thesis"]


def _tradeoff(ctx):
    """The PD designed on the full model at a sequence of Ms limits, with all the limits and with the
    Ms limit and stability only; the chosen PD and the thesis's mapped PDs evaluated on the same loop."""
    from avc.plots.control import plot_tradeoff
    n = int(ctx.opt["tradeoff_points"])
    if n <= 0:
        return {"points": [], "skipped": "run.tradeoff_points = 0"}
    plants = ctx.values["design_plants"]
    full = plants.plants[plants.names.index("full model")]
    curves = api.pd_tradeoff(plants, n, **_design_options(ctx))
    thesis, ratio = _thesis(ctx)
    marks, rows = {}, []
    for label, c in {"chosen PD (all plants)": ctx.values["tuned"], **thesis}.items():
        ch = api.evaluate([full], c, names=["full model"], analog=plants.analog, ts=ctx.opt["dt_s"],
                          disturbance=ctx.opt["step_volts"])[0]
        if ch.stable_continuous:
            marks[label] = (ch.Ms, min(ch.target_zeta))
        rows.append({"label": label, "Ms": ch.Ms, "worst_zeta": min(ch.target_zeta), "stable": ch.stable,
                     "stable_analog": ch.stable_analog, "peak_actuator": ch.peak_actuator,
                     "law": api.describe_controller(c)})
    ctx.figure("tradeoff.png", plot_tradeoff, {k: [(ms, z) for _, ms, z, _ in c.points()] for k, c in curves.items()},
               marks, ctx.dir / "tradeoff.png", f"PD on the full model (thesis gains mapped by {ratio:.4f})")
    return {"curves": {k: c.to_dict() for k, c in curves.items()}, "marks": rows, "plant_gain_ratio": ratio}


def _controllers(ctx) -> dict:
    out = {"Ziegler-Nichols": ctx.values.get("zn"), "tuned": ctx.values.get("tuned")}
    return {k: v for k, v in out.items() if v is not None}


def _loop_margins(ctx):
    """Margins and sensitivity of the Ziegler-Nichols and the tuned PD on the ROM, and of the tuned PD
    on the full model (with its exact loop delay)."""
    from avc.plots.control import plot_margins
    out = {}
    for label, c in _controllers(ctx).items():
        a = api.margins(ctx.values["plant"], c)
        out[label] = a.to_dict()
        if label == "tuned":
            ctx.figure("margins_tuned.png", plot_margins, a.loop, a.margins, a.sensitivity,
                       ctx.dir / "margins_tuned.png")
    plants = ctx.values.get("design_plants")
    if plants is not None and "tuned" in out:
        full = plants.plants[plants.names.index("full model")]
        out["tuned, full model"] = api.margins(full, ctx.values["tuned"]).to_dict()
    return out


def _step_reduced(ctx):
    from avc.plots.pipeline import plot_step_responses
    from avc.tuning import PDController
    volts = ctx.opt["step_volts"]
    runs = {"open loop": api.step_response(ctx.values["plant"], PDController(0.0, 0.0), amplitude=volts)}
    runs.update({label: api.step_response(ctx.values["plant"], c, amplitude=volts)
                 for label, c in _controllers(ctx).items()})
    ctx.figure("step_reduced.png", plot_step_responses, runs, ctx.dir / "step_reduced.png")
    t = next(iter(runs.values())).t
    cols = {"time_s": t} | {f"{k.replace(' ', '_')}_sensor_V": r.y for k, r in runs.items()}
    ctx.write("step_reduced.csv", _csv(cols))
    return {k: r.metrics for k, r in runs.items()}


def _simulate(ctx):
    from avc.plots.pipeline import plot_simulation
    sampled = api.sampled_plant(ctx.values["model"], "modal", ctx.opt["dt_s"], int(ctx.opt["sim_modes"]))
    if sampled.sensor_sign != ctx.values["polarity"]:
        raise NumericalError(f"the model's static actuator -> sensor sign ({sampled.sensor_sign:+d}) differs "
                             f"from the ROM's ({ctx.values['polarity']:+d}): the loop polarity is ambiguous")
    ctx.values["sampled"] = sampled
    stability = {label: api.sampled_stability(sampled, c) for label, c in _controllers(ctx).items()}
    sim = api.simulate(sampled, ctx.values["tuned"], int(ctx.opt["steps"]), ctx.opt["step_volts"])
    ctx.values["simulation"] = sim
    ctx.write("simulation.csv", _csv(sim.columns()))
    ctx.figure("simulation.png", plot_simulation, sim, ctx.dir / "simulation.png")
    return sim.to_dict() | {"sampled_stability": stability}


def _full_check(ctx):
    from avc.plots.pipeline import plot_simulation
    n = int(ctx.opt["full_steps"])
    full_plant = api.sampled_plant(ctx.values["model"], "full", ctx.opt["dt_s"])
    full = api.simulate(full_plant, ctx.values["tuned"], n, ctx.opt["step_volts"])
    modal = api.simulate(ctx.values["sampled"], ctx.values["tuned"], n, ctx.opt["step_volts"])
    ctx.write("simulation_full.csv", _csv(full.columns()))
    ctx.figure("simulation_full.png", plot_simulation, modal, ctx.dir / "simulation_full.png", full=full)
    return {"steps": n, "nrmse_modal_vs_full": api.compare_simulations(full, modal),
            "peak_actuator_V": float(np.max(np.abs(full.result.actuator)))}


def _netlists(ctx):
    from avc.circuits.bom import bill_of_materials, bom_csv
    from avc.circuits.standard import pd_standard, rlc_standard
    from avc.plots.circuits import plot_schematic
    nets = api.netlists(ctx.values["plant"], ctx.values["tuned"])
    ctx.values["netlists"] = nets
    for name, text in nets.decks().items():
        ctx.write(name, text)
    band = (ctx.opt["fmin_hz"], ctx.opt["fmax_hz"])
    std = {"pd": pd_standard(nets.pd_values, "E24", band),
           "rlc": rlc_standard(nets.rlc_design, nets.rlc.opamp, "E24", band)}
    for key, net in (("pd", nets.pd), ("rlc", nets.rlc)):
        ctx.write(f"{key}.bom.csv", bom_csv(bill_of_materials(net, std[key].parts)))
        ctx.figure(f"{key}_schematic.png", plot_schematic, net, ctx.dir / f"{key}_schematic.png")
    # every other designed controller as op-amp sections (avc.circuits.realise)
    from avc.circuits.spice import write_spice
    circuits = {}
    for name, r in ctx.values.get("designs", {}).items():
        if name == "PD":
            continue
        slug = _CIRCUIT_FILES.get(name, name.lower())
        cc = api.controller_circuit(name, r.controller)
        ctx.write(f"{slug}.cir", write_spice(cc.netlist))
        ctx.write(f"{slug}.bom.csv", bom_csv(bill_of_materials(cc.netlist, cc.standard.choices)))
        ctx.figure(f"{slug}_schematic.png", plot_schematic, cc.netlist, ctx.dir / f"{slug}_schematic.png")
        circuits[name] = cc
    ctx.values["circuits"] = circuits
    v = nets.pd_values
    return {"pd": {"r_in": v.r_in, "r_p": v.r_p, "c_d": v.c_d, "r_d": v.r_d, "c_f": v.c_f,
                   "kp": v.kp, "kd": v.kd, "filter_hz": v.filter_hz, "opamps": nets.pd.opamp_count()},
            "rlc_modes": len(nets.rlc_design.modes), "rlc_opamps": nets.rlc.opamp_count(),
            "decks": list(nets.decks()) + [f"{_CIRCUIT_FILES.get(n, n.lower())}.cir" for n in circuits],
            "standard": {k: d.to_dict() for k, d in std.items()},
            "controllers": {n: dict(cc.to_dict(), deck=f"{_CIRCUIT_FILES.get(n, n.lower())}.cir")
                            for n, cc in circuits.items()}}


#: Deck names of the designed controllers' circuits.
_CIRCUIT_FILES = {"D": "d", "PPF": "ppf", "IRC": "irc", "H2 (LQG)": "h2"}


def _spice(ctx):
    from avc.plots.pipeline import plot_spice
    nets = ctx.values["netlists"]
    band = (ctx.opt["fmin_hz"], ctx.opt["fmax_hz"])
    check = api.spice_check(nets, band)
    controllers = {name: api.spice_check_controller(cc, band) for name, cc in ctx.values.get("circuits", {}).items()}
    ctx.figure("spice.png", plot_spice, check, nets, ctx.dir / "spice.png",
               {n: c["curve"] for n, c in controllers.items()},
               {n: cc.controller for n, cc in ctx.values.get("circuits", {}).items()})
    return {k: v for k, v in check.items() if k != "curves"} | {
        "controllers": {n: {k: v for k, v in c.items() if k != "curve"} for n, c in controllers.items()}}


def _csv(columns: dict) -> str:
    rows = np.column_stack(list(columns.values()))
    return "\n".join([",".join(columns)] + [",".join(f"{x:.10g}" for x in r) for r in rows]) + "\n"


STEPS = (
    ("build", "FEM build", (), _build),
    ("modes", "modal analysis and mode-shape pictures", ("build",), _modes),
    ("frf", "actuator -> sensor FRF (Rayleigh damping)", ("build",), _frf),
    ("fit", "reduced-order model by tfest", ("frf",), _fit),
    ("margins", "margins and sensitivity of the plant", ("fit",), _margins),
    ("ziegler_nichols", "Ziegler-Nichols PD", ("fit",), _zn),
    ("tune", "PD designed for damping on the full model and the prototypes", ("fit",), _tune),
    ("designs", "D, PPF, IRC and H2 designs; every controller on every plant", ("tune",), _designs),
    ("tradeoff", "PD trade-off: target-mode damping against Ms", ("tune",), _tradeoff),
    ("loop_margins", "margins of the controlled loops", ("tune",), _loop_margins),
    ("step_reduced", "closed-loop step response of the ROM (python-control)", ("tune",), _step_reduced),
    ("simulate", "full model in the sampled loop (modal path)", ("tune",), _simulate),
    ("full_check", "full-order check of the sampled loop (HHT)", ("simulate",), _full_check),
    ("netlists", "PD and RLC netlists", ("tune",), _netlists),
    ("spice", "ngspice runs against python-control", ("netlists",), _spice),
)

def _write_outputs(ctx, records, model, overrides, quick):
    from avc.report.run import build_report
    results = {"model": str(model), "overrides": [[k, v] for k, v in overrides], "quick": quick,
               "options": ctx.opt, "polarity": ctx.values.get("polarity"),
               "exit_status": _exit_status(records),
               "timings_s": {r.name: round(r.seconds, 3) for r in records},
               "wall_s": round(ctx.values.get("wall_s", sum(r.seconds for r in records)), 3),
               "imports_s": round(ctx.values.get("imports_s", 0.0), 3),
               "in_workers": ctx.values.get("in_workers", []),
               "steps": {r.name: r.to_dict() for r in records}}
    ctx.write("results.json", json.dumps(_plain(results), indent=2) + "\n")
    report = build_report(ctx, records)
    ctx.write("report.md", report.markdown())
    atomic_write(ctx.dir / "report.html", report.html(ctx.dir))


def _plain(x):
    """JSON-ready: numpy scalars and arrays to Python, non-finite floats to strings."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else str(float(x))
    if isinstance(x, (complex, np.complexfloating)):
        return [_plain(x.real), _plain(x.imag)]
    return x
