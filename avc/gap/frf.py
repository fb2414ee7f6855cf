"""FRF-level candidates: the model's FRF, measurement-chain effects, and the FRF residual.

:class:`FrfPredictor` gives the model's actuator -> sensor voltage FRF (or the
base -> tip transmissibility) with candidate effects applied.  Structural effects
re-assemble the FEM (:func:`avc.gap.effects.build`) and re-solve the
lowest modes of the undamped :class:`~avc.systems.plant.PiezoPlant`; the FRF is
then the modal sum with the static and first mass residual terms of the
truncated modes (:mod:`avc.systems.modal` with D = 0)

    H(w) = sum_i c_i b_i / (w_i^2 - w^2 + 2 j zeta_i w_i w) + (c Q_0 + w^2 c Q_1) / (1 + j w beta),

with zeta_i from Rayleigh damping on the condensed stiffness,
``2 zeta_i w_i = alpha + beta w_i^2`` (thesis eq. 2.61), so a damping candidate
costs no new solve (the truncated modes respond quasi-statically to
``(1 + s beta) K``, hence the factor on the residual terms).  Measurement-chain effects (kind ``"chain"``) multiply the
FRF by a factor ``effect.apply(s, values, context)``:

``actuator_gain``       g (amplifier gain, electrode area, calibration);
``chain_delay``         exp(-s tau) (acquisition and amplifier latency);
``actuator_bandwidth``  1 / (1 + s / (2 pi f_c)) (first-order amplifier pole);
``sensing_chain``       s R C_p / (1 + s R C_p): the sensor patch, a charge source of blocked
                        capacitance C_p (from the model), read by an input resistance R;
``dielectric_loss``     1 / (1 - j tan_delta): the lossy permittivity eps (1 - j tan_delta)
                        (thesis eq. 3.2) in the sensor's capacitance, open-circuit limit.

The dielectric loss is applied to the sensing side only: a voltage-driven
actuator's field is V/t whatever its permittivity, and the mechanical damping
the sensor's loss adds, about k_eff^2 tan_delta / 2 per mode, is below
1e-4 for k_eff^2 ~ 0.01 and tan_delta <= 0.02, under the measured damping
ratios (5e-3 to 1.5e-2, Tables 9-10).  The sensing-chain factor uses the lossless
C_p (the cross term is of order tan_delta / (w R C_p)).

:class:`FrfMeasured` makes an FRF usable by :func:`avc.gap.attribution.rank`
and ``forward_selection``: its residuals are the complex log ratio
``ln(H_model / H_meas)`` (real part: log magnitude in nepers, imaginary part:
phase in radians) over the selected frequency points, normalised by
``sigma_mag`` and ``sigma_phase``; its gap measure is the log-spectral
distance ``sqrt(mean |ln(H_model / H_meas)|^2)``.

Adding a chain candidate takes a few lines (see docs/gap.md)::

    def hum_notch(s, v, ctx):
        w0 = 2 * np.pi * v["f0"]
        return (s**2 + w0**2) / (s**2 + s * w0 / 5 + w0**2)

    register(Effect("notch", (Param("f0", 40.0, 70.0, 50.0, unit="Hz"),), hum_notch, kind="chain"))

References
----------
Thesis eqs. 2.61 (Rayleigh), 2.72 (plant FRF), 3.2 (tan delta), 3.3 (the empirical
correction these effects replace), Section 3.3.3; Craig and Kurdila (2006), Sec. 11.4
(residual flexibility); IEEE Std 176-1987 (blocked capacitance eps^S A / t).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as spl

from avc.errors import InvalidRequestError
from avc.gap.effects import Effect, Param, build, register
from avc.gap.predict import read_raw
from avc.systems.plant import PiezoPlant


@dataclass
class FrfTable:
    """A predicted FRF and the modal data behind it (model poles in Hz, damping ratios)."""

    freq_hz: np.ndarray
    H: np.ndarray
    f_hz: np.ndarray
    zeta: np.ndarray


def blocked_capacitance(plant: PiezoPlant, sensor: str) -> float:
    """Capacitance (F) of a sensor electrode with the displacements held at zero.

    The Schur complement of the free-potential block K_pp on the sensor's DOF
    (the other free potentials condensed); its magnitude is eps^S A / t for a
    uniform patch.
    """
    part = plant.part
    Kpp = part.K[part.p][:, part.p].tocsc()
    j = part.outputs[sensor]
    others = np.array([i for i in range(len(part.p)) if i != j], dtype=int)
    value = Kpp[j, j]
    if others.size:
        k = Kpp[[j]][:, others].toarray().ravel()
        value -= float(k @ spl.spsolve(Kpp[others][:, others].tocsc(), k))
    return abs(float(value))


class FrfPredictor:
    """The :class:`~avc.gap.predict.Predictor` interface for an FRF at ``freq_hz``.

    Parameters
    ----------
    model : path of a model file; ``overrides`` as for ``--set``.
    freq_hz : frequencies of the FRF (Hz).
    kind : ``"voltage"`` (``input`` electrode -> ``output`` sensor, V/V) or ``"displacement"`` /
        ``"velocity"`` (``input = base_<axis>`` -> ``output = <probe>_u<axis>``: the absolute
        transmissibility 1 - w^2 H_rel, the same for displacements and velocities).
    damping : nominal Rayleigh (alpha, beta) (Table 11's implementation values by default).
    base_effects : effects always applied first (e.g. a correction found on the modal table).
    """

    def __init__(self, model, freq_hz, overrides=(), kind="voltage", input="actuator", output="sensor",
                 n_modes=16, damping=(4.5, 2.25e-6), base_effects=()):
        self.path = Path(model)
        self.raw = read_raw(self.path, overrides)
        self.freq_hz = np.asarray(freq_hz, float)
        self.kind, self.input, self.output = kind, input, output
        self.n_modes, self.damping = n_modes, damping
        self.base_effects = list(base_effects)
        self._cache: dict = {}
        self.evaluations = 0

    def _modal(self, structural):
        key = tuple((e.name, tuple(sorted(v.items()))) for e, v in structural)
        if key not in self._cache:
            structure = build(self.raw, structural, self.path)
            if self.kind == "voltage":
                plant = PiezoPlant(structure, inputs=[self.input])
                sys_ = plant.select([self.input], [self.output])
                context = {"C_p": blocked_capacitance(plant, self.output)}
            else:
                axis = self.input[-1]
                plant = PiezoPlant(structure, inputs=[], base=axis)
                sys_ = plant.select([f"base_a{axis}"], [self.output])
                context = {}
            mm = sys_.modal(self.n_modes)
            context.update(omega=mm.omega, r=(mm.out["Phi_d"][0] * mm.B_m[:, 0]),
                           static=mm.out["Q0_d"][0, 0] + mm.F[0, 0], mass=mm.out["Q1_d"][0, 0])
            self._cache[key] = context
            self.evaluations += 1
        return self._cache[key]

    def predict(self, effects=()) -> FrfTable:
        names = {e.name for e, _ in effects}
        effects = [(e, e.complete(v)) for e, v in [(e, v) for e, v in self.base_effects if e.name not in names]
                   + list(effects)]
        for e, v in effects:
            e.check(v)
        ctx = self._modal([(e, v) for e, v in effects if e.kind == "structure"])
        alpha, beta = self.damping
        for e, v in effects:
            if e.kind == "damping":
                alpha, beta = v["alpha"], v["beta"]
        wi = ctx["omega"]
        zeta = (alpha / wi + beta * wi) / 2
        w = 2 * np.pi * self.freq_hz
        H = (ctx["static"] + w ** 2 * ctx["mass"]) / (1 + 1j * w * beta) + \
            np.sum(ctx["r"] / (wi ** 2 - w[:, None] ** 2 + 2j * zeta * wi * w[:, None]), axis=1)
        if self.kind != "voltage":
            H = 1.0 - w ** 2 * H
        s = 1j * w
        for e, v in effects:
            if e.kind == "chain":
                H = H * e.apply(s, v, ctx)
        return FrfTable(self.freq_hz, H, wi / (2 * np.pi), zeta)


@dataclass
class FrfMeasured:
    """A measured FRF as data for :func:`avc.gap.attribution.rank` (see the module docstring).

    ``polarity`` (+1 or -1) is the sign convention of the measurement relative to the model
    (electrode wiring); :func:`polarity` finds it.
    """

    freq_hz: np.ndarray
    H: np.ndarray
    sigma_mag: float = 0.05
    sigma_phase: float = 0.05
    polarity: int = 1
    kinds: tuple = ("structure", "damping", "chain")
    zeta: None = None

    @property
    def f_hz(self):
        return self.freq_hz

    def log_ratio(self, pred, idx) -> np.ndarray:
        return np.log(self.polarity * pred.H[idx] / self.H[idx])

    def residuals(self, pred, idx) -> np.ndarray:
        d = self.log_ratio(pred, idx)
        return np.concatenate([d.real / self.sigma_mag, d.imag / self.sigma_phase])

    def n_residuals(self, idx) -> int:
        return 2 * len(idx)

    def gap(self, pred, idx) -> float:
        """Log-spectral distance over ``idx`` (nepers/radians; x 8.69 for dB)."""
        return log_spectral_distance(self.polarity * pred.H[idx], self.H[idx])


def log_spectral_distance(H_model, H_meas) -> float:
    """``sqrt(mean |ln(H_model / H_meas)|^2)``: log magnitude (Np) and phase (rad) together."""
    return float(np.sqrt(np.mean(np.abs(np.log(np.asarray(H_model) / np.asarray(H_meas))) ** 2)))


def polarity(H_model, H_meas) -> int:
    """+1 or -1: the sign that brings the model's FRF closest to the measured one."""
    return 1 if log_spectral_distance(H_model, H_meas) <= log_spectral_distance(-H_model, H_meas) else -1


def band_indices(freq_hz, f_modes, holdout):
    """Fit and held-out frequency points: held-out modes (1-based) own the points nearer to them
    (in log frequency) than to any fitted mode."""
    freq_hz = np.asarray(freq_hz)
    f_modes = np.asarray(f_modes, float)
    hold = {int(m) for m in holdout}
    if not hold:
        return np.arange(freq_hz.size), np.zeros(0, int)
    if not hold <= set(range(1, f_modes.size + 1)):
        raise InvalidRequestError(f"held-out modes {sorted(hold)}: expected numbers 1 to {f_modes.size}",
                                  key="holdout")
    nearest = np.argmin(np.abs(np.log(freq_hz[:, None] / f_modes[None])), axis=1) + 1
    held = np.isin(nearest, sorted(hold))
    return np.flatnonzero(~held), np.flatnonzero(held)


# -- the measurement-chain candidates ---------------------------------------------------------------
def _gain(s, v, ctx):
    return v["gain"] * np.ones_like(s)


def _delay(s, v, ctx):
    return np.exp(-s * v["delay"])


def _bandwidth(s, v, ctx):
    return 1.0 / (1.0 + s / (2 * np.pi * v["f_c"]))


def _sensing(s, v, ctx):
    if "C_p" not in ctx:
        raise InvalidRequestError("the sensing chain needs a sensor electrode (a voltage FRF)", key="sensing_chain")
    src = s * v["R"] * ctx["C_p"]
    return src / (1.0 + src)


def _dielectric(s, v, ctx):
    return np.full_like(s, 1.0 / (1.0 - 1j * v["tan_delta"]))


register(Effect("actuator_gain", (Param("gain", 0.2, 5.0, 1.0, log=True),), _gain,
                "actuator-chain gain (amplifier, calibration, effective electrode area)", kind="chain"))
register(Effect("chain_delay", (Param("delay", 1e-7, 5e-4, 1e-7, log=True, unit="s"),), _delay,
                "pure delay of the actuation and acquisition chain", kind="chain"))
register(Effect("actuator_bandwidth", (Param("f_c", 200.0, 1e6, 1e6, log=True, unit="Hz"),), _bandwidth,
                "first-order pole of the actuator amplifier", kind="chain"))
register(Effect("sensing_chain", (Param("R", 1e3, 1e9, 1e9, log=True, unit="Ohm"),), _sensing,
                "sensor capacitance C_p read by the input resistance R: high-pass s R C_p / (1 + s R C_p)",
                kind="chain", meta={"sensor": True}))
register(Effect("dielectric_loss", (Param("tan_delta", 1e-4, 0.1, 1e-4, log=True),), _dielectric,
                "dielectric loss of the sensor patch, eps (1 - j tan delta) (eq. 3.2)", kind="chain",
                meta={"sensor": True}))


# -- FRF features as data: resonances, antiresonances and half-power damping -------------------------
@dataclass
class FeatureTable:
    """Features of a predicted FRF (the :class:`~avc.gap.predict.ModalTable` interface on its peaks)."""

    f_hz: np.ndarray       # resonances
    fa_hz: np.ndarray      # antiresonance above each (NaN where none)
    zeta: np.ndarray       # Rayleigh damping ratio of the mode behind each peak
    labels: list


class FrfFeaturePredictor:
    """The peaks and zeros of a :class:`FrfPredictor`'s FRF: ``n_peaks`` resonances and antiresonances,
    picked as on the measurement (:func:`avc.gap.localise.frf_features`), so that structural candidates
    are fitted to the zeros (the coupling, k_eff^2 = (f_a^2 - f_r^2) / f_a^2) as well as the poles."""

    def __init__(self, frf_predictor: FrfPredictor, n_peaks: int):
        self.base = frf_predictor
        self.n = n_peaks
        self.labels = [f"peak {i + 1}" for i in range(n_peaks)]
        self.damping = frf_predictor.damping

    @property
    def evaluations(self):
        return self.base.evaluations

    def predict(self, effects=()) -> FeatureTable:
        from avc.gap.localise import frf_features
        from avc.gap.predict import MissingModeError
        t = self.base.predict(effects)
        ft = frf_features(t.freq_hz, t.H)
        if ft.f_r.size < self.n:
            raise MissingModeError(f"the model's FRF shows {ft.f_r.size} resonances, the measured {self.n}")
        fr = ft.f_r[:self.n]
        # the damping ratio of the modal pole nearest each peak (Rayleigh, as the FRF itself)
        near = np.argmin(np.abs(np.log(t.f_hz[None, :] / fr[:, None])), axis=1)
        return FeatureTable(fr, ft.f_a[:self.n], t.zeta[near], self.labels)


@dataclass
class FeatureMeasured:
    """Measured FRF features as data for :func:`avc.gap.attribution.rank`: each row a peak with its
    resonance, antiresonance (when found) and half-power damping ratio (when resolved); relative
    uncertainties ``sigma_f`` (both frequencies, the model's form error added per peak) and ``sigma_zeta``."""

    f_hz: np.ndarray
    fa_hz: np.ndarray
    zeta: np.ndarray | None
    sigma_f: float = 0.005
    sigma_zeta: float = 0.15
    sigma_model: np.ndarray | None = None
    labels: list | None = None
    electrodes: str = "as_wired"

    def sigma(self) -> np.ndarray:
        s = np.full(self.f_hz.shape, float(self.sigma_f))
        return s if self.sigma_model is None else np.hypot(s, self.sigma_model)

    def n_residuals(self, idx) -> int:
        idx = np.asarray(idx, int)
        return len(idx) * (2 if self.zeta is not None else 1) + int(np.isfinite(self.fa_hz[idx]).sum())

    def residuals(self, pred, idx) -> np.ndarray:
        idx = np.asarray(idx, int)
        s = self.sigma()[idx]
        r = [(pred.f_hz[idx] - self.f_hz[idx]) / (s * self.f_hz[idx])]
        both = idx[np.isfinite(self.fa_hz[idx])]
        fa = np.where(np.isfinite(pred.fa_hz[both]), pred.fa_hz[both], 2 * self.fa_hz[both])   # a lost zero: far off
        r.append((fa - self.fa_hz[both]) / (self.sigma()[both] * self.fa_hz[both]))
        if self.zeta is not None:
            r.append((pred.zeta[idx] - self.zeta[idx]) / (self.sigma_zeta * self.zeta[idx]))
        return np.concatenate(r)
