"""Controller design for damping: the target modes' worst closed-loop damping, on every plant.

Decision variables: the parameters of a controller family (:mod:`avc.tuning.controllers`: PD, D,
PPF, IRC), scaled (``p / ref`` or ``ln(p / ref)``), and the epigraph variable ``t``.

Objectives (``objective=``):

* ``"damping"`` (default): maximise ``t <= zeta_i`` over the closed-loop eigenvalues of the target
  modes on every plant, and over the controller's own resonances (a PPF filter's pole); an
  eigenvalue belongs to a mode by its participation factors in the mode's two states
  (:func:`avc.tuning.loops.modes_of`), so a torsion mode the patches cannot see is never a target
  and a PPF pair that shares a mode counts twice;
* ``"peak"``: minimise the worst peak of ``|G / (1 + C G)|`` around each target mode relative to
  the open loop's (the attenuation in dB is ``-10 log10`` of it);
* ``"decay"``: maximise the slowest decay rate ``-Re lambda`` of the target modes (the modal 2 %
  settling time is ``ln 50`` over it);
* ``"settling"``: the shortest settling time of ``settling_signal`` that a design meets, by bisection
  on ``settling_max`` (each step a damping design under that limit; :func:`fastest`).

``settling_max`` bounds the settling time of ``settling_signal`` after the step disturbance, in the
sampled loop (:mod:`avc.tuning.settling`: the loop's sensor, command or actuator voltage, or a
further output of the plants such as the tip displacement, within ``settling_band``), under any
objective; ``settling_signal="modal"`` bounds the target modes' modal settling time ``ln 50 / decay``
instead.

Constraints, on every plant given (the nominal full model, the prototypes' diagnosed models, ...):

* ``|S(j w)| <= ms_max`` on a resonance-refined grid, the loop delay as its exact phase;
* closed-loop stability of the continuous loop (delay as Pade), of the **sampled loop** at ``ts``
  (spectral radius < 1) and, when an analog factor is given, of the **analog loop** (op-amp stages
  and sensing chain), by CasADi callbacks on the eigenvalues with exact derivatives
  (:mod:`avc.tuning.spectrum`); the full model's modes above the fitted band are in every one of
  them, so the margins hold against them, not against a weight;
* the parameter bounds (potentiometer and op-amp ranges; gain signs are free unless bounded);
* the actuator: ``|u + d| <= rails`` for a step disturbance ``d`` in the sampled loop (a linear
  simulation over three periods of the lowest mode, with its forward sensitivities).

The continuous loops' constraints are always in the NLP; the sampled-loop, analog-loop and actuator
limits enter it for a plant once a candidate violates them (constraint generation: a solve that
meets the NLP's constraints but not these is solved again with them), since on the thesis plate
they are rarely active and each costs an eigen-decomposition or a simulation per evaluation.

Every solution is verified independently (:mod:`avc.tuning.evaluate`: a denser grid through
``avc.analysis``, the Nyquist count with the exact delay, a higher Pade order); frequencies where
the check finds ``|S|`` above the limit are added to the grid and the problem is solved again.
The NLP is non-convex: it is solved from the default start (gains near zero, stable) and from the
best feasible points of a space-filling scan of the parameter box (``starts``, ``scan``); the
feasible starts are candidates too; the best verified candidate is polished by Nelder-Mead on the
same limits (where a PPF pair's damping peaks its two poles meet and the eigenvalues are not
differentiable) and kept if it verifies and improves.

References
----------
Thesis Sections 3.5-3.6 (the loop, the 20 us sampled loop, the analog circuit); Preumont (2011),
Vibration Control of Active Structures, Chapters 13-14; Astrom, Panagopoulos, Hagglund (1998),
Automatica 34(5) (Ms-constrained design); Andersson et al. (2019), CasADi, Math. Prog. Comp. 11.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from avc.errors import ConvergenceError, InvalidRequestError, UnstableError
from avc.tuning.controllers import describe, family as make_family
from avc.tuning.defaults import DESIGN
from avc.tuning.loops import Loops, ModalPlant
from avc.tuning.nlp import (GridConstraints, closed_and_derivatives, realisation_sx,
                            sampled_and_derivatives, tustin_sx)
from avc.tuning.spectrum import Spectrum, spectrum_callback, value_callback

#: Closed-loop poles must decay at least this fast (1/s): continuous Re(lambda) <= -EPS_DECAY,
#: sampled |z| <= exp(-EPS_DECAY ts).
EPS_DECAY = 1e-3
#: Nelder-Mead evaluations per parameter of the final polish.
POLISH_EVALS = 25
#: Scale of the epigraph variable for the damping objective.
ZETA_SCALE = 1e-2


@dataclass
class DesignResult:
    """The designed controller, its worst-case objective, the verification of every plant."""

    controller: object
    family: str
    objective: str
    value: float
    checks: list
    active: list
    status: str
    rounds: int
    solve_time: float
    starts: list = field(default_factory=list)
    settings: dict = field(default_factory=dict)

    @property
    def worst_zeta(self) -> float:
        return min(z for c in self.checks for z in c.target_zeta)

    @property
    def worst_ms(self) -> float:
        return max(c.Ms for c in self.checks)

    @property
    def worst_settling(self) -> float:
        """The longest settling time of the settling signal over the plants (s; ``nan`` when the
        design did not compute it: no sampled loop or ``settling_signal="modal"``)."""
        times = [c.settling.time for c in self.checks if c.settling is not None]
        return max(times) if times else float("nan")

    def to_dict(self) -> dict:
        from avc.tuning.controllers import controller_dict
        return {"controller": controller_dict(self.controller), "law": describe(self.controller),
                "family": self.family, "objective": self.objective, "value": self.value,
                "worst_zeta": self.worst_zeta, "worst_ms": self.worst_ms, "worst_settling": _json_time(self.worst_settling),
                "active": self.active, "status": self.status, "rounds": self.rounds,
                "solve_time": self.solve_time, "starts": self.starts, "settings": self.settings,
                "checks": [c.to_dict() for c in self.checks]}


def design(plants, **options) -> DesignResult:
    """Design a controller for one plant or several at once (module docstring).

    Parameters
    ----------
    plants : control.StateSpace or TransferFunction, or a list of them
        Stable SISO plants (actuator -> sensor; feedthrough allowed), made loop plants (static gain
        > 0) by ``polarity="loop"``.
    names : list of str, optional
        Names of the plants in the checks and messages.
    controller : {"pd", "d", "ppf", "irc"}
    objective : {"damping", "peak", "decay", "settling"}
    target_modes : sequence of int
        The target modes, numbered among the modes the actuator-sensor pair sees (by frequency,
        1-based; default 2 and 3, the thesis's aim).
    ms_max, delay, pade_order, ts, disturbance, rails, settling_max, settling_signal, settling_band, starts, scan,
    bounds, polarity
        See :data:`avc.tuning.defaults.DESIGN`; ``ts=None`` drops the sampled loop;
        ``polarity="loop"`` (default) multiplies each plant by the sign of its static gain.
    analog : (A, B, C, D), optional
        The analog loop's factor in series with each plant (:func:`avc.api.analog_factor`).
    x0 : sequence, optional
        A start (the family's parameters), used first.
    lazy : iterable of (int, str), optional
        Sampled-loop, analog-loop and actuator constraints ``(plant index, "sampled" | "analog" |
        "actuator")`` put into the NLP from the start (``settings["lazy"]`` of a related design).
    max_rounds : int
        Grid refinements after a failed verification.

    Returns
    -------
    DesignResult

    Raises
    ------
    InvalidRequestError
        Bad options, an unstable plant, target modes the plant does not have, or limits no
        start can meet (the message names the constraint).
    UnstableError, ConvergenceError
        The verification still fails after ``max_rounds`` refinements.
    """
    from avc.threads import limited
    with limited():
        if options.get("objective") == "settling":
            return fastest(plants, **options)
        return DesignProblem(plants, **options).solve()


#: ``objective="settling"``: the bisection on the settling limit ends when its bracket is this narrow
#: (relative), or after :data:`SETTLING_STEPS` designs.
SETTLING_RTOL = 0.05
SETTLING_STEPS = 10


def fastest(plants, **options) -> DesignResult:
    """``objective="settling"``: the damping design (within ``settling_max`` if given) sets the upper
    end of the bracket (its worst settling time over the plants); each step designs for damping under
    a settling limit halfway (geometrically) inside the bracket, warm-started from the last design
    that met one, and moves the upper end to the settling time that design reaches or the lower end
    to a limit no design meets. The result is the last design that met its limit, with its worst
    settling time as the value and every step in ``settings["bisection"]``."""
    from avc.tuning.search import _params_of
    opts = {**options, "objective": "damping"}
    t0 = time.perf_counter()
    check_options(**{k: v for k, v in opts.items() if k in DESIGN})
    if opts.get("settling_signal", DESIGN["settling_signal"]) == "modal":
        raise InvalidRequestError("the settling objective is on a signal of the sampled loop; the modal "
                                  "settling time is the decay objective", key="settling_signal")
    if opts.get("ts", DESIGN["ts"]) is None:
        raise InvalidRequestError("the settling objective needs the sampled loop (ts)", key="ts")
    best = DesignProblem(plants, **opts).solve()
    hi, lo = best.worst_settling, None
    if not np.isfinite(hi):
        raise ConvergenceError("the damping design's response does not settle within the longest record; "
                               "no settling time to improve on")
    steps = [{"limit": opts.get("settling_max"), "met": True, "settling": hi}]
    extra = {k: v for k, v in opts.items() if k not in ("x0", "lazy", "max_rounds", "settling_max")}
    # every limit in the NLP from the start: a step that fails must fail on its settling limit, not on a
    # limit the constraint generation would have added one round later
    kinds = ("sampled", "analog") + (("actuator",) if opts.get("rails", DESIGN["rails"]) is not None else ())
    every = [(j, k) for j in range(len(best.checks)) for k in kinds]
    while len(steps) <= SETTLING_STEPS and (lo is None or hi / lo > 1 + SETTLING_RTOL):
        limit = hi / 2 if lo is None else float(np.sqrt(lo * hi))
        try:
            r = DesignProblem(plants, **extra, settling_max=limit, x0=_params_of(best), lazy=every,
                              max_rounds=3).solve()
        except (InvalidRequestError, ConvergenceError, UnstableError) as exc:
            lo = limit
            steps.append({"limit": limit, "met": False, "why": str(exc)[:300]})
            continue
        best, hi = r, min(limit, r.worst_settling)
        steps.append({"limit": limit, "met": True, "settling": r.worst_settling})
    best.objective, best.value = "settling", best.worst_settling
    best.solve_time = time.perf_counter() - t0
    best.settings = best.settings | {"objective": "settling", "bisection": steps}
    return best


def check_options(**options) -> dict:
    """The design options with :data:`~avc.tuning.defaults.DESIGN`'s defaults, refused when they cannot
    be met as stated (before any work)."""
    unknown = set(options) - set(DESIGN)
    if unknown:
        raise InvalidRequestError(f"unknown design option(s) {', '.join(sorted(unknown))}; expected "
                                  f"{', '.join(DESIGN)}", key=sorted(unknown)[0])
    opt = {**DESIGN, **options}
    if opt["polarity"] not in ("loop", "raw"):
        raise InvalidRequestError(f"unknown polarity {opt['polarity']!r}; expected loop or raw", key="polarity")
    if opt["objective"] not in ("damping", "peak", "decay", "settling"):
        raise InvalidRequestError(f"unknown objective {opt['objective']!r}; expected damping, peak, decay or "
                                  "settling", key="objective")
    if not opt["ms_max"] > 1:
        raise InvalidRequestError(f"Ms_max must exceed 1, got {opt['ms_max']}", key="ms_max")
    if opt["delay"] < 0 or (opt["ts"] is not None and not opt["ts"] > 0):
        raise InvalidRequestError("the delay must be >= 0 and the sample time > 0", key="ts")
    for key in ("disturbance", "rails"):
        if opt[key] is not None and not (np.isfinite(opt[key]) and opt[key] > 0):
            raise InvalidRequestError(f"expected a positive voltage, got {opt[key]!r}", key=key)
    for key in ("settling_max", "settling_band"):
        if opt[key] is not None and not (isinstance(opt[key], (int, float)) and np.isfinite(opt[key])
                                         and opt[key] > 0):
            raise InvalidRequestError(f"expected a positive number, got {opt[key]!r}", key=key)
    if not isinstance(opt["settling_signal"], str) or not opt["settling_signal"]:
        raise InvalidRequestError(f"expected a signal name, got {opt['settling_signal']!r}", key="settling_signal")
    if opt["settling_signal"] != "modal" and (opt["settling_max"] is not None or opt["objective"] == "settling"):
        if opt["ts"] is None or opt["disturbance"] is None:
            raise InvalidRequestError("a settling limit on a signal needs the sampled loop (ts) and the step "
                                      "disturbance", key="settling_signal")
    if opt["rails"] is not None and opt["disturbance"] is not None and opt["disturbance"] >= opt["rails"]:
        raise InvalidRequestError(f"a {opt['disturbance']:g} V step already reaches the {opt['rails']:g} V rails",
                                  key="disturbance")
    return opt


class DesignProblem:
    """The NLP of :func:`design`; :meth:`functions` exposes it for derivative checks."""

    def __init__(self, plants, *, names=None, analog=None, x0=None, max_rounds=4, lazy=(), **options):
        opt = self.opt = check_options(**options)
        plants = list(plants) if isinstance(plants, (list, tuple)) else [plants]
        names = list(names) if names is not None else [f"plant {j}" for j in range(len(plants))]
        if len(names) != len(plants):
            raise InvalidRequestError(f"{len(names)} names for {len(plants)} plants", key="names")
        self.names = names
        if opt["polarity"] == "loop":
            plants = [_loop_plant(p, n) for p, n in zip(plants, names)]
        self.loops = [Loops(ModalPlant(p, n), float(opt["delay"]), int(opt["pade_order"]), opt["ts"],
                            analog) for p, n in zip(plants, names)]
        self.targets = [lp.plant.targets(opt["target_modes"]) for lp in self.loops]
        w_targets = self.loops[0].plant.wn[self.targets[0]]
        self.family = make_family(opt["controller"], w_targets, opt["bounds"])
        self.x0, self.max_rounds = x0, max_rounds
        self.iterations, self._callbacks = [], []
        # (plant, "sampled" | "analog" | "actuator") constraints in the NLP: those a related design needed
        # (a trade-off's previous limit) from the start, the others once a candidate violates them
        self.lazy = {(int(j), str(k)) for j, k in lazy if int(j) < len(plants)}
        self.settling_bands = self._settling_bands()
        if opt["settling_max"] is not None and self.settling_bands:
            self.lazy |= {(j, "settling") for j in range(len(plants))}
        self._symbolic()
        self.grids = [_nlp_grid(lp) for lp in self.loops]
        self.grid_version = 0          # counts the refinements: the caches of the grid's functions
        self.windows = [_windows(lp.plant, t) for lp, t in zip(self.loops, self.targets)]

    def _settling_bands(self):
        """The band of the settling signal on every plant (:mod:`avc.tuning.settling`), or ``[]`` when
        the settling time is not computed (no sampled loop, the modal settling time)."""
        from avc.tuning import settling
        o = self.opt
        if o["settling_signal"] == "modal" or not o["ts"] or o["disturbance"] is None:
            return []
        for lp in self.loops:                                     # a signal every plant has
            settling.readout(lp, o["settling_signal"], lp.plant.A.shape[0] + 2)
        return [o["settling_band"] or settling.default_band(lp, o["settling_signal"], o["disturbance"])
                for lp in self.loops]

    @property
    def modal_settling(self) -> bool:
        return self.opt["settling_max"] is not None and self.opt["settling_signal"] == "modal"

    # -- the controller as CasADi expressions -------------------------------------------------------
    def _symbolic(self):
        import casadi as ca
        fam = self.family
        z = ca.SX.sym("z", len(fam.params))
        secs = fam.sections(fam.values(z, ca), ca)
        Ak, Bk, Ck, Dk = realisation_sx(secs)
        self.nk = Ak.shape[0]
        kv = ca.vertcat(ca.vec(Ak), ca.vec(Bk), ca.vec(Ck), Dk)
        self._kfun = ca.Function("k", [z], [kv, ca.jacobian(kv, z)])
        ts = self.opt["ts"]
        if ts:
            Ad, Bd, Cd, Dd = tustin_sx(Ak, Bk, Ck, Dk, ts)
            dv = ca.vertcat(ca.vec(Ad), ca.vec(Bd), ca.vec(Cd), Dd)
            self._dfun = ca.Function("kd", [z], [dv, ca.jacobian(dv, z)])
        n2 = len(secs[2])
        self.controller_blocks = [(len(secs[1]) + 2 * k, len(secs[1]) + 2 * k + 2) for k in range(n2)]

    def _unpack(self, v):
        n = self.nk
        A = v[:n * n].reshape((n, n), order="F")
        B = v[n * n:n * n + n].reshape((n, 1), order="F")
        C = v[n * n + n:n * n + 2 * n].reshape((1, n), order="F")
        return A, B, C, float(v[-1])

    def _k(self, z, fun):
        v, J = fun(z)
        v, J = np.asarray(v, float).ravel(), np.asarray(J, float)
        return self._unpack(v), [self._unpack(J[:, i]) for i in range(J.shape[1])]

    def controller(self, z):
        return self.family.controller(self.family.values(np.asarray(z, float)), self.opt["delay"],
                                      self.opt["pade_order"])

    # -- closed-loop matrices and their derivatives --------------------------------------------------
    def _matrix(self, j, kind):
        lp = self.loops[j]

        def fn(z):
            if kind == "sampled":
                K, dK = self._k(z, self._dfun)
                return sampled_and_derivatives(lp.discrete, K, dK)
            K, dK = self._k(z, self._kfun)
            P = lp.continuous if kind == "continuous" else lp.analog_plant
            return closed_and_derivatives(P, K, dK)
        return fn

    def spectra(self, j):
        """The :class:`Spectrum` objects of plant ``j``: continuous (targets + stability), sampled, analog."""
        lp, obj = self.loops[j], self.opt["objective"]
        n = lp.continuous[0].shape[0]
        kind = "decay" if obj == "decay" else "zeta"
        scale = self.t_unit
        targets = [(("block",) + lp.plant.blocks[b], kind, scale) for b in self.targets[j]]
        outs = [] if obj == "peak" else \
            targets + [(("block", n + a, n + b), kind, scale) for a, b in self.controller_blocks]
        if self.modal_settling:                      # the decay of the target modes' own eigenvalues
            outs += [(("same", k) if obj != "peak" else rule, "decay", 1e3)
                     for k, (rule, _, _) in enumerate(targets)]
        out = {"continuous": Spectrum(self._matrix(j, "continuous"), outs + [(("rightmost",), "real", 1e3)])}
        if self.opt["ts"]:
            out["sampled"] = Spectrum(self._matrix(j, "sampled"), [(("largest",), "logmod", 1e3)],
                                      ts=self.opt["ts"])
        if lp.analog_plant is not None:
            out["analog"] = Spectrum(self._matrix(j, "analog"), [(("rightmost",), "real", 1e3)])
        return out

    def _actuator(self, j):
        """``z -> (max_k |u(k) + d| / rails, gradient)`` of plant ``j``'s sampled loop after a step
        ``d`` (the verification's horizon): the linear simulation ``x+ = M x + b`` and, at the peak
        sample ``k``, the adjoint ``mu_j = (M^T)^(k-1-j) e`` of its command, so that
        ``d w_k / d z_i = sum_j mu_j^T dM_i x_j = <dM_i, sum_j mu_j x_j^T>``: two runs of matrix-vector
        products and one matrix product whatever the number of parameters."""
        lp, o = self.loops[j], self.opt
        matrix = self._matrix(j, "sampled")
        from avc.tuning.evaluate import actuator_steps
        from avc.tuning.settling import UNSTABLE_VALUE, step_input
        steps = actuator_steps(lp)

        def simulate(z):
            M, dMs = matrix(z)
            N = M.shape[0]
            b = step_input(lp, N, o["disturbance"])
            X = np.empty((steps + 1, N))
            x = np.zeros(N)
            with np.errstate(over="ignore", invalid="ignore"):     # an unstable trial point of the solver
                for k in range(steps + 1):
                    X[k] = x
                    x = M @ x + b
                w = X[:, -1] + o["disturbance"]
                k = int(np.argmax(np.abs(w)))
                mu = np.empty((k, N))
                e = np.zeros(N)
                e[-1] = 1.0
                MT = M.T
                for i in range(k - 1, -1, -1):
                    mu[i] = e
                    e = MT @ e
                G = mu.T @ X[:k]
                grad = np.array([np.sum(dM * G) for dM in dMs]) * np.sign(w[k]) / o["rails"]
            value = abs(w[k]) / o["rails"]
            if not (np.isfinite(value) and np.all(np.isfinite(grad))):
                return np.array([UNSTABLE_VALUE]), np.zeros((1, len(dMs)))
            return np.array([value]), grad[None, :]
        return _cached(simulate)

    @property
    def t_unit(self):
        """Unit of the epigraph variable: 0.01 of damping, the nominal plant's slowest target decay
        rate (1/s), or 1 (the log of the squared peak ratio)."""
        obj = self.opt["objective"]
        if obj == "damping":
            return ZETA_SCALE
        if obj == "decay":
            p = self.loops[0].plant
            return float(min(p.wn[b] * p.zeta[b] for b in self.targets[0]))
        return 1.0

    def grid_response(self, j):
        """``G_j(j w) exp(-j w T)`` on plant ``j``'s NLP grid (cached until the grid changes)."""
        w = self.grids[j]
        cache = self.__dict__.setdefault("_gw", {})
        if j not in cache or cache[j][0] is not w:
            cache[j] = (w, self.loops[j].plant.response(w) * np.exp(-1j * w * self.opt["delay"]))
        return cache[j][1]

    def grid_constraints(self):
        """The frequency-grid constraints on the current grids (cached until a grid changes)."""
        key = self.grid_version
        if getattr(self, "_grid_key", None) != key:
            self._grid, self._grid_key = GridConstraints(self), key
        return self._grid

    # -- the NLP ------------------------------------------------------------------------------------
    def build(self):
        """``(nlp, lbx, ubx, lbg, ubg, tags)`` for the current grids."""
        import casadi as ca
        fam = self.family
        nz = len(fam.params)
        x = ca.MX.sym("x", nz + 1)
        z, t = x[:nz], x[nz]
        gs, lbg, ubg, tags = [], [], [], []

        def add(target, expr, lo, hi, tag):
            target.append(expr)
            k = expr.shape[0]
            lbg.extend([lo] * k)
            ubg.extend([hi] * k)
            tags.extend([tag] * k)

        grid = self.grid_constraints()
        cb = value_callback("grid", grid.evaluate, grid.size, nz + 1)
        out = cb(x)
        for tag, (a, b) in grid.tags:
            add(gs, out[a:b], -np.inf, 0.0, tag)
        self._callbacks.append(cb)        # kept alive as long as the problem: the NLPs call them
        for j in range(len(self.loops)):
            for kind, spec in self.spectra(j).items():
                if kind != "continuous" and (j, kind) not in self.lazy:
                    continue
                cb = spectrum_callback(f"{kind}{j}", spec, nz)
                self._callbacks.append(cb)
                out = cb(z)
                k = len(spec.outputs)
                if kind == "continuous":
                    ns = len(self.targets[j]) if self.modal_settling else 0
                    if k - 1 - ns > 0:
                        add(gs, t - out[:k - 1 - ns], -np.inf, 0.0, f"target {self.opt['objective']} "
                                                                       f"({self.names[j]})")
                    if ns:
                        add(gs, -out[k - 1 - ns:k - 1], -np.inf, -np.log(50) / self.opt["settling_max"] / 1e3,
                            f"settling <= {self.opt['settling_max']:g} s ({self.names[j]})")
                    add(gs, out[k - 1], -np.inf, -EPS_DECAY / 1e3, f"continuous-loop stability ({self.names[j]})")
                else:
                    add(gs, out, -np.inf, -EPS_DECAY / 1e3, f"{kind}-loop stability ({self.names[j]})")
            if (j, "actuator") in self.lazy:
                cb = value_callback(f"actuator{j}", self._actuator(j), 1, nz)
                self._callbacks.append(cb)
                add(gs, cb(z), -np.inf, 1.0, f"|u + d| <= {self.opt['rails']:g} V ({self.names[j]})")
            if (j, "settling") in self.lazy:
                from avc.tuning import settling
                o = self.opt
                fn = settling.constraint(self.loops[j], self._matrix(j, "sampled"), o["settling_signal"],
                                         o["disturbance"], self.settling_bands[j], o["settling_max"])
                cb = value_callback(f"settling{j}", _cached(fn), 1, nz)
                self._callbacks.append(cb)
                add(gs, cb(z), -np.inf, 1.0, f"{o['settling_signal']} settled within {self.settling_bands[j]:.3g} "
                                             f"by {o['settling_max']:g} s ({self.names[j]})")
        f = t if self.opt["objective"] == "peak" else -t
        lo, hi = fam.z_bounds()
        nlp = {"x": x, "f": f, "g": ca.vertcat(*gs)}
        return nlp, np.r_[lo, -np.inf], np.r_[hi, np.inf], np.array(lbg), np.array(ubg), tags

    def functions(self):
        """CasADi ``(f, g)`` Function of ``[z, t]`` and the tags of the rows of ``g`` (for derivative
        checks)."""
        import casadi as ca
        nlp, *_, tags = self.build()
        return ca.Function("fg", [nlp["x"]], [nlp["f"], nlp["g"]]), tags

    # -- starts ---------------------------------------------------------------------------------------
    def merit(self, z, unstable=None):
        """``(feasible, objective, stable)`` of a point by direct evaluation (no NLP): what the scan ranks
        (cached per point and grids). With a list ``unstable``, the objective is given for an unstable
        point too and ``(plant, "sampled" | "analog")`` of every unstable lazy loop is appended to it."""
        from avc.tuning.evaluate import quick_merit
        z = np.asarray(z, float)
        key = (z.tobytes(), self.grid_version)
        cache = self.__dict__.setdefault("_merits", {})
        if key not in cache:
            bad = []
            cache[key] = quick_merit(self, z, unstable=bad), bad
        out, bad = cache[key]
        if unstable is not None:
            unstable.extend(bad)
            return out
        return out if out[2] else (False, None, False)

    def starts(self):
        fam = self.family
        first = [fam.z_of(self.x0)] if self.x0 is not None else []
        default = fam.z_of(fam.start_values)
        n_scan, n_starts = int(self.opt["scan"]), int(self.opt["starts"])
        found = []
        if n_scan > 0 and n_starts > 1:
            from scipy.stats import qmc
            m = int(np.ceil(np.log2(n_scan)))
            u = qmc.Sobol(len(fam.params), scramble=True, seed=17).random_base2(m)[:n_scan]
            pts = [fam.z_of([p.sample(x) for p, x in zip(fam.params, row)]) for row in u]
            grid = self.grid_constraints()
            for p in pts:
                # the Ms rows first (one vectorised evaluation): most of the box breaks them
                if np.max(grid.evaluate(np.r_[p, 0.0])[0][grid.ms_rows]) > 0:
                    continue
                ok, val, _ = self.merit(p)
                if ok:
                    found.append((val, p))
            sign = 1 if self.opt["objective"] == "peak" else -1
            found.sort(key=lambda vp: sign * vp[0])
        return first + [default] + [p for _, p in found[:max(0, n_starts - 1)]]

    # -- solve ---------------------------------------------------------------------------------------
    def _solve_from(self, solver_parts, z0):
        nlp, lbx, ubx, lbg, ubg, tags, solver = solver_parts
        _, val, stable = self.merit(z0)
        if not stable:
            return None
        t0 = val if self.opt["objective"] == "peak" else val * (0.999 if val > 0 else 1.001) / self.t_unit
        x0 = np.r_[np.clip(z0, lbx[:-1], ubx[:-1]), t0]
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        x = np.asarray(sol["x"]).ravel()
        g = np.asarray(sol["g"]).ravel()
        self.iterations.append(solver.stats()["iter_count"])
        return x[:-1], g, solver.stats()["return_status"]

    def solve(self) -> DesignResult:
        """Solve from every start; verify the candidates in the order of their screened objective until
        one passes (a candidate that cannot beat the best verified one is not verified); while the
        round's best fails, or a better solution breaks a limit the NLP does not hold yet (sampled or
        analog loop, actuator), put those limits into the NLP, refine the grids where the check failed
        and solve again from the stable candidates; keep the best verified one."""
        from avc.tuning.evaluate import verify
        t_start = time.perf_counter()
        starts = self.starts()
        if not any(self.merit(z)[0] for z in starts):
            raise InvalidRequestError("no start meets the limits (the default start has small gains: the "
                                      "open loop itself must meet them): " + self._why(starts))
        sign = 1 if self.opt["objective"] == "peak" else -1
        tried, verified, failures = [], [], []
        # a feasible start is a candidate too: the NLP is non-convex (a PPF pair's damping peaks where
        # its two poles meet, where eigenvalues are not differentiable) and a solve may end below it
        start_candidates = [(self.merit(z0)[1], z0) for z0 in starts if self.merit(z0)[0]]

        def better(value):
            return not verified or sign * value < sign * max(verified, key=lambda r: -sign * r[0])[0]

        def record(rnd, z0, z, status, value, checks):
            ok = all(ch.ok for ch in checks)
            tried.append({"round": rnd, "start": None if z0 is None else [float(v) for v in self.family.values(z0)],
                          "params": [float(v) for v in self.family.values(z)], "status": status,
                          "value": value, "ok": ok, "violations": [v for ch in checks for v in ch.violations]})
            return ok

        rnd = 0
        for rnd in range(1, self.max_rounds + 1):
            parts = self._solver()
            results = []
            for z0 in starts:
                r = self._solve_from(parts, z0)
                if r is not None:
                    z, g, status = r
                    unstable = []
                    ok, val, stable = self.merit(z, unstable=unstable)
                    results.append((z0, z, g, status, ok, val, stable, unstable))
            if not results:
                break
            results = _distinct(results)
            screened = sorted((r for r in results if r[5] is not None), key=lambda r: sign * r[5])
            new_limits = False
            leader_ok = False
            for i, (z0, z, g, status, ok, val, stable, unstable) in enumerate(screened):
                if not better(val):
                    break
                if unstable:            # a better solution that breaks a loop the NLP does not hold yet
                    for j, kind in unstable:
                        new_limits |= (j, kind) not in self.lazy
                        self.lazy.add((j, kind))
                    continue
                if not stable:
                    continue
                c = self.controller(z)
                checks = verify(self, c)
                value = self._value(checks)
                if record(rnd, z0, z, status, value, checks):
                    verified.append((value, z, g, status, checks, c, parts, rnd))
                    leader_ok = i == 0
                    break
                n_lazy = len(self.lazy)
                self._add_lazy(checks)
                new_limits |= len(self.lazy) > n_lazy
                self._refine(checks)
                failures.append(checks)
            if leader_ok and not new_limits:
                break
            starts = [r[1] for r in results if r[6]] or starts
        # the feasible starts that could still beat the best verified solution
        for val, z0 in sorted(start_candidates, key=lambda vz: sign * vz[0]):
            if not better(val):
                break
            c = self.controller(z0)
            checks = verify(self, c)
            value = self._value(checks)
            if record(0, None, z0, "start", value, checks):
                verified.append((value, z0, None, "start (no solve improved on it)", checks, c, None, 0))
                break
        if not verified:
            bad = "; ".join(v for checks in failures[-1:] for ch in checks for v in ch.violations) \
                or "no start converged"
            err = UnstableError if any(not ch.stable for checks in failures for ch in checks) else ConvergenceError
            raise err(f"design: the verification still fails after {self.max_rounds} rounds: {bad}")
        value, z, g, status, checks, c, parts, rnd = min(verified, key=lambda r: sign * r[0])
        # the polish is for the controller's own resonances (a PPF pair), where the NLP's derivatives fail
        polished = self._polish(z, value) if self.controller_blocks and self.opt["objective"] == "damping" else None
        if polished is not None:
            value, z, checks, c = polished
            status, g = status + "; polished (Nelder-Mead)", None
            tried.append({"round": rnd, "start": None, "params": [float(v) for v in self.family.values(z)],
                          "status": "polished", "value": value, "ok": True, "violations": []})
        active = [] if g is None else _active(g, parts, z, self.family)
        return DesignResult(c, self.family.name, self.opt["objective"], value, checks, active, status, rnd,
                            time.perf_counter() - t_start, tried, self._settings())

    def _polish(self, z, value):
        """Nelder-Mead from the best verified point on the screening function (the NLP's limits), for
        ``POLISH_EVALS`` evaluations per parameter; the result if it verifies and improves, else None.
        The damping of a PPF pair is largest where its two poles meet, where the eigenvalues (and the
        NLP's derivatives) are not differentiable: a derivative-free step gains there."""
        from scipy.optimize import minimize

        from avc.tuning.evaluate import verify
        sign = 1 if self.opt["objective"] == "peak" else -1
        lo, hi = self.family.z_bounds()

        def f(x):                 # infeasible points: a finite penalty above any objective
            if np.any(x < lo) or np.any(x > hi):
                return 1e3
            ok, val, _ = self.merit(x)
            return sign * val if ok else 1e3
        z = np.asarray(z, float)
        simplex = np.vstack([z] + [z + 0.02 * np.eye(z.size)[i] for i in range(z.size)])
        r = minimize(f, z, method="Nelder-Mead", options={"maxfev": POLISH_EVALS * len(lo), "xatol": 1e-5,
                                                           "fatol": 1e-7, "initial_simplex": simplex})
        if r.fun >= 1e3 or r.fun >= sign * value:
            return None
        c = self.controller(r.x)
        checks = verify(self, c)
        v = self._value(checks)
        if all(ch.ok for ch in checks) and sign * v < sign * value:
            return v, r.x, checks, c
        return None

    def _add_lazy(self, checks):
        """Put into the NLP the sampled-loop, analog-loop and actuator limits a candidate violates."""
        rails = self.opt["rails"]
        for j, c in enumerate(checks):
            if not c.stable_sampled:
                self.lazy.add((j, "sampled"))
            if not c.stable_analog:
                self.lazy.add((j, "analog"))
            if rails is not None and c.peak_actuator is not None and c.peak_actuator > rails:
                self.lazy.add((j, "actuator"))

    def _solver(self):
        import casadi as ca
        parts = self.build()
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": 150,
                "ipopt.tol": 1e-5, "ipopt.acceptable_tol": 1e-3, "ipopt.acceptable_iter": 5, "ipopt.hessian_approximation": "limited-memory",
                "ipopt.bound_push": 1e-9, "ipopt.bound_frac": 1e-9}
        return parts + (ca.nlpsol("design", "ipopt", parts[0], opts),)

    def _value(self, checks):
        obj = self.opt["objective"]
        if obj == "damping":
            return min(z for c in checks for z in c.target_zeta + c.controller_zeta)
        if obj == "decay":
            return min(d for c in checks for d in c.target_decay)
        return max(c.worst_peak_ratio for c in checks)

    def _refine(self, checks):
        """Grid points where the check found |S| near or above the limit: 0.2 % apart within 3 % of each
        such frequency and 0.5 % apart within 15 % (a sharp peak moves with the gains: the next solve
        must not find it again just beside the new points)."""
        for j, c in enumerate(checks):
            extra = [w * (1 + np.linspace(-a, a, k)) for w in c.w_worst for a, k in ((0.03, 31), (0.15, 61))]
            self.grids[j] = np.unique(np.concatenate([self.grids[j], *extra]))
        self.grid_version += 1

    def _why(self, starts):
        from avc.tuning.evaluate import quick_merit
        return quick_merit(self, starts, explain=True) or "none violated at the start"

    def _settings(self):
        s = {k: v for k, v in self.opt.items()}
        s["controller"] = self.family.name
        s["bounds"] = {p.name: [p.lo, p.hi] for p in self.family.params}
        s["plants"] = self.names
        s["targets_hz"] = [[float(lp.plant.wn[b] / 2 / np.pi) for b in t] for lp, t in zip(self.loops, self.targets)]
        s["analog"] = self.loops[0].analog is not None
        s["lazy"] = sorted([j, k] for j, k in self.lazy)
        s["settling_bands"] = list(self.settling_bands)
        return s


def _loop_plant(plant, name):
    """``plant`` times the sign of its static gain to the loop's sensor, its first output (the loop
    polarity of :func:`avc.api.loop_plant`); the signal names are kept."""
    from avc.tuning.plants import as_statespace, scaled
    p = as_statespace(plant, outputs=True)
    A, B, C, D = (np.asarray(m, float) for m in (p.A, p.B, p.C, p.D))
    try:
        dc = float(D[0, 0] - (C[:1] @ np.linalg.solve(A, B))[0, 0])
    except np.linalg.LinAlgError:
        raise InvalidRequestError(f"the plant {name} has a pole at s = 0: its static gain, and so the loop "
                                  "polarity, is undefined") from None
    if not np.isfinite(dc) or dc == 0:
        raise InvalidRequestError(f"the plant {name} has the static gain {dc}: the loop polarity is undefined")
    return scaled(p, 1 if dc > 0 else -1)


def _json_time(t):
    """A time for JSON: ``None`` when not computed (nan), ``"inf"`` when not settled."""
    return None if np.isnan(t) else (float(t) if np.isfinite(t) else "inf")


def _cached(fn):
    """``fn`` remembering its last point (CasADi asks for the value and the Jacobian in turn)."""
    cache = {}

    def evaluate(z):
        key = np.asarray(z, float).tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = fn(np.asarray(z, float).ravel())
        return cache[key]
    return evaluate


def _distinct(results, rtol=1e-6):
    """The solve results without repeats: solves from different starts often end at the same point."""
    out = []
    for r in results:
        if not any(np.allclose(r[1], q[1], rtol=rtol, atol=rtol) for q in out):
            out.append(r)
    return out


def _nlp_grid(lp):
    """Resonance-refined grid of the plant (61 points across +-50 half-power bandwidths of every mode:
    a closed-loop |S| peak moves with the mode it belongs to)."""
    from avc.analysis.response import LoopResponse
    w = LoopResponse(lp.plant.ss).grid(points_per_decade=40, per_resonance=61)
    return w[w > 0]


def _windows(plant, targets):
    """Frequencies and open-loop peak around each target mode (between its seen neighbours)."""
    from avc.analysis.response import LoopResponse
    seen = sorted(plant.wn[plant.seen_modes()])
    w = LoopResponse(plant.ss).grid(points_per_decade=60, per_resonance=61)
    out = []
    for b in targets:
        wb = plant.wn[b]
        below = [x for x in seen if x < wb * 0.999]
        above = [x for x in seen if x > wb * 1.001]
        lo = max(np.sqrt(below[-1] * wb) if below else wb / 1.5, wb / 1.5)
        hi = min(np.sqrt(above[0] * wb) if above else wb * 1.5, wb * 1.5)
        ww = w[(w >= lo) & (w <= hi)]
        out.append((ww, float(np.max(np.abs(plant.response(ww))))))
    return out


def _active(g, parts, z, fam):
    _, lbx, ubx, lbg, ubg, tags, _ = parts
    act = sorted({t for v, lo, hi, t in zip(g, lbg, ubg, tags)
                  if np.isfinite(hi) and abs(v - hi) <= 1e-4 * max(1.0, abs(hi))})
    for p, zi, lo, hi in zip(fam.params, z, lbx, ubx):
        if np.isclose(zi, hi, rtol=1e-6, atol=1e-9):
            act.append(f"{p.name} <= {p.hi:g}")
        elif np.isclose(zi, lo, rtol=1e-6, atol=1e-9):
            act.append(f"{p.name} >= {p.lo:g}")
    return act
