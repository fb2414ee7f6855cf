"""What a controller does on a plant, checked independently of the optimiser.

:func:`check_loop` closes a controller around one plant in its loops (:mod:`avc.tuning.loops`) and
reports, for each mode it is asked about: the open-loop frequency and damping, the closed-loop ones
in the continuous loop (Pade delay one order above the design's), in the sampled loop and in the
analog loop, and the peak attenuation of ``|G / (1 + C G)|`` around the mode in dB; then ``Ms``
(every local maximum of ``|S|`` on a dense grid with the exact delay, refined by a vectorised zoom:
:func:`s_peaks`) and closed-loop stability by the Nyquist count on that grid
(:func:`avc.analysis.nyquist.encirclements`), the largest sampled-loop ``|z|``, the analog loop's
rightmost pole and the peak actuator
voltage ``|u + d|`` of a step disturbance in the sampled loop. :func:`evaluate` does it for several
plants; :func:`verify` for a :class:`~avc.tuning.design.DesignProblem`'s plants and limits.

References
----------
Skogestad, S., Postlethwaite, I. (2005). Multivariable Feedback Control, 2nd ed., Sections 2.4.3
(Ms) and 4.9 (Nyquist); thesis Section 3.6.2.2 (8 V step, Table 21 peak magnitudes).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from avc.tuning.controllers import section_blocks
from avc.tuning.loops import Loops, ModalPlant, modes_of

#: Relative tolerance of the verification on Ms and on the actuator rails.
RTOL = 1e-3


class ControlledPlant:
    """``C(j w) G(j w)`` with the exact delay of ``C``: the frequency-response protocol of
    :class:`avc.analysis.LoopResponse`, with the open-loop poles of both."""

    def __init__(self, plant_ss, controller):
        from avc.analysis.response import LoopResponse
        self.g = LoopResponse(plant_ss)
        self.c = controller

    def frequency_response(self, omega):
        w = np.asarray(omega, float)
        return self.c.response(w) * self.g(w)

    def poles(self):
        A = self.c.realisation()[0]
        return np.concatenate([self.g.poles, np.linalg.eigvals(A) if A.size else []])


@dataclass
class ModeResult:
    """Open and closed-loop frequency (Hz) and damping of one mode, in each loop, and its peak."""

    f_open: float
    zeta_open: float
    f: float
    zeta: float
    decay: float
    f_sampled: float | None = None
    zeta_sampled: float | None = None
    f_analog: float | None = None
    zeta_analog: float | None = None
    peak_dB: float | None = None          # closed-loop peak over open-loop peak (negative: attenuated)
    peak_ratio: float | None = None

    def to_dict(self):
        return dict(self.__dict__)


@dataclass
class LoopCheck:
    """A controller on one plant: the modes, Ms, stability in each loop, actuator; ``ok`` when every
    limit holds."""

    name: str
    Ms: float
    w_ms: float
    stable_nyquist: bool
    abscissa: float
    radius: float | None
    radius_f_hz: float | None
    analog_abscissa: float | None
    modes: list
    targets: list
    controller_zeta: list
    peak_actuator: float | None
    violations: list = field(default_factory=list)
    w_worst: list = field(default_factory=list)
    abscissa_f_hz: float | None = None        # frequency of the continuous loop's rightmost pole
    analog_f_hz: float | None = None          # and of the analog loop's
    settling: object = None                   # avc.tuning.settling.Settling of the design's signal

    @property
    def ok(self) -> bool:
        return not self.violations

    @property
    def stable(self) -> bool:
        return self.stable_continuous and self.stable_sampled and self.stable_analog

    @property
    def stable_continuous(self) -> bool:
        return self.stable_nyquist and self.abscissa < 0

    @property
    def stable_sampled(self) -> bool:
        return self.radius is None or self.radius < 1

    @property
    def stable_analog(self) -> bool:
        return self.analog_abscissa is None or self.analog_abscissa < 0

    @property
    def target_zeta(self):
        return [self.modes[i].zeta for i in self.targets]

    @property
    def target_decay(self):
        return [self.modes[i].decay for i in self.targets]

    @property
    def worst_peak_ratio(self):
        return max(self.modes[i].peak_ratio for i in self.targets)

    def to_dict(self):
        out = {k: v for k, v in self.__dict__.items() if k not in ("modes", "settling")}
        out["modes"] = [m.to_dict() for m in self.modes]
        out["settling"] = None if self.settling is None else self.settling.to_dict()
        out.update(ok=self.ok, stable=self.stable, stable_continuous=self.stable_continuous,
                   stable_sampled=self.stable_sampled, stable_analog=self.stable_analog,
                   target_zeta=self.target_zeta)
        return out


def dense_grid(plant: ModalPlant, controller=None):
    """The verification grid: :func:`avc.tuning.verify.dense_grid` of the plant plus 121 points
    around every oscillatory controller pole."""
    from avc.tuning.verify import dense_grid as plant_grid
    w = plant_grid([plant.ss])
    if controller is not None:
        A = controller.realisation()[0]
        poles = np.linalg.eigvals(A) if A.size else []
        t = np.tan(np.linspace(-1.55, 1.55, 121)) * 0.7
        extra = [abs(p.imag) + abs(p.real) * t for p in poles if p.imag > 0]
        w = np.unique(np.concatenate([w, *extra]))
    return w[w > 0]


def check_loop(loops: Loops, controller, *, modes, targets, ms_max=None, disturbance=None, rails=None,
               horizon=None) -> LoopCheck:
    """Close ``controller`` around ``loops.plant`` (module docstring).

    Parameters
    ----------
    loops : Loops
    controller : PDController or SectionController (with ``realisation()``)
    modes : list of int
        Blocks of ``loops.plant`` to report (e.g. every seen mode in the band).
    targets : list of int
        Indices into ``modes`` of the target modes.
    ms_max, rails : float, optional
        Limits to check (``violations``).
    disturbance : float, optional
        Step on the actuator (V) for the actuator peak.
    horizon : float, optional
        Simulated time (s) of the actuator check (default :func:`actuator_steps`).
    """
    from avc.analysis.nyquist import encirclements
    from avc.analysis.response import LoopResponse
    plant = loops.plant
    K = controller.realisation()
    w = dense_grid(plant, controller)
    resp = LoopResponse(ControlledPlant(plant.ss, controller))
    h = resp(w)
    peaks = s_peaks(resp, w, h)
    ms_peak = max(peaks, key=lambda p: p[1])
    n_rhp, _ = resp.open_loop_rhp()
    nyq = n_rhp + encirclements(w, h, resp(np.array([0.0]))[0]) == 0
    # continuous loop, one Pade order above the design's
    fine = Loops(plant, loops.delay, loops.pade_order + 1, None, None)
    n = fine.continuous[0].shape[0]
    lam, W, V = sla.eig(fine.matrix(K), left=True, right=True)
    # the modes left out of the loop (ModalPlant.decoupled) keep their open-loop poles in every loop:
    # the rightmost pole and the largest |z| are over them too
    dec = np.asarray(plant.decoupled, complex)
    top = lam[np.argmax(lam.real)] if not dec.size or lam.real.max() >= dec.real.max() else dec[np.argmax(dec.real)]
    cblocks = [(n + a, n + b) for a, b in section_blocks(controller.sections())]
    picked = modes_of(lam, W, V, [plant.blocks[b] for b in modes] + cblocks)
    results = []
    for b, (_, s, f, z, _) in zip(modes, picked[:len(modes)]):
        ratio = _peak_ratio(plant, b, w, h)
        results.append(ModeResult(float(plant.wn[b] / 2 / np.pi), float(plant.zeta[b]), f, z, float(-s.real),
                                  peak_ratio=ratio, peak_dB=float(20 * np.log10(ratio))))
    czeta = [p[3] for p in picked[len(modes):]]
    radius = rf = None
    if loops.ts:
        M = loops.matrix(K, "sampled")
        lam_d, Wd, Vd = sla.eig(M, left=True, right=True)
        zs = np.concatenate([lam_d, np.exp(dec * loops.ts)])
        j = int(np.argmax(np.abs(zs)))
        radius, rf = float(abs(zs[j])), float(abs(np.angle(zs[j])) / (2 * np.pi * loops.ts))
        for r, (_, _, f, z, _) in zip(results, modes_of(lam_d, Wd, Vd, [plant.blocks[b] for b in modes],
                                                        discrete_ts=loops.ts)):
            r.f_sampled, r.zeta_sampled = f, z
    a_abs = a_f = None
    if loops.analog_plant is not None:
        lam_a, Wa, Va = sla.eig(loops.matrix(K, "analog"), left=True, right=True)
        pa = np.concatenate([lam_a, dec])
        a_abs = float(pa.real.max())
        a_f = float(abs(pa[np.argmax(pa.real)].imag) / (2 * np.pi))
        for r, (_, _, f, z, _) in zip(results, modes_of(lam_a, Wa, Va, [plant.blocks[b] for b in modes])):
            r.f_analog, r.zeta_analog = f, z
    peak = None
    if disturbance is not None and loops.ts and radius < 1:
        steps = int(horizon / loops.ts) if horizon else actuator_steps(loops)
        peak = float(np.max(np.abs(sampled_actuator(loops, K, disturbance, steps))))
    check = LoopCheck(plant.name, ms_peak[1], ms_peak[0], bool(nyq), float(top.real), radius, rf,
                      a_abs, results, list(targets), czeta, peak,
                      abscissa_f_hz=float(abs(top.imag) / (2 * np.pi)), analog_f_hz=a_f)
    _violations(check, ms_max, rails, peaks)
    return check


def s_peaks(resp, w, h, rounds=4, points=17):
    """``[(w, |S|)]``: every local maximum of ``|S| = 1 / |1 + L|`` on the grid ``w`` (``h = L(j w)``),
    each refined by ``rounds`` zooms of ``points`` points between its neighbours (all peaks at once,
    vectorised: the bracket shrinks ``(points - 1) / 2`` times per round), and the two grid ends
    (the supremum of a strictly proper loop is approached at a grid end)."""
    mag = 1.0 / np.abs(1.0 + h)
    idx = np.nonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:]))[0] + 1
    out = [(float(w[0]), float(mag[0])), (float(w[-1]), float(mag[-1]))]
    if idx.size:
        lo, hi = np.log(w[idx - 1]), np.log(w[idx + 1])
        best_w, best_m = w[idx].astype(float), mag[idx].astype(float)
        t = np.linspace(0.0, 1.0, points)
        for _ in range(rounds):
            x = np.exp(lo[:, None] + (hi - lo)[:, None] * t[None, :])
            m = (1.0 / np.abs(1.0 + resp(x.ravel()))).reshape(x.shape)
            k = np.argmax(m, axis=1)
            r = np.arange(idx.size)
            better = m[r, k] > best_m
            best_w[better], best_m[better] = x[r, k][better], m[r, k][better]
            step = (hi - lo) / (points - 1)
            lo, hi = np.log(x[r, k]) - step, np.log(x[r, k]) + step
        out += [(float(a), float(b)) for a, b in zip(best_w, best_m)]
    return sorted(out)


def _peak_ratio(plant, b, w, h):
    """Closed over open-loop peak of ``|G|`` within 15 % of mode ``b`` (and not past a neighbour)."""
    seen = sorted(plant.wn[plant.seen_modes()])
    wb = plant.wn[b]
    lo = max([np.sqrt(x * wb) for x in seen if x < wb * 0.999] + [wb / 1.15])
    hi = min([np.sqrt(x * wb) for x in seen if x > wb * 1.001] + [wb * 1.15])
    sel = (w >= lo) & (w <= hi)
    g = plant.response(w[sel])
    return float(np.max(np.abs(g / (1 + h[sel]))) / np.max(np.abs(g)))


def _violations(c: LoopCheck, ms_max, rails, peaks):
    if ms_max is not None and c.Ms > ms_max * (1 + RTOL):
        c.violations.append(f"Ms = {c.Ms:.4g} > {ms_max:.4g} at {c.w_ms:.6g} rad/s ({c.name})")
    c.w_worst.append(c.w_ms)
    c.w_worst += [w for w, m in peaks[1:-1] if ms_max is not None and m > 0.95 * ms_max]
    if not c.stable_continuous:
        c.violations.append(f"continuous loop unstable (Nyquist: {'stable' if c.stable_nyquist else 'unstable'}, "
                            f"rightmost pole {c.abscissa:.4g} 1/s) ({c.name})")
    if not c.stable_sampled:
        c.violations.append(f"sampled loop unstable (|z| = {c.radius:.6f} near {c.radius_f_hz:.0f} Hz) ({c.name})")
    if not c.stable_analog:
        c.violations.append(f"analog loop unstable (rightmost pole {c.analog_abscissa:.4g} 1/s) ({c.name})")
    if rails is not None and c.peak_actuator is not None and c.peak_actuator > rails * (1 + RTOL):
        c.violations.append(f"peak actuator |u + d| = {c.peak_actuator:.4g} V > {rails:g} V ({c.name})")


def actuator_steps(loops: Loops) -> int:
    """Samples of the actuator check: three periods of the lowest mode the pair sees (its first
    overshoots; later peaks are smaller as the modes decay)."""
    p = loops.plant
    return int(3 * 2 * np.pi / p.wn[p.seen_modes()[0]] / loops.ts)


def sampled_actuator(loops: Loops, K, disturbance, steps):
    """``u(k) + d`` of the linear sampled loop for a step ``d`` on the actuator (``steps + 1`` samples)."""
    M = loops.matrix(K, "sampled")
    n = loops.discrete[0].shape[0]
    b = np.zeros(M.shape[0])
    b[:n], b[n] = loops.discrete[1][:, 0] * disturbance, disturbance
    x = np.zeros(M.shape[0])
    out = np.empty(steps + 1)
    for k in range(steps + 1):
        out[k] = x[-1] + disturbance
        x = M @ x + b
    return out


def evaluate(plants, controller, *, names=None, modes=None, targets=(2, 3), delay=20e-6, pade_order=2,
             ts=20e-6, analog=None, ms_max=None, disturbance=None, rails=None, band_hz=None):
    """:func:`check_loop` on every plant: ``modes`` (1-based among the seen modes; default every seen
    mode below ``band_hz[1]``, else the targets) are reported, ``targets`` are flagged."""
    plants = list(plants) if isinstance(plants, (list, tuple)) else [plants]
    names = names or [f"plant {j}" for j in range(len(plants))]
    out = []
    for p, name in zip(plants, names):
        mp = p if isinstance(p, ModalPlant) else ModalPlant(p, name)
        lp = Loops(mp, delay, pade_order, ts, analog)
        seen = mp.seen_modes()
        if modes is None:
            top = band_hz[1] * 2 * np.pi if band_hz else max(mp.wn[mp.targets(targets)]) * 1.001
            numbers = [i + 1 for i, b in enumerate(seen) if mp.wn[b] <= top]
        else:
            numbers = list(modes)
        blocks = mp.targets(numbers)
        tblocks = mp.targets(targets)
        out.append(check_loop(lp, controller, modes=blocks, targets=[blocks.index(b) for b in tblocks],
                              ms_max=ms_max, disturbance=disturbance, rails=rails))
    return out


def verify(problem, controller):
    """The checks of a :class:`~avc.tuning.design.DesignProblem`'s plants and limits: with its settling
    signal, the settling time on every plant (:mod:`avc.tuning.settling`, in the check's ``settling``;
    a violation above ``settling_max`` by more than 1 % and a sample); with the modal one, the target
    modes' ``ln 50`` over their slowest decay within 1 % of ``settling_max``."""
    from avc.tuning import settling
    o = problem.opt
    checks = [check_loop(lp, controller, modes=t, targets=list(range(len(t))), ms_max=o["ms_max"],
                         disturbance=o["disturbance"], rails=o["rails"])
              for lp, t in zip(problem.loops, problem.targets)]
    K = controller.realisation()
    for c, lp, band in zip(checks, problem.loops, problem.settling_bands):
        if not c.stable_sampled:
            continue
        c.settling = settling.settling(lp, lp.matrix(K, "sampled"), o["settling_signal"], o["disturbance"], band)
        t, limit = c.settling.time, o["settling_max"]
        if limit is not None and t > limit * 1.01 + lp.ts:
            c.violations.append(f"{o['settling_signal']} settles within {band:.3g} after {t:.4g} s > {limit:g} s "
                                f"({c.name})" if np.isfinite(t) else
                                f"{o['settling_signal']} does not settle within {band:.3g} ({c.name})")
    if problem.modal_settling:
        for c in checks:
            ts = np.log(50) / min(c.target_decay)
            if ts > o["settling_max"] * 1.01:
                c.violations.append(f"modal settling {ts:.4g} s > {o['settling_max']:g} s ({c.name})")
    return checks


def quick_merit(problem, z, explain=False, unstable=None):
    """``(feasible, objective, stable)`` of the family's point ``z`` on the problem's own grids (what
    the scan ranks and the solves start from); with ``explain``, a sentence naming what the first
    of the points ``z`` violates; ``unstable`` as :func:`quick_check`'s."""
    if explain:
        z = np.asarray(z[0] if isinstance(z, list) else z, float)
    fam, o = problem.family, problem.opt
    # the Ms rows exactly as the NLP has them, so that a feasible start is feasible for the NLP
    grid = problem.grid_constraints()
    vals = grid.evaluate(np.r_[z, 0.0])[0]
    ms_bad = [tag for tag, (a, b) in grid.tags if tag.startswith("Ms") and np.max(vals[a:b]) > 0]
    out = quick_check(problem, fam.controller(fam.values(z), o["delay"], o["pade_order"]), explain,
                      ms_check=False, unstable=unstable)
    if explain:
        return "; ".join([f"|S| above the limit ({t})" for t in ms_bad] + ([out] if out else []))
    return (out[0] and not ms_bad), out[1], out[2]


def quick_check(problem, controller, explain=False, controller_modes=True, ms_check=True, unstable=None):
    """:func:`quick_merit` for any controller (with ``sections()``), and the worst Ms on the grids:
    ``(feasible, objective, stable, Ms)``; ``controller_modes=False`` leaves the controller's own
    resonances out of the damping objective. An unstable loop ends the check (objective ``None``)
    unless a list ``unstable`` is given: then ``(plant, "sampled" | "analog")`` of every unstable
    sampled or analog loop is appended to it and the objective is still computed."""
    from avc.tuning.controllers import section_response
    o = problem.opt
    secs = controller.sections()
    K = controller.realisation()
    vals, bad, any_unstable, worst_ms = [], [], False, 0.0
    for j, lp in enumerate(problem.loops):
        h = section_response(secs, problem.grids[j]) * problem.grid_response(j)
        ms = float(np.max(1 / np.abs(1 + h)))
        worst_ms = max(worst_ms, ms)
        if ms_check and ms > o["ms_max"]:
            bad.append(f"Ms = {ms:.3g} > {o['ms_max']:g} ({problem.names[j]})")
        n = lp.continuous[0].shape[0]
        lam, W, V = sla.eig(lp.matrix(K), left=True, right=True)
        if lam.real.max() >= -1e-3:
            bad.append(f"continuous loop unstable ({problem.names[j]})")
            any_unstable = True
        for kind, on in (("sampled", lp.ts), ("analog", lp.analog_plant is not None)):
            if not on:
                continue
            ev = np.linalg.eigvals(lp.matrix(K, kind))
            if (np.max(np.abs(ev)) >= 1) if kind == "sampled" else (ev.real.max() >= 0):
                bad.append(f"{kind} loop unstable ({problem.names[j]})")
                any_unstable = True
                if unstable is not None:
                    unstable.append((j, kind))
        if any_unstable and not explain and unstable is None:
            return False, None, False, None
        blocks = [lp.plant.blocks[b] for b in problem.targets[j]]
        cbl = [(n + a, n + b) for a, b in section_blocks(secs)]
        picked = modes_of(lam, W, V, blocks + cbl)
        if o["objective"] == "damping":
            vals.append(min(p[3] for p in (picked if controller_modes else picked[:len(blocks)])))
        elif o["objective"] == "decay":
            vals.append(min(-p[1].real for p in picked[:len(blocks)]))
        else:
            ratios = []
            for ww, peak0 in problem.windows[j]:
                gg = lp.plant.response(ww)
                hh = section_response(secs, ww) * gg * np.exp(-1j * ww * o["delay"])
                ratios.append(float(np.max(np.abs(gg / (1 + hh))) / peak0))
            vals.append(2 * np.log(max(ratios)))
    if explain:
        return "; ".join(bad)
    return not bad, (max(vals) if o["objective"] == "peak" else min(vals)), not any_unstable, worst_ms
