"""The control gap: why the prototypes went unstable at Kp = 2.5-4 when the ROM allowed ~16.5.

The predicted limit of proportional feedback ``V_act = -Kp V_sensor`` is the
smallest ``Kp > 0`` at which ``1 + Kp L(j w)`` vanishes: with an open-loop
stable ``L`` that is the smallest ``1 / |L|`` over the phase crossovers
(:func:`avc.analysis.margins.allmargin`).  When ``L`` never crosses the
negative real axis (the ROM of eq. 3.4: gain margin infinite) there is no
finite limit, and the thesis's rule -- the gain at which a phase margin falls
to 3 deg (:func:`avc.tuning.ziegler_nichols.ultimate_gain`) -- is reported
instead, flagged as such.

A :class:`Loop` is the plant (a python-control system) times candidate
factors evaluated exactly on ``j w`` (delays are not Pade-approximated):

* :func:`high_modes` -- the FEM's modes above the ROM's fitted band, and the
  static (feedthrough) part of the modes the FEM truncates;
* :func:`opamp_poles` -- the closed-loop poles of the TL074 stages
  (``GBW / noise gain``); :func:`lowpass` -- the filter of eq. 3.15;
  :func:`derivative_path` -- the differentiator with its filter pole
  (eq. 3.14, ``C_f = C_d``) beside the proportional gain;
* :func:`sampled` -- the digital loop at ``Ts``: zero-order hold
  ``(1 - e^{-s Ts}) / (s Ts)`` and a one-sample computation delay (eq. 3.17
  uses ``e_f(k - 1)``), aliasing neglected;
* :func:`sensing_highpass` -- the sensor patch (capacitance ``C_p``) loaded by
  the input resistance of the controller (``R_in`` = 10 kOhm, Figure 73: the
  sensor drives U1 directly): ``s R C_p / (1 + s R C_p)``.

References
----------
Thesis Sections 3.5 (eq. 3.4, Ku = 16.52 at 3 deg), 3.6.1 (Figure 73,
eqs. 3.11-3.14, LTSpice Ku = 36.53), 3.6.2.2 (measured limits 2.5, 4, 2.5),
3.6.3 (eqs. 3.15-3.17, Ts = 20 us).  Franklin, Powell, Workman, *Digital
Control of Dynamic Systems* (1998), Sec. 4.3.3 (ZOH equivalent delay).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from avc.analysis.margins import allmargin
from avc.analysis.response import LoopResponse
from avc.errors import InvalidRequestError
from avc.tuning.ziegler_nichols import ultimate_gain

#: TL07x gain-bandwidth product (datasheet SLOS080), Hz
TL07X_GBW_HZ = 3e6


class Loop:
    """``plant(j w)`` times ``factors`` (callables of ``s``): the frequency-response protocol."""

    def __init__(self, plant, factors=(), name=""):
        self.plant = plant
        self.factors = tuple(factors)
        self.name = name
        self._resp = LoopResponse(plant)

    def poles(self):
        return self._resp.poles

    def frequency_response(self, omega):
        w = np.atleast_1d(np.asarray(omega, float))
        h = self._resp(w)
        for f in self.factors:
            h = h * f(1j * w)
        return h

    def with_factors(self, *factors, name=""):
        return Loop(self.plant, self.factors + factors, name or self.name)


@dataclass
class PLimit:
    """Predicted P-control limit ``Kp`` (V/V), the frequency (Hz) where the loop goes unstable, how found."""

    name: str
    Kp: float
    f_hz: float
    method: str           # "gain margin" (a true limit) or "3 deg phase-margin threshold"

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def _grid(loop, f_max_hz=2e5):
    base = LoopResponse(loop).grid()
    dense = np.geomspace(2 * np.pi, 2 * np.pi * f_max_hz, 8000)
    return np.unique(np.concatenate([base[(base > 0) & (base < dense[-1])], dense]))


def p_limit(loop: Loop, pm_threshold_deg: float = 3.0) -> PLimit:
    """Smallest ``Kp`` destabilising ``Kp L`` (see the module docstring).

    References
    ----------
    Thesis Section 3.5 (the 3 deg rule when the gain margin is infinite).
    """
    if np.any(np.real(loop.poles()) > 0):
        raise InvalidRequestError(f"{loop.name}: the open loop is unstable; the P limit needs a stable plant")
    w = _grid(loop)
    m = allmargin(loop, omega=w, open_loop_unstable_poles=0)
    finite = m.gain_margins[np.isfinite(m.gain_margins) & (m.gm_frequencies > 0)]
    if finite.size:
        i = int(np.argmin(np.where(m.gm_frequencies > 0, m.gain_margins, np.inf)))
        return PLimit(loop.name, float(finite.min()), float(m.gm_frequencies[i] / (2 * np.pi)), "gain margin")
    u = ultimate_gain(loop, pm_threshold_deg, omega=w)
    return PLimit(loop.name, float(u.Ku), float(u.w_u / (2 * np.pi)), f"{pm_threshold_deg:g} deg phase-margin threshold")


def pd_limit(loop: Loop, kd: float, filter_hz: float, kp_max: float = 60.0, n: int = 121) -> PLimit:
    """Smallest ``Kp`` making ``(Kp + Kd s / (1 + s / w_f)) L`` unstable (Nyquist count), by scan and bisection.

    References
    ----------
    Thesis eq. 3.14 (the differentiator with filter capacitor).
    """
    w = _grid(loop)

    def stable(kp):
        return allmargin(loop.with_factors(derivative_path(kp, kd, filter_hz)), omega=w,
                         open_loop_unstable_poles=0).stable
    kps = np.linspace(0.0, kp_max, n)
    bad = [k for k in kps[1:] if not stable(k)]
    if not bad:
        return PLimit(loop.name, float("inf"), float("nan"), f"stable up to Kp = {kp_max:g}")
    hi = bad[0]
    lo = hi - (kps[1] - kps[0])
    if not stable(lo):
        return PLimit(loop.name, 0.0, float("nan"), "unstable with the derivative path alone")
    for _ in range(30):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return PLimit(loop.name, float(hi), float("nan"), "Nyquist scan with the derivative path")


# -- candidate factors ----------------------------------------------------------------------------
def sampled(ts: float, computation_delay: bool = True):
    """ZOH ``(1 - e^{-s Ts}) / (s Ts)`` and, optionally, one sample of computation delay ``e^{-s Ts}``."""
    def factor(s):
        x = s * ts
        zoh = np.where(np.abs(x) > 1e-8, (1 - np.exp(-x)) / np.where(x == 0, 1, x), 1.0)
        return zoh * (np.exp(-x) if computation_delay else 1.0)
    return factor


def delay(t: float):
    """A pure delay ``e^{-s t}``."""
    return lambda s: np.exp(-s * t)


def lowpass(cutoff_hz: float, order: int = 1):
    """``(w_c / (s + w_c))^order``; eq. 3.15 is ``order = 1`` at 2 kHz."""
    wc = 2 * np.pi * cutoff_hz
    return lambda s: (wc / (s + wc)) ** order


def opamp_poles(noise_gains, gbw_hz: float = TL07X_GBW_HZ):
    """One pole at ``GBW / noise gain`` per op-amp stage (single-pole op-amp model)."""
    poles = [2 * np.pi * gbw_hz / g for g in noise_gains]
    return lambda s: np.prod([p / (s + p) for p in poles], axis=0)


def sensing_highpass(capacitance: float, resistance: float):
    """The sensor patch (``C_p``) loaded by ``R``: ``s R C_p / (1 + s R C_p)``."""
    tau = capacitance * resistance
    return lambda s: s * tau / (1 + s * tau)


def derivative_path(kp: float, kd: float, filter_hz: float):
    """``Kp + Kd s / (1 + s / w_f)`` (eq. 3.14) as a loop factor."""
    wf = 2 * np.pi * filter_hz
    return lambda s: kp + kd * s / (1 + s / wf)


def patch_capacitance(eps33: float, area: float, thickness: float) -> float:
    """Clamped capacitance ``eps33^S A / t`` of a patch electroded on its faces."""
    return eps33 * area / thickness


# -- plants ---------------------------------------------------------------------------------------
def rom_plant(rom: dict):
    """The ROM of eq. 3.4 from the ``[rom]`` table (``gain``, quadratic ``zeros`` and ``poles``)."""
    import control
    num = rom["gain"] * functools.reduce(np.polymul, rom["zeros"])
    den = functools.reduce(np.polymul, rom["poles"])
    return control.tf(num, den)


class FemPlant:
    """Actuator -> sensor voltage of a model file as a modal state space (``n_modes`` modes).

    The sign is chosen so that the static gain (with the truncated modes' static part, exact at
    ``s = 0``) is positive, as the ROM's: the loop is then ``V_act = -Kp V_sensor`` for both.
    ``effects``: candidate effects ``[(Effect, values), ...]`` applied to the model first (e.g. a
    prototype's fitted clamp).
    """

    def __init__(self, model, n_modes: int = 60, rayleigh=(4.5, 2.25e-6), overrides=(), effects=(), signals=()):
        from avc.gap.effects import build
        from avc.gap.predict import read_raw
        from avc.systems.plant import PiezoPlant
        structure = build(read_raw(model, overrides), effects, model)
        plant = PiezoPlant(structure, rayleigh=rayleigh)
        if len(plant.part.inputs) != 1 or len(plant.sensors) != 1:
            raise InvalidRequestError(f"the control gap needs one actuator and one sensor electrode; {model} has "
                                      f"{plant.part.inputs} and {plant.sensors}", key="electrodes")
        extra = [s for s in dict.fromkeys([signals] if isinstance(signals, str) else signals)
                 if s not in plant.sensors]
        self.modal = plant.select(plant.part.inputs, plant.sensors + extra).modal(n_modes)
        full = self.modal.to_statespace(static_correction=True)
        self.sign = 1.0 if float(np.real(np.ravel(full.dcgain())[0])) > 0 else -1.0
        self.f_hz = self.modal.frequencies_hz
        self.feedthrough = self.sign * np.asarray(full.D, float)[:, :1]
        self.outputs = list(full.output_labels)

    def statespace(self, above_hz: float = 0.0, static: bool = False):
        """The modes above ``above_hz`` (all by default), plus the truncated modes' static part."""
        import control
        k = len(self.modal.omega)
        keep = np.nonzero(self.f_hz > above_hz)[0]
        full = self.modal.to_statespace(static_correction=False)
        idx = np.concatenate([keep, k + keep])
        A = np.asarray(full.A)[np.ix_(idx, idx)]
        B = np.asarray(full.B)[idx]
        C = np.asarray(full.C)[:, idx]
        D = self.feedthrough if static else np.zeros_like(self.feedthrough)
        return control.ss(A, self.sign * B, C, D, outputs=self.outputs)


def delay_for_limit(loop: Loop, target: float, t_max: float = 200e-6, rtol: float = 1e-3) -> float:
    """The extra loop delay (s) that brings the P limit of ``loop`` down to ``target`` (bisection to ``rtol``)."""
    if p_limit(loop).Kp <= target:
        return 0.0
    lo, hi = 0.0, t_max
    if p_limit(loop.with_factors(delay(hi))).Kp > target:
        return float("inf")
    while hi - lo > rtol * hi:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if p_limit(loop.with_factors(delay(mid))).Kp > target else (lo, mid)
    return hi


# -- the study ------------------------------------------------------------------------------------
def study(reference: dict, model, n_modes: int = 60, rayleigh=(4.5, 2.25e-6), fem=None) -> list[PLimit]:
    """The P limits of the ROM, the ROM with each candidate, and the full model (Section 3.6.2.2's question).

    ``reference`` is the thesis reference table (``[rom]``, ``[circuits]``, ``[simulation]``,
    ``[materials.pzt5h]``, ``[plate.geometry]``); ``model`` the model file of the full FEM (or ``fem``,
    a :class:`FemPlant` already built).
    """
    import control
    rom = rom_plant(reference["rom"])
    fem = fem or FemPlant(model, n_modes, rayleigh)
    n_modes = len(fem.f_hz)
    band_hz = 1.1 * np.sqrt(np.max(np.array(reference["rom"]["poles"])[:, 2])) / (2 * np.pi)
    geo, pzt = reference["plate"]["geometry"], reference["materials"]["pzt5h"]
    c_p = patch_capacitance(pzt["eps33_F_m"], geo["patch_length_mm"] * geo["width_mm"] * 1e-6,
                            geo["patch_thickness_mm"] * 1e-3)
    r_in = reference["circuits"]["pd_Rin_ohm"]
    ts = reference["simulation"]["time_step_s"]
    opamps = opamp_poles([1 + 2.5, 3, 3])          # U1 at Kp = 2.5, the adders U3 and U4 (two inputs each)
    lp = lowpass(2e3)                              # eq. 3.15: 4000 pi rad/s
    base = Loop(rom, name="ROM (eq. 3.4)")
    high = control.ss(rom) + fem.statespace(band_hz)
    high_static = control.ss(rom) + fem.statespace(band_hz, static=True)
    full = fem.statespace(static=True)
    rows = [
        (base, None),
        (Loop(high, name=f"ROM + FEM modes above {band_hz:.0f} Hz"), None),
        (Loop(high_static, name="ROM + FEM modes above the band + truncated modes' static part"), None),
        (base.with_factors(opamps, name="ROM + TL074 stage poles (3 MHz / noise gain)"), None),
        (base.with_factors(sensing_highpass(c_p, r_in), name=f"ROM + sensing chain (C_p = {c_p * 1e9:.1f} nF, "
                           f"R_in = {r_in / 1e3:g} kOhm: {1 / (2 * np.pi * c_p * r_in):.0f} Hz high-pass)"), None),
        (base.with_factors(name="ROM + differentiator of Table 19 (Kd = 6.6e-4, C_f = C_d: 241 Hz)"),
         (6.6e-4, 1 / (2 * np.pi * 100e3 * 6.6e-9))),
        (base.with_factors(lp, name="ROM + low-pass of eq. 3.15 (2 kHz)"), None),
        (base.with_factors(sampled(ts, False), name=f"ROM + ZOH at {ts * 1e6:g} us"), None),
        (base.with_factors(sampled(ts), name=f"ROM + sampled loop at {ts * 1e6:g} us (ZOH + one-sample delay)"),
         None),
        (Loop(fem.statespace(), name=f"full FEM ({n_modes} modes)"), None),
        (Loop(full, name=f"full FEM ({n_modes} modes + static part of the rest)"), None),
        (Loop(full, (opamps, sensing_highpass(c_p, r_in)), name="full FEM + op-amp poles + sensing chain "
              "(the analog loop)"), None),
        (Loop(full, (sampled(ts), lp), name=f"full FEM + sampled loop at {ts * 1e6:g} us + eq. 3.15 filter "
              "(the simulated loop)"), None),
    ]
    return [p_limit(loop) if pd is None else pd_limit(loop, *pd) for loop, pd in rows]


def markdown_table(limits, measured) -> str:
    """The study as a Markdown table: limit, frequency, method, ratio to the measured range."""
    lo, hi = min(measured), max(measured)
    lines = [f"| loop | P limit Kp | at (Hz) | how found | Kp / measured ({lo:g}-{hi:g}) |",
             "|---|---|---|---|---|"]
    for r in limits:
        ratio = f"{r.Kp / hi:.2f}-{r.Kp / lo:.2f}" if np.isfinite(r.Kp) else "-"
        f = f"{r.f_hz:.0f}" if np.isfinite(r.f_hz) else "-"
        lines.append(f"| {r.name} | {r.Kp:.3g} | {f} | {r.method} | {ratio} |")
    return "\n".join(lines)


# -- the analog chain: what each candidate would need to reach the measured limits ----------------
def capacitive_load(r_out: float, c_load: float, noise_gain: float = 3.0, gbw_hz: float = TL07X_GBW_HZ):
    """An op-amp stage driving a capacitive load ``c_load`` through its open-loop output resistance ``r_out``.

    Single-pole op-amp ``A = w_GBW / s``, feedback taken at the load, ``beta = 1 / noise_gain``: the loop
    gain gains the pole ``1 / (r_out c_load)`` and the stage's closed-loop response is
    ``beta w_GBW / (s (1 + s r_out c_load) + beta w_GBW)`` (relative to its ideal gain): a second-order
    peak at ``sqrt(beta w_GBW / (r_out c_load))`` with damping ``1 / (2 sqrt(beta w_GBW r_out c_load))``.
    """
    bw = 2 * np.pi * gbw_hz / noise_gain
    tau = r_out * c_load
    return lambda s: bw / (s * (1 + s * tau) + bw)


def crosstalk(c_x: float, c_p: float):
    """Capacitive coupling ``c_x`` from the actuator lead to the (high-impedance) sensor lead: the
    sensor sees ``c_x / (c_p + c_x)`` of the actuator voltage, in phase, beside the structural path
    (the measured convention has a positive static gain, so the two add)."""
    ratio = c_x / (c_p + c_x)
    return lambda s: ratio * np.ones_like(s)


def ground_return(r_g: float, c_p: float):
    """The actuator's current ``s c_p V_act`` through a ground lead ``r_g`` shared with the sensor: the
    substrate rises to ``s r_g c_p V_act`` above the controller's ground, and the sensor, read against
    that ground, sees it beside the structural path (in the measured sign convention, static gain > 0)."""
    return lambda s: s * r_g * c_p


class _Parallel:
    """``L(s) + f(s)``: a path beside the plant (cross-talk, shared ground) as a loop factor on a Loop."""

    def __init__(self, loop: Loop, path, name):
        self.loop, self.path, self.name = loop, path, name
        self.factors = loop.factors

    def poles(self):
        return self.loop.poles()

    def frequency_response(self, omega):
        w = np.atleast_1d(np.asarray(omega, float))
        h = self.loop._resp(w) + self.path(1j * w)
        for f in self.factors:
            h = h * f(1j * w)
        return h

    def with_factors(self, *factors, name=""):
        out = _Parallel(self.loop, self.path, name or self.name)
        out.factors = self.factors + factors
        return out


@dataclass
class ChainCandidate:
    """What one analog-chain candidate needs to bring the loop's P limit to the measured values."""

    name: str
    parameter: str
    unit: str
    nominal: float                   # the value of the prototypes' parts (or a typical one)
    plausible: tuple                 # the range the parts make plausible
    limit_at_nominal: float          # the P limit with the nominal value
    needed: dict                     # measured limit -> value that gives it (inf: none in the range scanned)
    plausible_verdict: str = ""

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def _kp(loop) -> float:
    """The P limit, or inf when the loop neither crosses the negative real axis nor has a 3-deg gain."""
    try:
        return p_limit(loop).Kp
    except InvalidRequestError:
        return float("inf")


def _needed(make, target: float, lo: float, hi: float, rtol: float = 1e-3) -> float:
    """The parameter in [lo, hi] (log bisection) at which the P limit of ``make(value)`` reaches ``target``,
    assuming the limit falls as the parameter grows; inf if even ``hi`` does not get there."""
    if _kp(make(lo)) <= target:
        return lo
    if _kp(make(hi)) > target:
        return float("inf")
    while hi / lo > 1 + rtol:
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if _kp(make(mid)) > target else (lo, mid)
    return float(hi)


def chain_candidates(reference: dict, model=None, fem=None, targets=None) -> list[ChainCandidate]:
    """Rank the analog-chain candidates of the control gap (Section 3.6.2.2) on the full model's loop.

    The loop is the full FEM (60 modes and the static part of the rest) with the TL074 stages of the
    measured circuit (Figure 73: U1 at the gain Kp, the adders U3 and U4); each candidate is added
    alone, with a parameter swept until the P limit reaches each measured value (2.5 and 4,
    ``[experiment].real_stability_limit_Kp``).  The nominal or typical value of the parts and the range
    they make plausible are stated per candidate (module docstring of each factor).
    """
    fem = fem or FemPlant(model)
    targets = sorted(set(targets or reference["experiment"]["real_stability_limit_Kp"]))
    geo, pzt = reference["plate"]["geometry"], reference["materials"]["pzt5h"]
    c_p = patch_capacitance(pzt["eps33_F_m"], geo["patch_length_mm"] * geo["width_mm"] * 1e-6,
                            geo["patch_thickness_mm"] * 1e-3)
    r_in = reference["circuits"]["pd_Rin_ohm"]
    full = fem.statespace(static=True)
    base = Loop(full, (opamp_poles([1 + 2.5, 3]),), name="full FEM + U1, U3")
    analog = base.with_factors(opamp_poles([3]))

    rows = []

    def add(name, parameter, unit, nominal, plausible, make, lo, hi):
        needed = {t: _needed(make, t, lo, hi) for t in targets}
        worst = max(needed.values())
        inside = all(plausible[0] <= v <= plausible[1] for v in needed.values())
        verdict = ("plausible" if inside else "not plausible" if np.isfinite(worst) else
                   "cannot reach the measured limits")
        rows.append(ChainCandidate(name, parameter, unit, nominal, plausible, _kp(make(nominal)), needed, verdict))

    # the op-amp stage U4 driving the actuator patch (C_p) through its open-loop output resistance
    add("U4 driving the actuator's capacitance", "open-loop output resistance R_o", "Ohm", 100.0, (30.0, 300.0),
        lambda r: base.with_factors(capacitive_load(r, c_p)), 1.0, 1e5)
    # sensor loading: the controller's input resistance (a high-pass with C_p) and a capacitive load
    add("sensor loaded by the controller input", "input resistance R_in", "Ohm", r_in, (1e3, 1e6),
        lambda r: analog.with_factors(sensing_highpass(c_p, r)), 10.0, 1e8)
    # actuator -> sensor cross-talk: capacitance between the leads; a shared ground return
    add("cross-talk between actuator and sensor leads", "coupling capacitance C_x", "F", 50e-12, (1e-12, 200e-12),
        lambda c: _Parallel(analog, crosstalk(c, c_p), "cross-talk"), 1e-13, 1e-6)
    add("actuator current through a shared ground lead", "ground-lead resistance R_g", "Ohm", 0.86, (0.1, 5.0),
        lambda r: _Parallel(analog, ground_return(r, c_p), "ground"), 1e-3, 1e4)
    # modes above the model's: the limit with more modes (and the static part of the rest)
    return rows


def mode_convergence(model, counts=(30, 60, 100, 150), rayleigh=(4.5, 2.25e-6)) -> list[PLimit]:
    """The full model's analog-loop P limit (the TL074 stages of the measured circuit) with ``counts`` modes
    and the static part of the rest: modes above the model's 60 as a candidate."""
    out = []
    for n in counts:
        fem = FemPlant(model, n, rayleigh)
        loop = Loop(fem.statespace(static=True), (opamp_poles([1 + 2.5, 3, 3]),), name=f"full FEM, {n} modes")
        out.append(p_limit(loop))
    return out
