"""Where the model departs: paired modes, FRF features, band residuals and a classification.

Modes are paired by frequency (and by MAC where both sides give shapes) with
an optimal assignment (:func:`pair_modes`); :func:`shape_pairs` reports each
pair's MAC and flags those below :data:`MIN_MAC`.  From an FRF, :func:`frf_features`
picks the resonances (local maxima of |H|) and the antiresonances (the minimum
of |H| between two resonances, or after the last one), refines each by a
parabola through log|H| against log f, and estimates per mode

* the damping ratio from the half-power width, zeta = (f_2 - f_1) / (2 f_r) (thesis eq. 2.64),
* the residue r = 2 zeta |H(f_r)| (the coefficient of w_n^2 / (s^2 + 2 zeta w_n s + w_n^2),
  thesis Table 13),
* the effective coupling k_eff^2 = (f_a^2 - f_r^2) / f_a^2 with f_a the antiresonance above f_r
  (IEEE Std 176; thesis Section 3.3.3 on resonance-antiresonance spacing).

Peak/valley picking is used (rather than a rational fit) because it needs no
model order and is exact for well-separated, lightly damped modes; its
frequency resolution is that of the grid refined by the parabola.

:func:`band_residuals` gives, in each band around a measured resonance (band
edges at the geometric midpoints), the mean and RMS log-magnitude (dB) and
phase (deg) residuals.  :func:`classify` scores three signatures:

``pole``   global pole shifts (stiffness, mass, boundary): mean |f_r error| / ``tol_f``;
``zero``   zero and coupling shifts (patch, bond, electrode): mean |k_eff^2 error| / k_eff^2
           / ``tol_k``, together with antiresonance shifts beyond the resonance shifts;
``chain``  pole-free gain or phase trends (measurement chain): the RMS of a straight line in
           log f fitted to ln(H_meas / H_model) away from every resonance and antiresonance,
           divided by ``tol_chain``.

A score above 1 means the signature is present; the primary class is the
present one of highest score.  The tolerances (1 % in frequency, 10 % in
k_eff^2, 0.05 Np = 0.43 dB or 0.05 rad = 2.9 deg for the trend) are those
the blind tests in ``tests/test_gap_localise.py`` separate at.  A pole shift
also moves levels between the peaks, but as bumps rather than a line in log f,
so its chain score stays below its pole score.  Scaling both patches'
coupling multiplies the actuator -> sensor FRF by about the square of the
scale and leaves its zeros in place (the zeros of a collocated pair belong to
the structure): it shows as a chain-like gain, with a pole shift of about
0.5 % for +-40 %.

References
----------
Thesis Sections 3.2.2 (measured FRFs), 3.3 (model adjustment), eq. 2.64 (half power);
Allemang (2003), The modal assurance criterion; Wahl and Schmidt (1999) and Hanson et al.
(2007) on resonance-antiresonance spacing (cited in thesis Section 3.3.3).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

CLASSES = ("pole", "zero", "chain")
#: Pairs with a MAC below this are flagged: a usual lower limit for consistent mode pairs (Allemang 2003
#: reports 0.8-0.9 as the values commonly required).
MIN_MAC = 0.8
LABELS = {"pole": "global pole shift (stiffness, mass, boundary)",
          "zero": "zero and coupling shift (patch, bond, electrode)",
          "chain": "pole-free gain or phase trend (measurement chain)",
          "none": "no departure above the tolerances"}


def mac(a, b) -> np.ndarray:
    """Modal assurance criterion matrix between the columns of ``a`` and ``b``."""
    a, b = np.asarray(a), np.asarray(b)
    num = np.abs(a.conj().T @ b) ** 2
    return num / np.outer(np.sum(np.abs(a) ** 2, 0), np.sum(np.abs(b) ** 2, 0))


def pair_modes(f_model, f_meas, shapes_model=None, shapes_meas=None, max_ratio: float = 2.0):
    """Pairs (i_model, j_meas) minimising sum |ln(f_i / f_j)| (+ (1 - MAC) with shapes).

    Pairs further apart than a factor ``max_ratio`` in frequency are dropped.
    """
    fm, fx = np.asarray(f_model, float), np.asarray(f_meas, float)
    cost = np.abs(np.log(fm[:, None] / fx[None]))
    if shapes_model is not None and shapes_meas is not None:
        cost = cost + (1.0 - mac(shapes_model, shapes_meas))
    rows, cols = linear_sum_assignment(cost)
    keep = np.abs(np.log(fm[rows] / fx[cols])) <= np.log(max_ratio)
    return [(int(i), int(j)) for i, j in zip(rows[keep], cols[keep])]


def shape_pairs(f_model, labels, shapes_model, f_meas, shapes_meas, min_mac: float = MIN_MAC) -> dict:
    """Measured modes paired with model modes by frequency and MAC (:func:`pair_modes`).

    Each pair gives its MAC, the model mode that frequency alone would pair
    (``by_frequency``) and ``low_mac`` when its MAC is below ``min_mac``;
    ``unpaired`` lists the measured modes (1-based) left without a partner.
    """
    fm, fx = np.asarray(f_model, float), np.asarray(f_meas, float)
    M = mac(shapes_model, shapes_meas)
    by_f = {j: i for i, j in pair_modes(fm, fx)}
    pairs = [{"mode": j + 1, "f_meas": fx[j], "model_mode": labels[i], "f_model": fm[i], "df": fm[i] / fx[j] - 1,
              "mac": M[i, j], "low_mac": bool(M[i, j] < min_mac),
              "by_frequency": labels[by_f[j]] if j in by_f else None}
             for i, j in sorted(pair_modes(fm, fx, shapes_model, shapes_meas), key=lambda p: p[1])]
    paired = {p["mode"] for p in pairs}
    return {"min_mac": min_mac, "pairs": pairs, "unpaired": [j + 1 for j in range(fx.size) if j + 1 not in paired]}


@dataclass
class ModeError:
    """Errors of one paired mode (model - measured, relative)."""

    label: str
    f_meas: float
    f_model: float
    df: float
    zeta_meas: float | None = None
    zeta_model: float | None = None
    dzeta: float | None = None
    residue_meas: float | None = None
    residue_model: float | None = None
    dresidue: float | None = None
    fa_meas: float | None = None
    fa_model: float | None = None
    k2_meas: float | None = None
    k2_model: float | None = None


# -- FRF features ---------------------------------------------------------------------------------
@dataclass
class FrfFeatures:
    f_r: np.ndarray          # resonances (Hz)
    f_a: np.ndarray          # antiresonance above each resonance (Hz, NaN if none in the band)
    zeta: np.ndarray         # half-power damping ratios (NaN where a half-power point is missing)
    residue: np.ndarray      # 2 zeta |H(f_r)|
    k2: np.ndarray           # (f_a^2 - f_r^2) / f_a^2


def _vertex(x, y, k):
    """Abscissa and ordinate of the parabola through points k-1, k, k+1."""
    if k <= 0 or k >= len(x) - 1:
        return x[k], y[k]
    x0, x1, x2 = x[k - 1:k + 2]
    y0, y1, y2 = y[k - 1:k + 2]
    den = (x0 - x1) * (x0 - x2) * (x1 - x2)
    a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / den
    b = (x2 ** 2 * (y0 - y1) + x1 ** 2 * (y2 - y0) + x0 ** 2 * (y1 - y2)) / den
    if a == 0:
        return x1, y1
    xv = min(max(-b / (2 * a), x0), x2)
    return xv, y1 + (a * xv ** 2 + b * xv) - (a * x1 ** 2 + b * x1)


def _half_power(f, mag, k, peak):
    """Half-power frequencies on either side of peak index k (linear interpolation), or NaN."""
    level = peak / np.sqrt(2)
    left = np.flatnonzero(mag[:k] < level)
    right = np.flatnonzero(mag[k:] < level)
    if not left.size or not right.size:
        return np.nan, np.nan
    i, j = left[-1], k + right[0]
    f1 = np.interp(level, [mag[i], mag[i + 1]], [f[i], f[i + 1]])
    f2 = np.interp(level, [mag[j], mag[j - 1]], [f[j], f[j - 1]])
    return f1, f2


def frf_features(freq_hz, H, prominence_db: float = 3.0) -> FrfFeatures:
    """Resonances, antiresonances, half-power damping, residues and k_eff^2 from an FRF."""
    from scipy.signal import find_peaks
    f = np.asarray(freq_hz, float)
    mag = np.abs(np.asarray(H))
    x, y = np.log(f), 20 * np.log10(mag)
    peaks, _ = find_peaks(y, prominence=prominence_db)
    f_r, f_a, zeta, res = [], [], [], []
    for n, k in enumerate(peaks):
        xr, yr = _vertex(x, y, k)
        f_r.append(np.exp(xr))
        stop = peaks[n + 1] if n + 1 < len(peaks) else len(f)
        if stop - k > 2:
            m = k + int(np.argmin(y[k:stop]))
            f_a.append(np.exp(_vertex(x, y, m)[0]) if m < stop - 1 or n + 1 < len(peaks) else np.nan)
        else:
            f_a.append(np.nan)
        f1, f2 = _half_power(f, mag, k, 10 ** (yr / 20))
        zeta.append((f2 - f1) / (2 * np.exp(xr)))
        res.append(2 * zeta[-1] * 10 ** (yr / 20))
    f_r, f_a = np.array(f_r), np.array(f_a)
    return FrfFeatures(f_r, f_a, np.array(zeta), np.array(res), (f_a ** 2 - f_r ** 2) / f_a ** 2)


def frf_errors(model: FrfFeatures, meas: FrfFeatures) -> list[ModeError]:
    """Per-mode errors of the FRF features (resonances paired by frequency)."""
    out = []
    for i, j in pair_modes(model.f_r, meas.f_r, max_ratio=1.5):
        e = ModeError(f"peak {j + 1}", float(meas.f_r[j]), float(model.f_r[i]), float(model.f_r[i] / meas.f_r[j] - 1),
                      float(meas.zeta[j]), float(model.zeta[i]), float(model.zeta[i] / meas.zeta[j] - 1),
                      float(meas.residue[j]), float(model.residue[i]), float(model.residue[i] / meas.residue[j] - 1),
                      float(meas.f_a[j]), float(model.f_a[i]), float(meas.k2[j]), float(model.k2[i]))
        out.append(e)
    return sorted(out, key=lambda e: e.f_meas)


# -- band residuals and classification ---------------------------------------------------------------
def band_residuals(freq_hz, H_model, H_meas, f_modes) -> list[dict]:
    """Mean and RMS log-magnitude (dB) and phase (deg) residuals, model - measured, per band."""
    f = np.asarray(freq_hz, float)
    d = np.log(np.asarray(H_model) / np.asarray(H_meas))
    fm = np.sort(np.asarray(f_modes, float))
    edges = np.concatenate([[f[0]], np.sqrt(fm[:-1] * fm[1:]), [f[-1] * (1 + 1e-12)]])
    out = []
    for lo, hi, fc in zip(edges[:-1], edges[1:], fm):
        sel = (f >= lo) & (f < hi)
        if not sel.any():
            continue
        mag, ph = 20 / np.log(10) * d.real[sel], np.degrees(d.imag[sel])
        out.append({"band_hz": [float(lo), float(hi)], "mode_hz": float(fc), "mag_db_mean": float(mag.mean()),
                    "mag_db_rms": float(np.sqrt(np.mean(mag ** 2))), "phase_deg_mean": float(ph.mean()),
                    "phase_deg_rms": float(np.sqrt(np.mean(ph ** 2)))})
    return out


def chain_trend(freq_hz, H_model, H_meas, features, width: float = 0.08) -> dict:
    """Straight line in log f fitted to ln(H_meas / H_model) away from resonances and antiresonances.

    Points within a factor ``exp(width)`` of any resonance or antiresonance of either FRF are
    left out.  Returns the line's gain (dB) and phase (deg) at the band's ends and its RMS (Np/rad).
    """
    f = np.asarray(freq_hz, float)
    x = np.log(f)
    d = np.log(np.asarray(H_meas) / np.asarray(H_model))
    marks = np.concatenate([np.concatenate([ft.f_r, ft.f_a]) for ft in features])
    marks = np.log(marks[np.isfinite(marks)])
    keep = np.all(np.abs(x[:, None] - marks[None]) > width, axis=1) if marks.size else np.ones(f.size, bool)
    if keep.sum() < 4:
        return {"points": int(keep.sum()), "rms": 0.0, "gain_db": [0.0, 0.0], "phase_deg": [0.0, 0.0]}
    A = np.column_stack([np.ones(keep.sum()), x[keep] - x.mean()])
    cre, *_ = np.linalg.lstsq(A, d.real[keep], rcond=None)
    cim, *_ = np.linalg.lstsq(A, np.unwrap(d.imag[keep]), rcond=None)
    ends = np.array([[1, x[0] - x.mean()], [1, x[-1] - x.mean()]])
    line = (A @ cre) + 1j * (A @ cim)
    return {"points": int(keep.sum()), "rms": float(np.sqrt(np.mean(np.abs(line) ** 2))),
            "gain_db": (20 / np.log(10) * ends @ cre).tolist(), "phase_deg": np.degrees(ends @ cim).tolist()}


@dataclass
class Signature:
    """Scores of the three signatures, the present ones and the primary class."""

    scores: dict
    present: list
    primary: str
    evidence: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"scores": self.scores, "present": self.present, "primary": self.primary,
                "label": LABELS[self.primary], "evidence": self.evidence}


def classify(errors: list[ModeError], trend: dict | None = None, tol_f: float = 0.01, tol_k: float = 0.1,
             tol_chain: float = 0.05) -> Signature:
    """Classify a departure from per-mode errors and the off-resonance trend (module docstring)."""
    df = np.array([e.df for e in errors]) if errors else np.zeros(0)
    scores = {"pole": float(np.mean(np.abs(df)) / tol_f) if df.size else 0.0, "zero": 0.0, "chain": 0.0}
    evidence = {"mean_abs_df": float(np.mean(np.abs(df))) if df.size else None}
    k2 = [(e.k2_model, e.k2_meas) for e in errors if e.k2_meas is not None and np.isfinite(e.k2_meas)
          and e.k2_model is not None and np.isfinite(e.k2_model) and e.k2_meas > 0]
    if k2:
        dk = np.array([m / x - 1 for m, x in k2])
        evidence["mean_abs_dk2"] = float(np.mean(np.abs(dk)))
        scores["zero"] = float(np.mean(np.abs(dk)) / tol_k)
    if trend is not None:
        evidence["trend"] = trend
        scores["chain"] = trend["rms"] / tol_chain
    present = [c for c in CLASSES if scores[c] >= 1.0]
    return Signature(scores, present, max(present, key=scores.get) if present else "none", evidence)
