"""The scripting API: each step of ``avc run`` as one function with a clear result.

The functions read like the command line (``avc modal``, ``avc frf``, ``avc fit``, ``avc margins``,
``avc tune``, ``avc simulate``, ``avc netlist``, ``avc spice``), and ``avc run`` is built from them,
so a variant of the main job (another patch position, another controller, another prototype) is a
few lines::

    from avc import api
    patch = [28, 88]                               # mm along the plate: both patches moved
    model = api.build("models/thesis_plate.toml", [("layers.0.y_mm", patch), ("layers.2.y_mm", patch)])
    G = api.loop_plant(api.fit(api.frf(model).frd, poles=8).tf)
    controller = api.tune(G).controller

Design: this module may import anything; nothing in avc imports it except ``avc.pipeline`` and the
``avc run`` command (docs/pipeline.md).

Loop polarity: every loop is a unit negative-feedback loop ``u = -C(s) y`` around
:func:`loop_plant`, the actuator -> sensor plant multiplied by the sign of its static gain, so that
the static gain is positive as in the thesis's ROM (eq. 3.4). :mod:`avc.simulate` reads the sensor
with the same polarity (``avc.simulate.piezo``), so one controller serves margins, tuning,
simulation and the circuit.

References
----------
Thesis Sections 3.1-3.6 (the workflow), eq. 3.4 (ROM), Tables 2 and 11, Figures 65-67, 92.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from avc.errors import InvalidRequestError
from avc.threads import single

from avc.defaults import BAND_HZ, FRF_POINTS, LAW, POLARITY, RAYLEIGH, SAMPLE_S, SETTLING_BAND_V, \
    SIM_METHOD, SIM_MODES, SIM_STEPS, STEP_VOLTS  # noqa: F401 (the defaults, re-exported)
#: Modes of the plant's modal state space (:func:`plant`), as ``avc margins MODEL --modes``.
PLANT_MODES = 60


@dataclass
class Model:
    """A built model: its file, the overrides, the text that was read, and the FEM structure."""

    path: Path
    overrides: list
    structure: object
    text: str

    @property
    def name(self) -> str:
        return self.structure.spec["model"]["name"]


@single
def build(model, overrides=(), progress=None) -> Model:
    """Read a model file (``--set`` style overrides ``[(key, value), ...]``) and build its FEM.

    ``progress``: a bar on stderr (default: when stderr is a terminal; ``AVC_QUIET=1`` silences
    it), as every long function of this module (:mod:`avc.progress`).

    References
    ----------
    Thesis Section 3.1 (the plate model); ``docs/model-files.md``.
    """
    from avc.cuf.structure import load_structure
    from avc.progress import Stages
    path = Path(model)
    from avc.errors import ModelFileError
    from avc.io.files import read_text
    text = read_text(path, "model file", ModelFileError)
    with Stages(f"avc.build {path.name}", 1, progress) as stages:
        stages.step("reading and assembling the FEM")
        structure = load_structure(path, list(overrides))
    return Model(path, list(overrides), structure, text)


def _piezo_plant(model: Model, inputs=None, electrodes="open", rayleigh=None):
    """The model's ``PiezoPlant`` for these settings, built once per :class:`Model` (its condensation
    is most of its cost; ``avc run`` asks for the same plant in several steps)."""
    from avc.systems.plant import PiezoPlant
    cache = model.__dict__.setdefault("_piezo", {})
    key = (tuple(inputs) if inputs else None, electrodes, None if rayleigh is None else tuple(map(float, rayleigh)))
    if key not in cache:
        cache[key] = PiezoPlant(model.structure, inputs=list(inputs) if inputs else None, electrodes=electrodes,
                                rayleigh=rayleigh)
    return cache[key]


@single
def modes(model: Model, n=None, electrodes="open", progress=None):
    """Natural frequencies, kinds and shapes (thesis eq. 2.7): a ``ModalResult``."""
    from avc.progress import Stages
    with Stages(f"avc.modes {model.name}", 1, progress) as stages:
        stages.step("modal solve")
        return model.structure.modal(n, electrodes=electrodes)


def _names(value, what):
    """``None``, a name or a list of names -> ``None`` or a list of distinct names."""
    if value is None:
        return None
    names = [value] if isinstance(value, str) else value
    if not isinstance(names, (list, tuple)) or not names or not all(isinstance(n, str) and n for n in names):
        raise InvalidRequestError(f"expected a signal name or a list of names, got {value!r}", key=what)
    twice = [n for i, n in enumerate(names) if n in names[:i]]
    if twice:
        raise InvalidRequestError(f"{twice[0]!r} is named twice", key=what)
    return list(names)


def _piezo(model: Model, input, output, rayleigh):
    """The :class:`PiezoPlant` driving ``input`` and the input and output names, checked.

    Defaults: the first actuator and the first sensor electrode of the model file.  An output is
    a sensor electrode, a probe output (``tip_uz``) or a probe (its six outputs).
    """
    electrodes = list(model.structure.electrodes)
    inputs = _names(input, "input")
    for name in inputs or ():
        if name not in electrodes:
            raise InvalidRequestError(f"no electrode {name!r} to drive in {model.name}; its electrodes are "
                                      f"{', '.join(electrodes) or 'none'}", file=model.path, key="input")
    piezo = _piezo_plant(model, inputs, rayleigh=rayleigh)
    inputs = inputs or piezo.part.inputs[:1]
    outputs = _names(output, "output") or piezo.sensors[:1]
    if not inputs or not outputs:
        raise InvalidRequestError("the model has no electrode with role = 'actuator' and one with role = "
                                  "'sensor' (docs/model-files.md, [[electrodes]]): there is no actuator -> "
                                  "sensor plant; give electrodes these roles (avc run needs them) or name the "
                                  "channels (input= and output= of avc.api, --input and --output of avc frf, "
                                  "margins and tune)", file=model.path)
    valid = piezo.system.outputs
    for name in outputs:
        if name not in valid and not any(v.startswith(f"{name}_") for v in valid):
            raise InvalidRequestError(f"no output {name!r} in {model.name} driven by {', '.join(inputs)}; "
                                      f"its outputs are {', '.join(valid)} (or a probe's name for its six)",
                                      file=model.path, key="output")
    return piezo, inputs, outputs


@single
def plant(model: Model, input=None, output=None, modes=PLANT_MODES, rayleigh=RAYLEIGH, reduction="modal",
          progress=None):
    """The actuator -> sensor plant as a named ``control.StateSpace``.

    Parameters
    ----------
    model : Model
        From :func:`build`.
    input, output : str or list of str, optional
        Driven electrodes (default: the model's first actuator) and outputs: sensor electrodes
        (default: the first), probe outputs (``tip_uz``, m; ``tip_vz``, m/s) or probes (``tip``:
        its six outputs).  Several of either give a MIMO plant.
    modes : int or None
        Modes (``reduction="modal"``) or Krylov vectors (``"krylov"``) kept: ``2 modes`` states.
        ``None``: the exact, unreduced state space (models of up to 3000 states).
    rayleigh : (alpha_M, beta_K) or None
        Rayleigh damping, Table 11's by default as :func:`frf`; ``None``: undamped.
    reduction : ``"modal"`` or ``"krylov"``
        Modal truncation with the truncated modes' static contribution as feedthrough (exact at
        s = 0), or moment matching at s = 0 (``SecondOrderSystem.to_statespace``).
    progress : bool, optional
        See :func:`build`.

    Returns
    -------
    control.StateSpace
        Inputs and outputs named after the electrodes and probe outputs, ``name`` the model's.
        Raw polarity (V/V): :func:`loop_plant` gives the loop's sign.

    References
    ----------
    Thesis eqs. 2.70-2.72 (the plant), 2.60 (Rayleigh damping), Table 11; Craig and Kurdila,
    *Fundamentals of Structural Dynamics* (2006), Sec. 11.4 (modal truncation, static correction).
    """
    import control

    from avc.io import limits
    from avc.progress import Stages
    if reduction not in ("modal", "krylov"):
        raise InvalidRequestError(f"reduction {reduction!r}: expected 'modal' or 'krylov'", key="reduction")
    if modes is not None and (isinstance(modes, bool) or not isinstance(modes, (int, np.integer)) or modes < 1):
        raise InvalidRequestError(f"modes must be a positive integer or None (exact), got {modes!r}",
                                  key="modes")
    if modes is not None:
        limits.check("modes", modes, "the plant's reduction", key="modes")
    with Stages(f"avc.plant {model.name}", 2, progress) as stages:
        stages.step("plant")
        piezo, inputs, outputs = _piezo(model, input, output, rayleigh)
        system = piezo.select(inputs, outputs)
        stages.step("exact state space" if modes is None else f"{reduction} reduction, {modes} modes")
        ss = system.to_statespace(n_modes=modes, reduction=reduction)
    return control.ss(ss, name=model.name)


@dataclass
class Frf:
    """Actuator -> sensor frequency response of a model (raw polarity, V/V)."""

    frd: object
    f_hz: np.ndarray
    response: np.ndarray
    input: str
    output: str
    rayleigh: tuple
    method: str
    static_gain: float

    def at(self, omega):
        """The response at ``omega`` (rad/s, inside the computed band) as a
        ``control.FrequencyResponseData``, e.g. at a reduced model's frequencies for a Bode overlay
        (:func:`avc.systems.frequency.interpolate`)."""
        from avc.systems.frequency import interpolate
        return interpolate(self.frd, omega)

    def to_dict(self) -> dict:
        k = int(np.argmax(np.abs(self.response)))
        return {"input": self.input, "output": self.output,
                "rayleigh": None if self.rayleigh is None else list(self.rayleigh),
                "method": self.method, "points": int(self.f_hz.size),
                "f_min_hz": float(self.f_hz[0]), "f_max_hz": float(self.f_hz[-1]),
                "static_gain": self.static_gain, "response_at_f_min": float(self.response[0].real),
                "peak": {"f_hz": float(self.f_hz[k]), "magnitude": float(abs(self.response[k]))}}


def _frequencies_hz(freqs_hz, f_hz):
    """``freqs_hz`` (or the deprecated ``f_hz``): numbers, a file of them, or the default grid."""
    import warnings

    from avc.io.frf import check_frequency_list, read_frequencies
    if f_hz is not None:
        if freqs_hz is not None:
            raise InvalidRequestError("give freqs_hz only (f_hz is its old name)", key="f_hz")
        warnings.warn("api.frf(f_hz=...) is deprecated: use freqs_hz=", DeprecationWarning, stacklevel=3)
        freqs_hz = f_hz
    if freqs_hz is None:
        return np.geomspace(*BAND_HZ, FRF_POINTS)
    if isinstance(freqs_hz, (str, Path)):
        return read_frequencies(freqs_hz)
    return check_frequency_list(freqs_hz, "freqs_hz")


@single
def frf(model: Model, input=None, output=None, rayleigh=RAYLEIGH, freqs_hz=None, method="fast",
        progress=None, *, f_hz=None) -> Frf:
    """FRF from an actuator voltage to a sensor voltage (or probe output, e.g. ``tip_uz``).

    Defaults: the first actuator and the first sensor, Rayleigh damping of Table 11, 2000
    log-spaced points over 45-2000 Hz, the fast modal method with residual correction.
    ``freqs_hz``: the frequencies (Hz) instead, as numbers or a file (one per line, or a CSV whose
    first column is the frequency, e.g. a measured FRF: :func:`avc.io.frf.read_frequencies`);
    finite, 0 to 1e12 Hz, strictly increasing.  ``f_hz`` is its deprecated old name.
    ``progress``: see :func:`build`.  The FRD is named after the model, its signals after the
    electrodes; :meth:`Frf.at` evaluates it at other frequencies.

    References
    ----------
    Thesis eq. 2.72 and Section 3.2.1 (Figure 53), eq. 2.60 (Rayleigh damping).
    """
    from avc.progress import Stages, resolve
    from avc.simulate.piezo import static_gain
    from avc.systems.frequency import response_data
    f = _frequencies_hz(freqs_hz, f_hz)
    for name, value in (("input", input), ("output", output)):
        if value is not None and not isinstance(value, str):
            raise InvalidRequestError(f"api.frf is one channel: name one {name} (api.plant takes several)",
                                      key=name)
    with Stages(f"avc.frf {model.name}", 3, progress) as stages:
        stages.step("plant")
        piezo, (input,), (output,) = _piezo(model, input, output, rayleigh)
        system = piezo.select([input], [output])
        if system.shape != (1, 1):
            raise InvalidRequestError(f"{output!r} names {system.shape[0]} outputs; give one (e.g. tip_uz)",
                                      key="output")
        stages.step(f"{method} response, {f.size} frequencies")
        kw = {"progress": resolve(progress)} if method == "exact" else {}
        data = response_data(system, 2 * np.pi * f, method, **kw)
        data.name = model.name
        stages.step("static gain")
        gain = static_gain(system)
    frd = data.to_control()
    return Frf(frd, f, np.asarray(frd.frdata)[0, 0], input, output,
               None if rayleigh is None else tuple(rayleigh), method, gain)


@single
def fit(frd, poles=8, zeros=None, max_iter=300, progress=None):
    """Rational fit of an FRF (vector fitting then CasADi refinement): a ``TfestResult``.

    ``result.tf`` carries the FRD's signal names; its metrics are floats for one input (see
    :class:`avc.identify.TfestResult`).  ``progress``: see :func:`build`.

    References
    ----------
    Thesis Section 2.3.2, eqs. 2.74-2.78; Section 3.4 (8 poles, eq. 3.4).
    """
    from avc.identify import tfest
    from avc.progress import Stages
    with Stages("avc.fit", 1, progress) as stages:
        stages.step(f"tfest, {poles} poles")
        return tfest(frd, poles, zeros, max_iter=max_iter)


def polarity(system) -> int:
    """Sign of the static gain of ``system`` (+1 or -1; to its first output when it has several)."""
    import control
    dc = float(np.real(np.ravel(control.dcgain(system))[0]))
    if not np.isfinite(dc) or dc == 0:
        raise InvalidRequestError(f"the plant's static gain is {dc}; the loop polarity is undefined")
    return 1 if dc > 0 else -1


def loop_plant(system):
    """``system`` times the sign of its static gain (to its first output, the loop's sensor): the plant
    of the loop ``u = -C y``; a state space keeps its signal names."""
    from avc.tuning.plants import scaled
    return scaled(system, polarity(system))


@dataclass
class LoopAnalysis:
    """All margins, sensitivity peaks and the Nyquist curve of ``L = C G``."""

    loop: object
    margins: object
    sensitivity: object
    controller: object = None

    def circles(self):
        """Robustness circles (centre -1, radius 1/M) of the sensitivity peaks (Figure 67)."""
        from avc.analysis import robustness_circles
        return robustness_circles(self.sensitivity.peaks)

    def to_dict(self) -> dict:
        return {"controller": _controller_dict(self.controller), "margins": self.margins.to_dict(),
                "sensitivity": self.sensitivity.to_dict()}


@single
def margins(system, controller=None) -> LoopAnalysis:
    """Margins and sensitivity peaks of ``G`` alone or of ``C G`` (exact delay of ``controller``).

    References
    ----------
    Thesis Section 3.5, Figures 65-67, Table 14.
    """
    from avc.analysis import LoopResponse, allmargin, sensitivity_peaks
    from avc.tuning.verify import ControlledLoop
    loop = LoopResponse(system if controller is None else ControlledLoop(system, controller))
    return LoopAnalysis(loop, allmargin(loop), sensitivity_peaks(loop), controller)


@dataclass
class ZieglerNicholsDesign:
    """The ultimate gain and period, the Table 2 row and its PD controller."""

    ultimate: object
    rule: object
    controller: object

    def to_dict(self) -> dict:
        return {"ultimate": self.ultimate.to_dict(), "rule": self.rule.to_dict(),
                "controller": _controller_dict(self.controller)}


@single
def ziegler_nichols(system, kind="PD") -> ZieglerNicholsDesign:
    """Ziegler-Nichols PD from the ultimate gain of ``system`` (Table 2, Section 3.5)."""
    from avc.tuning import PDController, ultimate_gain
    from avc.tuning.ziegler_nichols import ziegler_nichols as zn_rule
    u = ultimate_gain(system)
    rule = zn_rule(u.Ku, u.Tu, kind)
    return ZieglerNicholsDesign(u, rule, PDController(rule.Kp, rule.Kd))


def uncertainty_weight():
    """Multiplicative uncertainty beyond the fitted band: 0.08, rising as w^3 from 5000 rad/s.

    Guards the loop against the modes above the ROM's band (Section 3.6.2.2): ``|W T| < 1``.
    """
    import control
    lead = np.polymul(np.polymul([1 / 5e3, 1], [1 / 5e3, 1]), [1 / 5e3, 1])
    lag = np.polymul(np.polymul([1 / 2e5, 1], [1 / 2e5, 1]), [1 / 2e5, 1])
    return control.tf(0.08 * lead, lag)


def settling_band(system, modes=(2, 3)):
    """Band (rad/s) around modes ``modes`` of ``system`` (the 2nd and 3rd, as Figure 85): 0.8 x the
    first and 1.2 x the second; the modes are the plant's oscillatory poles, or for frequency data the
    peaks of ``|G|`` standing at least 3 dB above their surroundings. ``None`` (every mode) when the
    system has fewer modes."""
    import control
    if isinstance(system, control.FrequencyResponseData):
        from scipy.signal import find_peaks

        from avc.analysis.response import LoopResponse
        r = LoopResponse(system)
        keep = r.omega_data > 0
        w, mag = r.omega_data[keep], np.abs(r.data[keep])
        order = np.argsort(w)
        w, mag = w[order], mag[order]
        wn = w[find_peaks(20 * np.log10(np.maximum(mag, 1e-300)), prominence=3.0)[0]]
    else:
        p = control.poles(system)
        wn = np.unique(np.round(np.abs(p[p.imag > 0]), 9))
    lo, hi = modes
    if wn.size < hi:
        return None
    return 0.8 * float(wn[lo - 1]), 1.2 * float(wn[hi - 1])


@single
def tune_settling(system, **options):
    """The PD settling tuning (:func:`avc.tuning.tune_pd`) under ``Ms <= ms_max``, protected against
    unmodelled modes by a weight: the earlier design method (``avc tune`` on frequency data or with
    ``--band``, ``--wc-max-hz``, ``--v-max``; the command takes Hz, this function rad/s).

    Defaults (:data:`avc.tuning.defaults.SETTLING_TUNING`, the command's too): a tuned derivative
    filter, one 20 us sample of delay, the 8 V step, ``|W T| < 1`` with :func:`uncertainty_weight`, the
    settling of modes 2-3 maximised (the band's peak of the disturbance response for frequency data).
    Returns a ``TuneResult``.

    References
    ----------
    Thesis Sections 3.5 and 3.6.2.2; ``docs/control.md`` (``tune_pd``).
    """
    from avc.tuning import tune_pd
    from avc.tuning.defaults import SETTLING_TUNING
    opt = {**SETTLING_TUNING, **options}
    if isinstance(opt["weight"], str) and opt["weight"] == "default":
        opt["weight"] = uncertainty_weight()
    if isinstance(opt["band"], str) and opt["band"] == "modes 2-3":
        systems = system if isinstance(system, (list, tuple)) else [system]
        opt["band"] = settling_band(systems[0])
    return tune_pd(system, **opt)


@single
def tune(plants, names=None, analog=None, **options):
    """The controller design of ``avc run`` and ``avc tune`` on one plant or several: a PD (by
    default) for the damping of the target modes, with every default of
    :data:`avc.tuning.defaults.DESIGN` (Ms <= 2, the 20 us loop delay, the sampled loop, the 8 V
    step against the 12 V rails, signed gains, the loop polarity). The same function as
    :func:`design`; a ``DesignResult``.

    ``plants`` may be a :class:`DesignPlants` (the full model and the diagnosed prototypes with the
    analog loop: :func:`design_plants`, what ``avc run`` designs for) or python-control plants
    (a ROM: it knows nothing above its band, so design for the full model where there is one).

    References
    ----------
    ``docs/control.md`` (the damping design; the defaults and the sign convention).
    """
    return design(plants, names=names, analog=analog, **options)


#: The prototypes as the diagnosis sees them (fitted clamp and damping), written by
#: ``models/prototypes/make_diagnosed.py`` for ``models/thesis_plate.toml``.
PROTOTYPES = Path(__file__).resolve().parents[1] / "models" / "prototypes" / "diagnosed.toml"
#: The analog loop of Figure 73: the sensor drives U1 through R_in = 10 kOhm (Section 3.6.1); the
#: op-amp stages' noise gains as the control-gap study takes them (U1 at Kp = 2.5, adders U3, U4).
ANALOG_R_IN = 10e3
ANALOG_NOISE_GAINS = (1 + 2.5, 3.0, 3.0)
#: Table 24 (mesh 5): the thesis model's static tip displacement for 1 V on the actuator (m).
THESIS_TIP_1V = -2.62e-7
#: The thesis's PDs of eqs. 3.18 (designed) and 3.19 (experimental), printed gains (Kp, Kd in s),
#: run with the 2 kHz sensor filter of eq. 3.15.
THESIS_PDS = {"eq. 3.18 PD": (29.22, 1.25e-3), "eq. 3.19 PD": (1.0, 6.6e-4)}
THESIS_FILTER_HZ = 2000.0


@single
def full_plant(model: Model, n_modes=None, rayleigh=RAYLEIGH, input=None, output=None, electrodes="open",
               signals=()):
    """The full model's loop plant: ``n_modes`` modes (default
    :data:`avc.tuning.defaults.FULL_MODEL_MODES`) with the static correction of the truncated ones
    (exact at s = 0), from ``input`` (default the first actuator) to ``output`` (default the first
    sensor), times the sign of its static gain (:func:`loop_plant`); ``signals`` adds further
    outputs after it (probe outputs such as ``tip_uz``: signals a settling limit can name).

    References
    ----------
    Thesis eq. 2.72; ``docs/systems.md`` (modal truncation with static correction).
    """
    from avc.tuning.defaults import FULL_MODEL_MODES
    plant = _piezo_plant(model, [input] if input else None, electrodes, rayleigh)
    output = output or (plant.sensors[0] if plant.sensors else None)
    if not plant.part.inputs or output is None:
        raise InvalidRequestError("the model needs an actuator and a sensor electrode (or name them)",
                                  file=model.path)
    system = plant.select(plant.part.inputs[:1], [output, *_signals(signals, output)])
    return loop_plant(system.to_statespace(n_modes=n_modes or FULL_MODEL_MODES))


def _signals(signals, output):
    if isinstance(signals, str):
        signals = [signals]
    return [s for s in dict.fromkeys(signals) if s != output]


def prototypes(path=PROTOTYPES) -> list:
    """The diagnosed prototypes of ``path``: ``[{name, clamp_stiffness_N_m3, rayleigh_alpha, ...}]``
    and the model they were diagnosed for (``model`` key of each)."""
    import tomllib
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        from avc.errors import DataFileError
        raise DataFileError(f"cannot read the diagnosed prototypes: {exc}", file=path) from None
    model = (path.parent / data["diagnosis"]["model"]).resolve()
    return [dict(p, model=model) for p in data.get("prototype", [])]


@single
def prototype_plant(model: Model, proto: dict, n_modes=None, signals=()):
    """The loop plant of ``model`` with a diagnosed prototype's clamp and Rayleigh damping (and the
    further outputs ``signals``, as :func:`full_plant`)."""
    from avc.gap.control import FemPlant
    from avc.gap.effects import REGISTRY
    from avc.tuning.defaults import FULL_MODEL_MODES
    fem = FemPlant(model.path, n_modes or FULL_MODEL_MODES, (proto["rayleigh_alpha"], proto["rayleigh_beta"]),
                   overrides=model.overrides,
                   effects=[(REGISTRY["clamp_compliance"], {"stiffness": proto["clamp_stiffness_N_m3"]})],
                   signals=signals)
    return fem.statespace(static=True)


@single
def analog_factor(model: Model, noise_gains=ANALOG_NOISE_GAINS, r_in=ANALOG_R_IN):
    """The analog loop's factor (Section 3.6.1, the control-gap study's analog loop): one pole at
    ``GBW / noise gain`` per TL074 stage and the sensing high-pass ``s R C_p / (1 + s R C_p)`` of the
    sensor patch (its blocked capacitance from the model) loaded by ``R_in``; a ``control.StateSpace``.

    References
    ----------
    Thesis Section 3.6.1, Figure 73; ``avc.gap.control`` (op-amp poles, sensing chain).
    """
    import control

    from avc.gap.control import TL07X_GBW_HZ
    from avc.gap.frf import blocked_capacitance
    plant = _piezo_plant(model)
    if not plant.sensors:
        raise InvalidRequestError("the model needs a sensor electrode", file=model.path)
    tau = abs(blocked_capacitance(plant, plant.sensors[0])) * r_in
    poles = [2 * np.pi * TL07X_GBW_HZ / g for g in noise_gains]
    # the chain u -> high-pass -> stage poles, one state each: x0' = (u - x0) / tau, y0 = u - x0;
    # x_i' = p_i (y_{i-1} - x_i), y = x_last
    n = 1 + len(poles)
    A, B, C = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    A[0, 0], B[0, 0] = -1 / tau, 1 / tau
    for i, p in enumerate(poles, 1):
        A[i, i] = -p
        if i == 1:
            A[1, 0], B[1, 0] = -p, p
        else:
            A[i, i - 1] = p
    C[0, -1] = 1.0
    return control.ss(A, B, C, 0.0)


#: How the report names the ROM among the design plants.
ROM_SOURCE = "the fitted reduced-order model (evaluated, not designed for)"


@dataclass
class DesignPlants:
    """The plants one controller is designed for, their names, the analog loop's factor, and the ROM
    (evaluated beside them, not designed for)."""

    plants: list
    names: list
    analog: object = None
    sources: dict = field(default_factory=dict)
    rom: object = None

    def with_rom(self) -> "DesignPlants":
        """The same plants with the ROM first (for the evaluation of a controller)."""
        if self.rom is None:
            return self
        return DesignPlants([self.rom] + self.plants, ["ROM"] + self.names, self.analog, self.sources)


@single
def design_plants(model: Model, rom=None, use_prototypes="auto", analog=True, n_modes=None, rayleigh=RAYLEIGH,
                  input=None, output=None, electrodes="open", signals=()) -> DesignPlants:
    """The full model (:func:`full_plant`, with ``n_modes``, ``rayleigh``, the channel ``input`` ->
    ``output``, the ``electrodes`` and the further outputs ``signals``) and, for the model the prototypes were diagnosed for
    (``use_prototypes="auto"``; ``True`` forces them, ``False`` leaves them out), the three
    prototypes' diagnosed models (:data:`PROTOTYPES`, the default channel); the analog factor of
    :func:`analog_factor`; the ROM (when given) kept beside them for evaluation.
    """
    plants = [full_plant(model, n_modes, rayleigh, input, output, electrodes, signals)]
    names, sources = ["full model"], {}
    if rom is not None:
        sources["ROM"] = ROM_SOURCE
    sources["full model"] = f"{model.path.name}: modes + static correction, Rayleigh {tuple(rayleigh)}"
    protos = prototypes() if use_prototypes else []
    if use_prototypes == "auto":
        protos = [p for p in protos if p["model"] == model.path.resolve()]
    for p in protos:
        plants.append(prototype_plant(model, p, n_modes, signals))
        names.append(p["name"])
        sources[p["name"]] = (f"clamp {p['clamp_stiffness_N_m3']:.3g} N/m^3, Rayleigh ({p['rayleigh_alpha']:.3g}, "
                              f"{p['rayleigh_beta']:.3g}) from avc diagnose ({PROTOTYPES.name})")
    return DesignPlants(plants, names, analog_factor(model) if analog else None, sources, rom)


def design(plants, names=None, analog=None, **options):
    """Design a controller for every plant at once (:func:`avc.tuning.design.design`; defaults
    :data:`avc.tuning.defaults.DESIGN`). ``plants`` may be a :class:`DesignPlants`.

    References
    ----------
    ``docs/control.md`` (the design on the full model).
    """
    from avc.tuning.design import design as run
    if isinstance(plants, DesignPlants):
        plants, names, analog = plants.plants, plants.names, plants.analog if analog is None else analog
    return run(plants, names=names, analog=analog, **options)


def h2_design(plants, names=None, analog=None, **options):
    """The H2 (LQG) sweep on the modal model (:func:`avc.tuning.lqg.lqg_designs`) under the design's
    limits: a ``DesignResult`` (family ``"H2 (LQG)"``; ``settings["sweep"]`` holds every design of the
    sweep with its worst Ms and damping), or ``None`` when no design meets the limits."""
    import time

    from avc.threads import limited
    from avc.tuning.design import DesignProblem, DesignResult
    from avc.tuning.lqg import lqg_designs
    if isinstance(plants, DesignPlants):
        plants, names, analog = plants.plants, plants.names, plants.analog if analog is None else analog
    t0 = time.perf_counter()
    with limited():
        prob = DesignProblem(plants, names=names, analog=analog, **{**options, "controller": "pd"})
        best, table = lqg_designs(prob, f_max_hz=BAND_HZ[1])
    if best is None:
        return None
    c, checks = best
    return DesignResult(c, "H2 (LQG)", "damping", min(min(ch.target_zeta) for ch in checks), checks, [],
                        "sweep", 1, time.perf_counter() - t0, [],
                        prob._settings() | {"controller": "H2 (LQG)", "sweep": [list(t) for t in table]})


def tradeoff(plants, ms_limits, names=None, analog=None, **options):
    """Designs at each Ms limit (:func:`avc.tuning.search.tradeoff`)."""
    from avc.threads import limited
    from avc.tuning.search import tradeoff as run
    with limited():
        return run(plants, ms_limits, names=names, analog=analog, **options)


#: The Ms limits of the PD trade-off curve: ``points`` from 1.2 to 12 (geometric, to 0.01) and the
#: design's own limit.
TRADEOFF_MS = (1.2, 12.0)
TRADEOFF_MAX_POINTS = 50


def pd_tradeoff(plants, points=9, **options) -> dict:
    """The PD trade-off curve of ``avc run`` (and ``avc tune MODEL --tradeoff N``): the PD designed on the
    full model (the plant named "full model" of a :class:`DesignPlants`, else the first) at ``points``
    Ms limits (:data:`TRADEOFF_MS` and ``ms_max``), each from the previous design (one start, no scan),
    once with the Ms limit and stability only and once with every limit (the rails, the analog loop):
    ``{"all limits": TradeOff, "Ms and stability only": TradeOff}``. ``options`` are the design's."""
    from avc.tuning.defaults import DESIGN
    if isinstance(plants, DesignPlants):
        i = plants.names.index("full model") if "full model" in plants.names else 0
        full, analog = plants.plants[i], plants.analog
    else:
        full, analog = (plants[0] if isinstance(plants, (list, tuple)) else plants), None
    if not 1 <= int(points) <= TRADEOFF_MAX_POINTS:
        raise InvalidRequestError(f"a trade-off takes 1 to {TRADEOFF_MAX_POINTS} Ms limits (a design each), got "
                                  f"{points!r}", key="points")
    opts = {**options, "starts": 1, "scan": 0, "controller": "pd"}
    ms_max = opts.pop("ms_max", DESIGN["ms_max"])
    limits = sorted({float(np.round(x, 2)) for x in np.geomspace(*TRADEOFF_MS, int(points))} | {float(ms_max)})
    # the curve with the Ms limit and stability only first: where its design meets every limit, it is
    # the other curve's design too
    loose = tradeoff([full], limits, names=["full model"], **(opts | {"rails": None}))
    tight = tradeoff([full], limits, names=["full model"], analog=analog, reuse=loose, **opts)
    return {"all limits": tight, "Ms and stability only": loose}


def evaluate(plants, controller, names=None, analog=None, **options):
    """Per-mode closed-loop frequency and damping (continuous, sampled, analog), peak attenuation, Ms
    and stability of ``controller`` on every plant (:func:`avc.tuning.evaluate.evaluate`), with the
    design defaults' delay, sampling time, limits and target modes."""
    from avc.threads import limited
    from avc.tuning.defaults import DESIGN
    from avc.tuning.evaluate import evaluate as run
    if isinstance(plants, DesignPlants):
        plants, names, analog = plants.plants, plants.names, plants.analog if analog is None else analog
    opt = {k: DESIGN[k] for k in ("delay", "pade_order", "ts", "ms_max", "disturbance", "rails")}
    opt["targets"] = DESIGN["target_modes"]
    opt.update(options)
    with limited():
        return run(plants, controller, names=names, analog=analog, band_hz=BAND_HZ, **opt)


@single
def plant_gain_ratio(model: Model) -> float:
    """Table 24's static tip displacement for 1 V over this model's: the factor that maps the thesis's
    gains to the same loop gain here (``docs/simulate.md``; 0.2240 on thesis_plate)."""
    from avc.simulate import loop_system
    from avc.simulate.piezo import static_gain
    ls = loop_system(_piezo_plant(model))
    return THESIS_TIP_1V / static_gain(ls.system, ls.system.outputs.index("tip"))


def thesis_controllers(model: Model, delay=None):
    """The thesis's PDs (eqs. 3.18, 3.19) mapped by :func:`plant_gain_ratio`, in this sign convention
    (the printed law with the raw sensor acts as ``-Kp + Kd s``, ``docs/simulate.md``), with their
    2 kHz sensor filter: ``C(s) = (-r Kp + r Kd s) w_c / (s + w_c)``. Returns ``({label: controller},
    ratio)``."""
    from avc.tuning.controllers import SectionController
    from avc.tuning.defaults import DESIGN
    ratio = plant_gain_ratio(model)
    wc = 2 * np.pi * THESIS_FILTER_HZ
    out = {}
    for label, (kp, kd) in THESIS_PDS.items():
        kp, kd = ratio * kp, ratio * kd
        out[f"{label} (mapped)"] = SectionController(
            "thesis PD", (("kp", -kp), ("kd", kd), ("filter_hz", THESIS_FILTER_HZ)), kd * wc,
            ((-(kp + kd * wc) * wc, wc),), (), DESIGN["delay"] if delay is None else delay, DESIGN["pade_order"])
    return out, ratio


@dataclass
class StepResponse:
    """Response of the loop to a step disturbance on the actuator (eq. 3.9)."""

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    metrics: dict


@single
def step_response(system, controller, duration=0.1, amplitude=8.0, points=20001) -> StepResponse:
    """Closed-loop response of ``y = G (d + u)``, ``u = -C y`` to ``d`` = ``amplitude`` V
    (python-control's ``step_response``; the controller's delay as its Pade approximant).

    References
    ----------
    Thesis eq. 3.9, Figure 71; metrics of Section 3.6.2.2 (``avc.analysis.step_metrics``).
    """
    import control

    from avc.analysis import step_metrics
    from avc.tuning import closed_loop_matrices
    A, B, C, D = closed_loop_matrices(system, controller)
    t = np.linspace(0.0, duration, points)
    r = control.step_response(control.ss(A, B, C, D), T=t)
    y, u = (amplitude * np.asarray(r.outputs)[k].ravel() for k in (0, 1))
    stable = np.all(np.linalg.eigvals(A).real < 0)      # the final value: the closed loop's DC gain
    final = amplitude * float((D - C @ np.linalg.solve(A, B))[0, 0]) if stable else None
    return StepResponse(t, y, u, step_metrics(t, y, u, band=SETTLING_BAND_V, final=final))


def _controller_dict(c):
    from avc.tuning.controllers import controller_dict
    return controller_dict(c)


def describe_controller(c) -> str:
    """One line: the law and its parameters (``avc.tuning.controllers.describe``)."""
    from avc.tuning.controllers import describe
    return describe(c)


@dataclass
class Simulation:
    """The sampled PD loop around the model (``avc.simulate``): records and metrics."""

    result: object
    method: str
    controller: object
    sensor: str
    sensor_sign: int
    metrics: dict = field(default_factory=dict)

    def columns(self) -> dict:
        """``time_s, sensor_V, tip_m, actuator_V`` as arrays (the CSV of ``avc simulate``)."""
        r = self.result
        return {"time_s": r.t, "sensor_V": r.output(self.sensor), "tip_m": r.output("tip"),
                "actuator_V": r.actuator}

    def to_dict(self) -> dict:
        return {"method": self.method, "steps": int(self.result.t.size - 1), "sensor_sign": self.sensor_sign,
                "dt_s": float(self.result.t[1] - self.result.t[0]),
                "controller": None if self.controller is None else
                {"kp": self.controller.kp, "kd": self.controller.kd, "law": self.controller.law,
                 "cutoff_hz": self.controller.cutoff_hz},
                "peak_actuator_V": float(np.max(np.abs(self.result.actuator))),
                "signals": {k: {"settling_s": v["settling_s"], "settled": bool(np.isfinite(v["settling_s"])),
                                "mse": v["mse"]}
                            for k, v in self.metrics.items()}}


def discrete_controller(controller, dt=SAMPLE_S, law=LAW):
    """The sampled loop's controller for a continuous one, as ``avc run``, ``avc simulate`` and the
    design's sampled-loop constraint use it.

    ``law="tustin"`` (the default): any ``C(s)`` with sections (a ``PDController`` included), its
    realisation discretised by Tustin's rule, the command computed from the samples up to the
    previous one, +-12 V rails (:class:`avc.tuning.sampled.SampledController`). ``"backward"`` or
    ``"thesis"`` (a PD only): :class:`avc.simulate.DiscretePD` with the textbook backward difference
    or eq. 3.17 as printed, the sensor low-pass at the derivative filter's corner ``1/(2 pi tau)``
    when that lies below the Nyquist frequency (eq. 3.15).

    References
    ----------
    Thesis Section 3.6.3 (the 20 us loop); Franklin, Powell & Workman (1998), Section 6.3.
    """
    if law == "tustin":
        from avc.tuning.sampled import SampledController
        return SampledController(controller, dt)
    from avc.simulate import DiscretePD
    if not hasattr(controller, "kp") or not hasattr(controller, "kd"):
        raise InvalidRequestError(f"the {law!r} law is a PD's; this controller needs law='tustin'", key="law")
    tau = getattr(controller, "tau", None)
    corner = None if tau is None else 1.0 / (2 * np.pi * tau)
    cutoff = corner if corner is not None and corner < 0.45 / dt else None
    return DiscretePD(controller.kp, controller.kd, dt, law, cutoff_hz=cutoff)


@dataclass
class SampledPlant:
    """The model as the sampled loop sees it: actuator in; sensor (read with the polarity of
    :func:`loop_plant`) and tip displacement out."""

    plant: object
    method: str
    sensor: str
    actuator: str
    sensor_sign: int


@single
def sampled_plant(model: Model, method=SIM_METHOD, dt=SAMPLE_S, n_modes=SIM_MODES, rayleigh=RAYLEIGH,
                  polarity=POLARITY, alpha=0.0, progress=None) -> SampledPlant:
    """``method="modal"``: ZOH-exact modal reduction with static correction (the fast path);
    ``"full"``: the full order by HHT-alpha (``alpha``; 0 is Newmark), one factorisation.
    ``polarity="positive"`` reads the sensor with the sign that makes the actuator -> sensor static
    gain positive (as :func:`loop_plant`), ``"raw"`` as the model gives it.  ``progress``: see
    :func:`build`.

    References
    ----------
    Thesis Sections 2.1.3.2 and 3.6.3; ``docs/simulate.md``.
    """
    from avc.progress import Stages
    from avc.simulate import loop_system
    with Stages(f"avc.sampled_plant {model.name}", 2, progress) as stages:
        stages.step("plant")
        piezo = _piezo_plant(model, rayleigh=rayleigh)
        if not piezo.part.inputs or not piezo.sensors:
            raise InvalidRequestError("the model needs an actuator and a sensor electrode", file=model.path)
        ls = loop_system(piezo, polarity=polarity)
        stages.step(f"{n_modes} modes, ZOH" if method == "modal" else "full order, HHT factorisation")
        plant = ls.modal_plant(dt, n_modes) if method == "modal" else ls.plant(dt, alpha)
    return SampledPlant(plant, method, ls.sensor, ls.actuator, int(ls.sign))


@single
def sampled_stability(sampled: SampledPlant, controller, law=LAW) -> dict:
    """Largest closed-loop ``|z|`` of the linear sampled loop (the ZOH modal plant of
    :func:`sampled_plant`) under :func:`discrete_controller` (``law``), its frequency, and whether
    the loop is stable (``|z| < 1``); the loop as ``avc.simulate.simulate_loop`` runs it."""
    from avc.tuning.sampled import sampled_radius
    if law != "tustin":
        from avc.simulate import closed_loop_poles
        pd = discrete_controller(controller, sampled.plant.ts, law)
        z = closed_loop_poles(sampled.plant, pd, sampled.sensor, sampled.actuator)
        worst = z[np.argmax(np.abs(z))]
        return {"max_abs_z": float(abs(worst)), "stable": bool(abs(worst) < 1),
                "f_hz": float(abs(np.angle(worst)) / (2 * np.pi * pd.ts))}
    lin = sampled.plant.linear_model()
    i, j = lin.ports.sensor_index(sampled.sensor), lin.ports.input_index(sampled.actuator)
    radius, f = sampled_radius(lin.Ad, lin.Bd[:, j], lin.C[i], lin.D[i, j], controller, lin.ts)
    return {"max_abs_z": radius, "stable": bool(radius < 1), "f_hz": f}


@single
def simulate(sampled: SampledPlant, controller, n_steps=SIM_STEPS, step_volts=STEP_VOLTS, law=LAW,
             progress=None) -> Simulation:
    """Step disturbance of ``step_volts`` on the actuator, the model in the sampled PD loop
    (:func:`discrete_controller`; ``controller=None``: the open loop). An unstable sampled loop
    raises :class:`~avc.errors.UnstableError` before the run.  ``progress``: see :func:`build`.

    References
    ----------
    Thesis Section 3.6.3, Figure 92 (8 V step, 10,000 steps of 20 us).
    """
    from avc.errors import UnstableError
    from avc.progress import Stages
    from avc.simulate import simulate_loop
    from avc.simulate.post import loop_metrics
    pd = None if controller is None else discrete_controller(controller, sampled.plant.ts, law)
    if pd is not None:
        check = sampled_stability(sampled, controller, law)
        if not check["stable"]:
            raise UnstableError(f"the sampled loop is unstable at Ts = {pd.ts:g} s ({describe_controller(controller)}): "
                                f"closed-loop pole |z| = {check['max_abs_z']:.6f} near {check['f_hz']:.0f} Hz")
    with Stages("avc.simulate", 1, progress) as stages:
        stages.step(f"{n_steps} steps, {sampled.method} plant")
        r = simulate_loop(sampled.plant, pd, n_steps, step_volts, sensor=sampled.sensor,
                          actuator=sampled.actuator, check=False)
    metrics = loop_metrics(r, signals=(sampled.sensor, "tip")) if n_steps * sampled.plant.ts >= 0.05 else {}
    return Simulation(r, sampled.method, pd, sampled.sensor, sampled.sensor_sign, metrics)


def compare_simulations(reference: Simulation, test: Simulation) -> dict:
    """NRMSE (range-normalised) of ``test`` against ``reference`` over their common samples."""
    from avc.circuits.compare import nrmse
    a, b = reference.columns(), test.columns()
    n = min(a["time_s"].size, b["time_s"].size)
    return {k: nrmse(a[k][:n], b[k][:n]) for k in ("sensor_V", "tip_m")}


@dataclass
class Netlists:
    """The op-amp PD (Figure 73) and the RLC equivalent of the ROM (Section 3.4.2)."""

    pd: object
    rlc: object
    pd_values: object
    rlc_design: object
    controller: object
    plant: object

    def decks(self) -> dict:
        """``{"pd.cir": text, "rlc.cir": text}`` (no analyses)."""
        from avc.circuits.spice import write_spice
        return {"pd.cir": write_spice(self.pd), "rlc.cir": write_spice(self.rlc)}


def netlists(plant_tf, controller, opamp="tl07x") -> Netlists:
    """PD and RLC netlists realising ``+C(s)`` (without the loop delay) and ``+G(s)``.

    References
    ----------
    Thesis Sections 2.3.5, 3.4.2 (eqs. 3.5, 3.6) and 3.6.1 (Figure 73); ``docs/circuits.md``.
    """
    from avc.circuits.opamp import IdealOpAmp, tl07x
    from avc.circuits.pd import pd_netlist, pd_values_for
    from avc.circuits.rlc import rlc_design, rlc_netlist
    from avc.tuning import PDController
    amp = tl07x() if opamp == "tl07x" else IdealOpAmp()
    analog = PDController(controller.kp, controller.kd, controller.tau)
    values = pd_values_for(analog)
    design = rlc_design(plant_tf)
    return Netlists(pd_netlist(values, amp), rlc_netlist(design, amp, source="ROM"), values,
                    design, analog, plant_tf)


@dataclass
class ControllerCircuit:
    """A designed controller as op-amp sections (:mod:`avc.circuits.realise`): the realisation with
    ideal parts, its deck, its standard parts (E24 resistors, E12 capacitors) and the controller."""

    name: str
    realisation: object
    netlist: object
    standard: object
    controller: object

    def to_dict(self) -> dict:
        return {"name": self.name, "implements": self.realisation.implements,
                "opamps": self.netlist.opamp_count(), "out_of_range": [list(map(str, p)) for p in
                                                                    self.realisation.out_of_range()],
                "standard": self.standard.to_dict()}


def controller_circuit(name, controller, opamp="tl07x", series="E24") -> ControllerCircuit:
    """The op-amp realisation of ``controller`` (without its loop delay) realising ``+C(s)``: a PPF by
    one Tow-Thomas low-pass per filter, a D controller by a differentiator with its filter, an IRC by
    a lossy integrator, any other (a PD, an H2 controller) by partial fractions
    (:func:`avc.circuits.realise.realise`); the biquads compensated for the op-amp's bandwidth.

    References
    ----------
    Thesis Section 2.3.5 (op-amp stages); ``docs/circuits.md`` (the realisation, E-series parts).
    """
    from avc.circuits.opamp import IdealOpAmp, tl07x
    from avc.circuits.realise import irc, ppf, realise, velocity_feedback
    from avc.circuits.standard import standard_parts
    amp = tl07x() if opamp == "tl07x" else IdealOpAmp()
    gbw = getattr(amp, "gbw_hz", None)
    family = getattr(controller, "family", None)
    params = dict(getattr(controller, "params", ()) or ())
    if family == "PPF":                      # C = -sum g w^2 / (s^2 + 2 zeta w s + w^2)
        k = len(params) // 3
        r = ppf([(-params[f"g{i}"], params[f"w{i}"], params[f"zeta{i}"]) for i in range(1, k + 1)],
                name=name, gbw_hz=gbw)
    elif family == "IRC":                    # C = -Gamma / (s + Gamma d)
        r = irc(-params["gamma"], params["gamma"] * params["d"], name=name)
    elif getattr(controller, "kp", None) == 0 and controller.tau is not None:
        r = velocity_feedback(controller.kd, controller.tau, name=name)
    else:
        r = realise(controller, name=name, gbw_hz=gbw)
    return ControllerCircuit(name, r, r.netlist(amp), standard_parts(r, series), controller)


def spice_check(nets: Netlists, f_hz=BAND_HZ, t_end=0.05, t_step=5e-6) -> dict:
    """Run both decks in ngspice and compare with python-control.

    PD: AC response against ``C(j w)`` (peak relative error). RLC: AC against ``G(j w)`` and the
    unit-step response against ``control.step_response`` (NRMSE, as Figure 64).

    References
    ----------
    Thesis Figure 64; ``avc.circuits.compare``.
    """
    from avc.circuits.compare import nrmse, peak_relative_error, tf_response, tf_step
    from avc.circuits.ngspice import AC, Tran
    from avc.circuits.ngspice import simulate as spice
    ac = AC(f_hz[0], f_hz[1], 100)
    f, v = spice(nets.pd, [ac]).ac("out")
    pd_err = peak_relative_error(tf_response(nets.pd_values.transfer_function(), f), v)
    run = spice(nets.rlc, [Tran(t_step, t_end), ac])
    f2, v2 = run.ac("out")
    t, y = run.tran("out", t_step)
    return {"pd": {"ac_peak_relative_error": pd_err, "points": int(f.size)},
            "rlc": {"ac_peak_relative_error": peak_relative_error(tf_response(nets.plant, f2), v2),
                    "step_nrmse": nrmse(tf_step(nets.plant, t), y), "points": int(f2.size),
                    "t_end_s": t_end},
            "curves": {"pd": (f, v), "rlc_ac": (f2, v2), "rlc_step": (t, y)}}


def spice_check_controller(circuit: ControllerCircuit, f_hz=BAND_HZ) -> dict:
    """The deck of a :class:`ControllerCircuit` in ngspice (its op-amp model): the AC response
    against python-control's ``C(j w)`` of the controller without its delay (peak relative error),
    and the realisation's own model of the circuit (ideal op-amps) against the same."""
    import control

    from avc.circuits.compare import peak_relative_error
    from avc.circuits.ngspice import AC
    from avc.circuits.ngspice import simulate as spice
    f, v = spice(circuit.netlist, [AC(f_hz[0], f_hz[1], 100)]).ac("out")
    exact = control.frequency_response(circuit.controller.tf, 2 * np.pi * f).complex.ravel()
    return {"ac_peak_relative_error": peak_relative_error(exact, v),
            "ideal_peak_relative_error": peak_relative_error(exact, circuit.realisation.frequency_response(f)),
            "points": int(f.size), "curve": (f, v)}


def run(model=None, out="report", overrides=(), quick=False, progress=True, replace_failed=False):
    """The main job (``avc run``): every step above, a report folder written atomically.

    A failed run does not replace a good report in ``out`` (it goes to ``OUT-failed``) unless
    ``replace_failed``, as ``avc run --replace-failed``. Returns the :class:`avc.pipeline.RunResult`
    (steps with status, timings and results).
    """
    from avc.pipeline import run_pipeline
    return run_pipeline(model, Path(out), list(overrides), quick=quick, progress=progress,
                        replace_failed=replace_failed)
