"""PD tuning with CasADi/IPOPT: fastest modal decay under Ms and robustness limits.

Decision variables: ``Kp``, ``Kd`` and optionally the derivative filter
time constant ``tau``.  Objective: maximise ``alpha``, the decay rate
``-Re(lambda)`` of the slowest closed-loop mode whose frequency lies in the
settling band (the modal 2 % settling time is ``ln(50) / alpha``), over all
plants at once, as an epigraph: ``alpha <= -Re(lambda_i)`` for each band
mode.  The eigenvalues come from a CasADi callback on the closed-loop matrix
(affine in the gains) with exact first derivatives from eigenvalue
perturbation theory (:mod:`avc.tuning.eigen_callback`).  Constraints, on
every plant:

* ``|S(j w)| <= Ms_max`` on a resonance-refined grid (closed form in the
  gains; the delay enters as its exact phase on the grid);
* closed-loop stability, spectral abscissa ``< 0`` (delay as a Pade approximant);
* gain bounds (potentiometer and op-amp ranges);
* optional peak actuator voltage for a disturbance step (Tustin simulation);
* optional protection for what a ROM does not know above its band:
  ``|W T| < 1`` for a multiplicative-uncertainty weight ``W``, and
  ``|L| < 1`` above a crossover limit.

Measured plants (``FrequencyResponseData``) have no eigenvalues: for them
(or with ``objective="peak"``) the objective is the peak of the disturbance
response ``|G / (1 + C G)|`` over the settling band relative to the open
loop, and closed-loop stability is established by the Nyquist count of the
verification (open loop assumed stable).

Every result is verified on an independent dense grid
(:func:`avc.tuning.verify.verify_pd`); frequencies where the dense check
finds a violation are added to the grid and the problem is solved again.

References
----------
Thesis Sections 3.5 and 3.6.2.2 (hand-tuned 750 + 0.085 s; instability of
the real plates near Kp = 2.5-4).  Astrom, K. J., Panagopoulos, H., Hagglund,
T. (1998). Design of PI controllers based on non-convex optimization.
Automatica 34(5) (Ms-constrained tuning).  Andersson, J. et al. (2019).
CasADi. Math. Prog. Comp. 11.  Skogestad & Postlethwaite (2005), Sec. 7.5.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from avc.analysis.response import LoopResponse
from avc.errors import ConvergenceError, InvalidRequestError, UnstableError
from avc.tuning.eigen_callback import eigen_callback
from avc.tuning.pd import PDController, closed_loop_matrices
from avc.tuning.plants import is_measured, nlp_grid, prepare_plant, resonances
from avc.tuning.verify import band_decay_rate, verify_pd, weight_response

_LN50 = np.log(50.0)


@dataclass
class TuneResult:
    """Tuned controller, its worst-plant decay rate (None for measured plants), the worst
    band peak of the disturbance response relative to the open loop, and the checks."""

    controller: PDController
    decay_rate: float | None
    settling_time: float | None
    band_peak: float
    checks: list
    active: list
    status: str
    rounds: int
    solve_time: float
    band: tuple = field(default=(0.0, np.inf))

    def to_dict(self):
        c = self.controller
        return {"kp": c.kp, "kd": c.kd, "tau": c.tau, "delay": c.delay,
                "decay_rate": self.decay_rate, "settling_time": self.settling_time,
                "band_peak": self.band_peak,
                "band_rad_s": list(self.band), "active": self.active, "status": self.status,
                "rounds": self.rounds, "solve_time": self.solve_time,
                "checks": [ch.to_dict() for ch in self.checks]}


def tune_pd(plants, **options) -> TuneResult:
    """Tune a PD controller for one plant or several at once.

    Parameters
    ----------
    plants : control.TransferFunction or StateSpace, or a list of them
        Strictly proper SISO plants (actuator voltage to sensor voltage).
    ms_max : float
        Sensitivity limit (default 2).
    kp_bounds, kd_bounds : (float, float)
        Gain ranges (default ``(0, 1000)`` and ``(0, 1)``).
    tau : None, float or (float, float)
        Derivative filter: ideal, fixed, or tuned within bounds.
    delay : float
        Loop delay (s): exact phase on the grids, Pade in the eigenvalues.
    pade_order : int
    weight : control.LTI or callable, optional
        Multiplicative-uncertainty weight: ``|W T| < 1`` is imposed.
    wc_max : float, optional
        Crossover limit (rad/s): ``|L| < 1`` above it.
    v_max, disturbance : float, optional
        Peak actuator voltage for a step disturbance of ``disturbance`` V.
    band : (float, float), optional
        Frequencies (rad/s) of the modes whose settling is optimised;
        default every oscillatory plant mode.
    objective : {"decay", "peak"}
        Slowest band decay rate (rational plants only) or band peak of the
        disturbance response (the only choice for measured plants).
    x0 : sequence, optional
        Start ``(Kp, Kd[, tau])``; default gains at 1e-5 of their ranges.

    Returns
    -------
    TuneResult

    Raises
    ------
    InvalidRequestError
        Improper plant, bad bounds, or limits that cannot be met (the
        message names the constraint that is violated).
    UnstableError, ConvergenceError
        The dense-grid verification still fails after the grid refinements.
    """
    return PDTuningProblem(plants, **options).solve()


class PDTuningProblem:
    """The NLP of :func:`tune_pd`; :meth:`functions` exposes it for gradient checks."""

    def __init__(self, plants, *, ms_max=2.0, kp_bounds=(0.0, 1e3), kd_bounds=(0.0, 1.0),
                 tau=None, delay=0.0, pade_order=2, weight=None, wc_max=None, v_max=None,
                 disturbance=1.0, band=None, horizon=None, x0=None, max_rounds=4,
                 peak_steps=800, objective="decay"):
        plants = list(plants) if isinstance(plants, (list, tuple)) else [plants]
        self.plants = [prepare_plant(p) for p in plants]
        self.measured = is_measured(self.plants)
        if objective not in ("decay", "peak"):
            raise InvalidRequestError(f"unknown objective {objective!r}; expected 'decay' or "
                                      "'peak'", key="objective")
        if self.measured and objective == "decay":
            objective = "peak"
        if self.measured and v_max is not None:
            raise InvalidRequestError("a peak actuator limit needs a time simulation: give a "
                                      "rational plant (fit the FRF first)", key="v_max")
        self.objective = objective
        if not ms_max > 1:
            raise InvalidRequestError(f"Ms_max must exceed 1, got {ms_max}", key="ms_max")
        for name, (lo, hi) in (("kp_bounds", kp_bounds), ("kd_bounds", kd_bounds)):
            if not lo < hi:
                raise InvalidRequestError(f"empty range [{lo}, {hi}]", key=name)
        self.ms_max, self.kp_b, self.kd_b = float(ms_max), kp_bounds, kd_bounds
        self.tau_b = tau if isinstance(tau, (tuple, list)) else None
        self.tau = None if tau is None or self.tau_b is not None else float(tau)
        self.delay, self.pade_order = float(delay), int(pade_order)
        self.weight, self.wc_max, self.v_max, self.d0 = weight, wc_max, v_max, disturbance
        wd = resonances(self.plants)
        self.band = tuple(band) if band is not None else (0.9 * wd.min(), 1.1 * wd.max())
        self.horizon = horizon or max(1.5 * 2 * np.pi / wd.min(), 3 * 2 * np.pi / self.band[0])
        self.max_rounds, self.peak_steps = max_rounds, peak_steps
        self.x0 = x0
        self.grids = [nlp_grid(p) for p in self.plants]
        self.peak0 = [float(np.max(np.abs(LoopResponse(p)(w[(w >= self.band[0])
                                                             & (w <= self.band[1])]))))
                      for p, w in zip(self.plants, self.grids)]
        self.v_eff = v_max

    # -- controller parametrisation --------------------------------------
    def controller(self, z):
        kp, kd = z[0], z[1]
        if self.tau_b is not None:
            return PDController(kp, kd, z[2], self.delay, self.pade_order)
        return PDController(kp, kd, self.tau, self.delay, self.pade_order)

    def _theta_pd(self, theta):
        if self.tau is None and self.tau_b is None:
            return PDController(theta[0], theta[1], None, self.delay, self.pade_order)
        return PDController(theta[0], theta[1] / theta[2], 1.0 / theta[2], self.delay,
                            self.pade_order)

    def _z_scaled(self, start):
        skp, skd, sa = self._scales()
        z = [start[0] / skp, start[1] / skd]
        return np.array(z + ([1 / start[2] / sa] if self.tau_b is not None else []))

    def _theta(self, z):
        """Affine parameters ``theta`` of the closed loop from the scaled variables."""
        skp, skd, sa = self._scales()
        kp, kd = z[0] * skp, z[1] * skd
        if self.tau_b is not None:
            a = z[2] * sa
            return [kp, kd * a, a]
        return [kp, kd] if self.tau is None else [kp, kd / self.tau, 1 / self.tau]

    def _theta_jacobian(self, z):
        skp, skd, sa = self._scales()
        if self.tau_b is not None:
            return np.array([[skp, 0, 0], [0, skd * z[2] * sa, z[1] * skd * sa], [0, 0, sa]])
        if self.tau is None:
            return np.diag([skp, skd])
        return np.array([[skp, 0], [0, skd / self.tau], [0, 0]])

    def _affine(self, plant):
        """``A(theta) = A0 + sum theta_i E_i`` (exact: the loop is affine in theta)."""
        ntheta = 2 if self.tau is None and self.tau_b is None else 3
        base = np.zeros(ntheta) if ntheta == 2 else np.array([0.0, 0.0, 1.0])
        A0, _, C0, _ = closed_loop_matrices(plant, self._theta_pd(base))
        Es, Fs = [], []
        for i in range(ntheta):
            th = base.copy()
            th[i] += 1.0
            A1, _, C1, _ = closed_loop_matrices(plant, self._theta_pd(th))
            Es.append(A1 - A0)
            Fs.append(C1[1] - C0[1])
        A0 = A0 - sum(b * E for b, E in zip(base, Es))
        C0 = C0[1] - sum(b * F for b, F in zip(base, Fs))
        return A0, Es, C0, Fs, closed_loop_matrices(plant, self._theta_pd(base))[1]

    # -- NLP ---------------------------------------------------------------
    def _scales(self):
        skp = max(abs(self.kp_b[0]), abs(self.kp_b[1]))
        skd = max(abs(self.kd_b[0]), abs(self.kd_b[1]))
        sa = 1.0 / self.tau_b[0] if self.tau_b is not None else 1.0
        return skp, skd, sa

    def _start(self):
        if self.x0 is not None:
            return list(self.x0)
        kp = self.kp_b[0] + 1e-5 * (self.kp_b[1] - self.kp_b[0])
        kd = self.kd_b[0] + 1e-5 * (self.kd_b[1] - self.kd_b[0])
        return [kp, kd] + ([float(np.sqrt(self.tau_b[0] * self.tau_b[1]))] if self.tau_b else [])

    def _gains(self, z):
        """``(kp, kd, a = 1/tau or None, theta)`` as expressions of the scaled variables."""
        skp, skd, sa = self._scales()
        kp, kd = z[0] * skp, z[1] * skd
        a = z[2] * sa if self.tau_b is not None else (None if self.tau is None else 1 / self.tau)
        return kp, kd, a, ([kp, kd] if a is None else [kp, kd * a, a])

    def _variables(self, start):
        """Start point and bounds of ``[z, alpha]`` (alpha: decay rate or log band peak)."""
        skp, skd, sa = self._scales()
        x0 = [start[0] / skp, start[1] / skd]
        lbx = [self.kp_b[0] / skp, self.kd_b[0] / skd]
        ubx = [self.kp_b[1] / skp, self.kd_b[1] / skd]
        if self.tau_b is not None:
            x0.append(1 / start[2] / sa)
            lbx.append(1 / self.tau_b[1] / sa)
            ubx.append(1 / self.tau_b[0] / sa)
        x0.append(1.0 if self.objective == "decay" else 0.0)
        return np.array(x0, float), np.array(lbx + [-np.inf]), np.array(ubx + [np.inf])

    def build(self, start):
        """Assemble the NLP around the start point ``(Kp, Kd[, tau])``.

        The grid constraints are built as one SX function (fast to evaluate);
        eigenvalue callbacks and the actuator simulation are MX.
        """
        import casadi as ca
        x0, lbx, ubx = self._variables(start)
        nz = x0.size - 1
        if self.objective == "decay":
            pd0 = self.controller(start)
            self.alpha_scale = min(band_decay_rate(p, pd0, self.band) for p in self.plants)
        z, alpha = ca.MX.sym("z", nz), ca.MX.sym("alpha")
        zs, alphas = ca.SX.sym("z", nz), ca.SX.sym("alpha")
        sx, gs, lbg, ubg, tags = [], [], [], [], []
        self._callbacks = []

        def adder(target):
            def add(expr, lo, hi, tag):
                target.append(expr)
                n = expr.shape[0]
                lbg.extend([lo] * n)
                ubg.extend([hi] * n)
                tags.extend([tag] * n)
            return add

        kp, kd, a, _ = self._gains(zs)
        for j in range(len(self.plants)):
            self._frequency_constraints(j, kp, kd, a, adder(sx))
            if self.objective == "peak":
                self._band_peak_constraints(j, kp, kd, a, alphas, adder(sx))
        gs.append(ca.Function("grid", [zs, alphas], [ca.vertcat(*sx)])(z, alpha))
        _, _, _, theta = self._gains(z)
        for j, plant in enumerate([] if self.measured else self.plants):
            A0, Es, C0, Fs, B = self._affine(plant)
            if self.objective == "decay":
                self._eigen_constraints(j, A0, Es, z, start, alpha, adder(gs))
            else:
                self._stability_constraint(j, A0, Es, z, start, adder(gs))
            if self.v_eff is not None:
                A = ca.DM(A0) + sum(th * ca.DM(E) for th, E in zip(theta, Es))
                cu = ca.DM(C0).T + sum(th * ca.DM(F).T for th, F in zip(theta, Fs))
                self._peak_constraints(j, A, cu, B, adder(gs))
        f = -alpha if self.objective == "decay" else alpha
        nlp = {"x": ca.vertcat(z, alpha), "f": f, "g": ca.vertcat(*gs)}
        return nlp, x0, lbx, ubx, np.array(lbg), np.array(ubg), tags

    def _loop_terms(self, j, kp, kd, a, w):
        """Real and imaginary parts of ``L = C G exp(-j w T)`` on the grid (CasADi)."""
        import casadi as ca
        g = LoopResponse(self.plants[j])(w) * np.exp(-1j * w * self.delay)
        gr, gi, wd = ca.DM(g.real), ca.DM(g.imag), ca.DM(w)
        if a is None:
            cr, ci = kp, kd * wd
        else:
            den = a ** 2 + wd ** 2
            cr, ci = kp + kd * a * wd ** 2 / den, kd * a ** 2 * wd / den
        return cr * gr - ci * gi, cr * gi + ci * gr

    def _frequency_constraints(self, j, kp, kd, a, add):
        import casadi as ca
        w = self.grids[j]
        lr, li = self._loop_terms(j, kp, kd, a, w)
        one_l = (1 + lr) ** 2 + li ** 2
        add(1 - self.ms_max ** 2 * one_l, -np.inf, 0.0, f"Ms <= {self.ms_max:g} (plant {j})")
        if self.weight is not None:
            w2 = np.abs(weight_response(self.weight, w)) ** 2
            keep = w2 > 1e-6
            add((ca.DM(w2) * (lr ** 2 + li ** 2) - one_l)[np.nonzero(keep)[0].tolist()],
                -np.inf, 0.0, f"|W T| < 1 (plant {j})")
        if self.wc_max is not None and np.any(w >= self.wc_max):
            idx = np.nonzero(w >= self.wc_max)[0].tolist()
            add((lr ** 2 + li ** 2 - 1)[idx], -np.inf, 0.0,
                f"|L| < 1 above {self.wc_max:g} rad/s (plant {j})")

    def _eigen_constraints(self, j, A0, Es, z, start, alpha, add):
        cb = eigen_callback(f"eig{j}", A0, Es, self._theta, self._theta_jacobian,
                            self._z_scaled(start), self.band)
        self._callbacks.append(cb)
        out = cb(z)
        k = cb.n_band
        if k:
            add(alpha - out[:k] / self.alpha_scale, -np.inf, 0.0, f"decay rate (plant {j})")
        add(out[k] / cb.scale, -np.inf, -1e-6, f"closed-loop stability (plant {j})")

    def _band_peak_constraints(self, j, kp, kd, a, log_gamma, add):
        """``|G S|^2 / peak0^2 <= exp(log_gamma)`` on the band points (epigraph of the peak)."""
        import casadi as ca
        w = self.grids[j]
        idx = np.nonzero((w >= self.band[0]) & (w <= self.band[1]))[0]
        lr, li = self._loop_terms(j, kp, kd, a, w[idx])
        g2 = np.abs(LoopResponse(self.plants[j])(w[idx])) ** 2 / self.peak0[j] ** 2
        add(ca.DM(g2) - ca.exp(log_gamma) * ((1 + lr) ** 2 + li ** 2), -np.inf, 0.0,
            f"band peak (plant {j})")
        if self.measured:
            # the Nyquist count needs the loop to close inside the data: |L| <= 1/2 at its end
            top = np.nonzero(w >= w[-1] * 0.98)[0]
            lr, li = self._loop_terms(j, kp, kd, a, w[top])
            add(lr ** 2 + li ** 2 - 0.25, -np.inf, 0.0, f"|L| <= 1/2 at the end of the data (plant {j})")

    def _stability_constraint(self, j, A0, Es, z, start, add):
        cb = eigen_callback(f"eig{j}", A0, Es, self._theta, self._theta_jacobian,
                            self._z_scaled(start), (np.inf, np.inf))
        self._callbacks.append(cb)
        add(cb(z)[0] / cb.scale, -np.inf, -1e-6, f"closed-loop stability (plant {j})")

    def _peak_constraints(self, j, A, cu, B, add):
        import casadi as ca
        h = self.horizon / self.peak_steps
        n = A.shape[0]
        eye = ca.DM.eye(n)
        M = ca.solve(eye - h / 2 * A, eye + h / 2 * A)
        N = ca.solve(eye - h / 2 * A, h * ca.DM(B) * self.d0)
        xk = ca.MX.sym("xk", n)
        Mk, Nk = ca.MX.sym("M", n, n), ca.MX.sym("N", n)
        step = ca.Function("step", [xk, Mk, Nk], [Mk @ xk + Nk])
        X = step.mapaccum("sim", self.peak_steps)(ca.DM.zeros(n), M, N)
        u = (cu @ X).T / self.v_eff
        add(u, -1.0, 1.0, f"peak actuator <= {self.v_max:g} V (plant {j})")

    def functions(self, start=None):
        """CasADi ``(f, g)`` Function of the decision vector and its start point."""
        import casadi as ca
        nlp, x0, *_ = self.build(self._start() if start is None else start)
        return ca.Function("fg", [nlp["x"]], [nlp["f"], nlp["g"]]), x0

    # -- solve -------------------------------------------------------------
    def _solve_once(self, start):
        import casadi as ca
        nlp, x0, lbx, ubx, lbg, ubg, tags = self.build(start)
        # eigenvalue callbacks give first derivatives only: quasi-Newton Hessian with them
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.max_iter": 300, "ipopt.tol": 1e-7,
                "ipopt.bound_push": 1e-9, "ipopt.bound_frac": 1e-9,   # keep the stable start
                "ipopt.hessian_approximation": "exact" if self.measured else "limited-memory"}
        solver = ca.nlpsol("tune_pd", "ipopt", nlp, opts)
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        stats = solver.stats()
        x = np.asarray(sol["x"]).ravel()
        g = np.asarray(sol["g"]).ravel()
        skp, skd, sa = self._scales()
        z = [float(np.clip(x[0] * skp, *self.kp_b)), float(np.clip(x[1] * skd, *self.kd_b))]
        if self.tau_b is not None:
            z.append(float(np.clip(1 / (x[2] * sa), *self.tau_b)))
        return z, g, lbg, ubg, tags, stats

    def solve(self) -> TuneResult:
        t0 = time.perf_counter()
        start = self._start()
        self._check_start(start)
        first = start
        for rnd in range(1, self.max_rounds + 1):
            z, g, lbg, ubg, tags, stats = self._solve_once(start)
            feasible = np.all(g <= ubg + 1e-6) and np.all(g >= lbg - 1e-6)
            if not (stats["success"] or (feasible and "Iterations" in stats["return_status"])):
                raise InvalidRequestError(
                    "the limits cannot be met (IPOPT: " + stats["return_status"] + "); "
                    + _violated(g, lbg, ubg, tags))
            pd = self.controller(z)
            checks = verify_pd(self.plants, pd, ms_max=self.ms_max, weight=self.weight,
                               wc_max=self.wc_max, v_max=self.v_max, disturbance=self.d0,
                               horizon=self.horizon, band=self.band)
            if all(c.ok for c in checks):
                rate = None if self.measured else min(c.decay_rate for c in checks)
                peak = max(c.band_peak / p0 for c, p0 in zip(checks, self.peak0))
                return TuneResult(pd, rate, None if rate is None else _LN50 / rate, peak, checks,
                                  _active(g, lbg, ubg, tags, z, self), stats["return_status"],
                                  rnd, time.perf_counter() - t0, self.band)
            self._refine(checks)
            stable = all(c.stable_eigenvalues is not False and c.stable_nyquist for c in checks)
            start = z if stable else first      # warm start from a stable iterate
        bad = "; ".join(v for c in checks for v in c.violations)
        err = UnstableError if any(c.stable_eigenvalues is False or not c.stable_nyquist
                                   for c in checks) else ConvergenceError
        raise err(f"tune_pd: the dense-grid verification still fails after "
                  f"{self.max_rounds} grid refinements: {bad}")

    def _check_start(self, start):
        if self.measured:
            return
        pd = self.controller(start)
        for j, p in enumerate(self.plants):
            if np.any(np.linalg.eigvals(closed_loop_matrices(p, pd)[0]).real >= 0):
                raise InvalidRequestError(f"the start point Kp={start[0]:g}, Kd={start[1]:g} gives an "
                                          f"unstable closed loop on plant {j}; give a stable x0",
                                          key="x0")

    def _refine(self, checks):
        for j, c in enumerate(checks):
            extra = [w * (1 + np.linspace(-0.02, 0.02, 41)) for w in c.w_worst]
            self.grids[j] = np.unique(np.concatenate([self.grids[j], *extra]))
            if c.peak_actuator is not None and self.v_max is not None \
                    and c.peak_actuator > self.v_max:
                self.v_eff = self.v_eff * self.v_max / c.peak_actuator


def _violated(g, lbg, ubg, tags):
    viol = np.maximum(g - ubg, lbg - g)
    worst = {}
    for v, tag in zip(viol, tags):
        if v > 1e-6 and v > worst.get(tag, 0):
            worst[tag] = v
    if not worst:
        return "no constraint is violated at the last iterate; try other bounds or x0"
    items = sorted(worst.items(), key=lambda kv: -kv[1])
    return "violated: " + ", ".join(f"{t} (by {v:.3g})" for t, v in items[:3])


def _active(g, lbg, ubg, tags, z, prob):
    out = sorted({t for v, lo, hi, t in zip(g, lbg, ubg, tags)
                  if not t.startswith("eigenpair") and np.isfinite(hi) and lo != hi
                  and abs(v - hi) <= 1e-5 * max(1.0, abs(hi))})
    for name, val, (lo, hi) in (("Kp", z[0], prob.kp_b), ("Kd", z[1], prob.kd_b)):
        if np.isclose(val, hi, rtol=1e-6):
            out.append(f"{name} <= {hi:g}")
        elif np.isclose(val, lo, rtol=1e-6, atol=1e-12 * abs(hi)):
            out.append(f"{name} >= {lo:g}")
    return out
