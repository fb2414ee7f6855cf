"""Settling time of a named signal of the sampled loop after a step disturbance on the actuator.

The sampled loop (:func:`avc.tuning.loops.sampled_matrix`, states ``X = [x, q, xi, r]``) answers a
step ``d`` on the actuator with ``X(k+1) = M X(k) + b``, ``X(0) = 0``. A signal is a row ``c`` of it:

* ``"sensor"``: the loop's sensor ``y = C x + D q`` (V);
* ``"command"``: the controller's command ``r`` (V);
* ``"actuator"``: the actuator voltage ``r + d`` (V);
* any further output of the plant (a plant with several outputs: the first is the loop's sensor, the
  others are signals by their python-control output names, e.g. ``tip_uz`` in m).

Its deviation from the final value ``s(inf) = c (I - M)^-1 b`` is ``e(k) = -c M^k X(inf)``. The
settling time is the time after which ``|e|`` stays within the band: ``(k + 1) ts`` for the last
sample ``k`` outside it. The record is as long as it needs to be: up to the sample after which the
modal envelope ``sum_i |alpha_i| |mu_i|^k`` of ``e`` (over the eigenvalues ``mu_i`` of ``M``) is
within the band, so no later sample can leave it; the samples are evaluated in blocks
(``e(k + j) = c M^j (M^k X)``, one matrix product per block), so a record of 10^5 samples costs
milliseconds.

As a design constraint, settling within ``T`` is ``max_{k >= T / ts} |e(k)| <= band``: continuous in
the controller's parameters (a settling time itself jumps when a peak crosses the band), with the
derivative at the largest sample ``k``: ``d(c M^k X) = <dM, G_k>`` where
``G_k = sum_{j<k} P^(k-1-j) Q P^j`` (``P = M^T``, ``Q = c^T X^T``) is formed by doubling in
``log2 k`` matrix products for all parameters at once, and ``dX(inf) = (I - M)^-1 dM X(inf)``.

The band: given in the signal's unit, or by default the thesis's 70 mV for the sensor voltage
(Section 3.6.2.2, :data:`avc.defaults.SETTLING_BAND_V`) and 2 % of the open loop's largest deviation
for a plant output; the command and the actuator voltage have no default (their open-loop
deviation is zero).

References
----------
Thesis Section 3.6.2.2 and Table 22 (settling time of the sensor voltage within 70 mV and of the
tip displacement within 0.3 um); Franklin, Powell, Workman (1998), Digital Control of Dynamic
Systems, Section 4.3 (ZOH).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avc.errors import InvalidRequestError, UnstableError

#: The signals every sampled loop has.
LOOP_SIGNALS = ("sensor", "command", "actuator")
#: The default band of a plant output: this fraction of the open loop's largest deviation.
RELATIVE_BAND = 0.02
#: Samples evaluated per block.
BLOCK = 2048
#: The longest record (samples) before a response is called "not settled".
MAX_SAMPLES = 20_000_000
#: The constraint's value where an unstable trial point overflows (the limit is 1).
UNSTABLE_VALUE = 1e6


def signal_names(plant) -> tuple:
    """The signals of the sampled loop around ``plant`` (a :class:`~avc.tuning.loops.ModalPlant`)."""
    return LOOP_SIGNALS + tuple(plant.signals)


def readout(loops, signal: str, size: int):
    """``(c, c0)``: the signal is ``c . X + c0 d`` on the sampled loop's state (length ``size``)."""
    p = loops.plant
    n = p.A.shape[0]
    c, c0 = np.zeros(size), 0.0
    if signal == "sensor":
        c[:n], c[n] = p.C[0], p.D
    elif signal in ("command", "actuator"):
        c[-1], c0 = 1.0, 1.0 if signal == "actuator" else 0.0
    elif signal in p.signals:
        i = p.signals.index(signal)
        c[:n], c[n] = p.Cz[i], p.Dz[i]
    else:
        raise InvalidRequestError(f"unknown settling signal {signal!r}; the plant {p.name} has "
                                  f"{', '.join(signal_names(p))}", key="settling_signal")
    return c, c0


def step_input(loops, size: int, disturbance: float):
    """``b`` of ``X(k+1) = M X(k) + b`` for the step ``disturbance`` on the actuator."""
    n = loops.discrete[0].shape[0]
    b = np.zeros(size)
    b[:n], b[n] = loops.discrete[1][:, 0] * disturbance, disturbance
    return b


def deviations(M, x0, c, k0, k1):
    """``c M^k x0`` for ``k0 <= k < k1``, in blocks of :data:`BLOCK` samples."""
    L = min(BLOCK, max(k1 - k0, 1))
    O = np.empty((L, M.shape[0]))
    row = c.copy()
    for j in range(L):
        O[j] = row
        row = row @ M
    ML = np.linalg.matrix_power(M, L)
    x = np.linalg.matrix_power(M, k0) @ x0
    out = np.empty(k1 - k0)
    for s in range(0, k1 - k0, L):
        m = min(L, k1 - k0 - s)
        out[s:s + m] = O[:m] @ x
        x = ML @ x
    return out


def envelope_end(M, x0, c, band, start=0) -> int:
    """The first sample ``k >= start`` from which the modal envelope of ``c M^k x0`` is within
    ``band`` (so is every later sample); :data:`MAX_SAMPLES` + 1 when it is not within the longest record."""
    mu, V = np.linalg.eig(M)
    a = np.abs(c @ V) * np.abs(np.linalg.solve(V, x0.astype(complex)))
    r = np.abs(mu)
    if np.any((r >= 1) & (a > 0)):
        return MAX_SAMPLES + 1

    def env(k):
        with np.errstate(under="ignore"):
            return float(np.sum(a * r ** k))
    if env(start) <= band:
        return start
    lo, hi = start, max(start, 1)
    while env(hi) > band:
        lo, hi = hi, 2 * hi
        if hi > MAX_SAMPLES:
            return MAX_SAMPLES + 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if env(mid) > band else (lo, mid)
    return hi


@dataclass
class Settling:
    """Settling of one signal: the time (s; ``inf``: not within the longest record), the band, the
    final value, the largest deviation and the samples evaluated."""

    signal: str
    band: float
    time: float
    final: float
    peak: float
    samples: int

    def to_dict(self):
        return dict(self.__dict__)


def _state(loops, M, signal, disturbance):
    if np.max(np.abs(np.linalg.eigvals(M))) >= 1:
        raise UnstableError(f"the sampled loop of {loops.plant.name} is unstable: no settling time")
    c, c0 = readout(loops, signal, M.shape[0])
    b = step_input(loops, M.shape[0], disturbance)
    x_inf = np.linalg.solve(np.eye(M.shape[0]) - M, b)
    return c, c0, x_inf


def default_band(loops, signal, disturbance):
    """The default band of ``signal`` (module docstring) in its unit."""
    from avc.defaults import SETTLING_BAND_V
    if signal == "sensor":
        return SETTLING_BAND_V
    if signal in LOOP_SIGNALS:
        raise InvalidRequestError(f"the {signal} voltage has no default settling band (it is zero in the open "
                                  "loop); give settling_band in V", key="settling_band")
    from avc.tuning.evaluate import actuator_steps
    from avc.tuning.loops import sampled_matrix
    none = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1)))
    M = sampled_matrix(loops.discrete, none)
    c, _, x_inf = _state(loops, M, signal, disturbance)
    peak = float(np.max(np.abs(deviations(M, -x_inf, c, 0, actuator_steps(loops) + 1))))
    if not peak > 0:
        raise InvalidRequestError(f"the signal {signal} does not respond to the actuator of {loops.plant.name}; "
                                  "give settling_band", key="settling_band")
    return RELATIVE_BAND * peak


def settling(loops, M, signal, disturbance, band) -> Settling:
    """Settling of ``signal`` in the sampled loop of closed-loop matrix ``M`` after the step."""
    c, c0, x_inf = _state(loops, M, signal, disturbance)
    final = float(c @ x_inf + c0 * disturbance)
    end = envelope_end(M, -x_inf, c, band)
    if end > MAX_SAMPLES:
        return Settling(signal, band, float("inf"), final, float("nan"), 0)
    e = deviations(M, -x_inf, c, 0, max(end, 1))
    out = np.nonzero(np.abs(e) > band)[0]
    t = 0.0 if out.size == 0 else (int(out[-1]) + 1) * loops.ts
    return Settling(signal, band, t, final, float(np.max(np.abs(e))), int(e.size))


def power_and_sum(P, Q, k):
    """``(P^k, sum_{j<k} P^(k-1-j) Q P^j)`` by doubling (``2 log2 k`` matrix products)."""
    if k == 0:
        return np.eye(P.shape[0]), np.zeros_like(Q)
    Pm, Gm = power_and_sum(P, Q, k // 2)
    P2, G2 = Pm @ Pm, Pm @ Gm + Gm @ Pm
    if k % 2:
        return P @ P2, P @ G2 + Q @ P2
    return P2, G2


def constraint(loops, matrix, signal, disturbance, band, t_max):
    """``z -> (max_{k >= t_max / ts} |e(k)| / band, gradient)`` of the settling limit (module
    docstring); ``matrix(z) -> (M, [dM/dz_i])``."""
    k0 = int(np.ceil(t_max / loops.ts - 1e-9))

    def evaluate(z):
        M, dMs = matrix(np.asarray(z, float).ravel())
        N = M.shape[0]
        c, _ = readout(loops, signal, N)
        b = step_input(loops, N, disturbance)
        x_inf = np.linalg.solve(np.eye(N) - M, b)
        # an unstable loop (a trial point of the solver; the loop's stability is a constraint of its
        # own): e(k) = -c M^k x_inf still holds, and its first samples past t_max grow with the gains
        stable = np.max(np.abs(np.linalg.eigvals(M))) < 1
        end = min(max(envelope_end(M, -x_inf, c, band, start=k0), k0 + 1), MAX_SAMPLES) if stable else k0 + 1
        with np.errstate(over="ignore", invalid="ignore"):
            e = deviations(M, -x_inf, c, k0, end)
            i = int(np.argmax(np.abs(e)))
            k = k0 + i
            Pk, G = power_and_sum(M.T, np.outer(c, x_inf), k)
            rho = np.linalg.solve((np.eye(N) - M).T, Pk @ c)
            # e(k) = -c M^k x_inf: d e = -<dM, G> - rho^T dM x_inf
            grad = np.array([-np.sum(dM * G) - rho @ (dM @ x_inf) for dM in dMs]) * np.sign(e[i]) / band
        value = abs(e[i]) / band
        if not (np.isfinite(value) and np.all(np.isfinite(grad))):
            return np.array([UNSTABLE_VALUE]), np.zeros((1, len(dMs)))
        return np.array([value]), grad[None, :]
    return evaluate
