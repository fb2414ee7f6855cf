"""The discrete closed loop: sensor -> low-pass -> PD -> saturation -> actuator.

At sample ``k``: the outputs ``y(k)`` are sampled (before the new actuator
voltage acts: a feedthrough term sees ``V(k - 1)``, as an ADC sampling ahead of
the DAC update), the controller's command ``u(k)`` comes from the sensor
samples up to ``k - 1`` (:class:`~avc.simulate.discrete.DiscretePD`), the
actuator voltage is ``V(k) = sat(u(k) + d(k))``, and the plant advances one
sample with the inputs held.  The loop starts at rest (``V(-1) = 0``).  Before running, the
closed-loop eigenvalues of the *linear* sampled loop (a ZOH-exact modal
reduction of the plant, the filter and the PD law, saturation ignored) are
checked: an eigenvalue on or outside the unit circle raises
:class:`~avc.errors.UnstableError`.

References
----------
.. [1] Thesis, Section 3.6.3, eqs. 3.15-3.17 and Figure 92 (8 V step on the
   actuator, 10,000 steps of 20 us).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avc.errors import InvalidRequestError, UnstableError
from avc.threads import single


@dataclass
class LoopResult:
    """Sampled records of a loop run (SI units); ``outputs`` has one column per plant output."""

    t: np.ndarray
    outputs: np.ndarray
    actuator: np.ndarray
    output_names: list
    states: np.ndarray | None = None

    def output(self, name) -> np.ndarray:
        return self.outputs[:, self.output_names.index(name)]


def closed_loop_poles(model, controller, sensor="sensor", actuator="actuator") -> np.ndarray:
    """Eigenvalues of the linear sampled loop around ``model`` (a StateSpacePlant, or a
    SecondOrderPlant through its ZOH-exact modal reduction :meth:`linear_model`)."""
    import control
    model = model.linear_model()
    i, j = model.ports.sensor_index(sensor), model.ports.input_index(actuator)
    if not np.isclose(model.ts, controller.ts):
        raise InvalidRequestError(f"plant sampled at {model.ts} s, controller at {controller.ts} s", key="dt")
    P = _sampled(model, i, j)
    # y = P (d + u), u = K y with K = -C(z) G_f(z): positive feedback of K
    cl = control.feedback(P, control.ss(controller.transfer_function()), sign=+1)
    return np.linalg.eigvals(cl.A)


def _sampled(model, i, j):
    """Input ``j`` to output ``i`` as sampled by the loop: the feedthrough sees the previous input."""
    import control
    n = model.Ad.shape[0]
    A = np.block([[model.Ad, model.Bd[:, [j]]], [np.zeros((1, n + 1))]])
    B = np.vstack([np.zeros((n, 1)), [[1.0]]])
    C = np.hstack([model.C[[i]], model.D[[i]][:, [j]]])
    return control.StateSpace(A, B, C, np.zeros((1, 1)), model.ts)


def check_stable(model, controller, sensor="sensor", actuator="actuator", margin=1e-9):
    """Raise :class:`UnstableError` if the sampled loop has a pole with ``|z| >= 1``."""
    z = closed_loop_poles(model, controller, sensor, actuator)
    worst = z[np.argmax(np.abs(z))]
    if abs(worst) >= 1 - margin:
        f = abs(np.angle(worst)) / (2 * np.pi * controller.ts)
        raise UnstableError(
            f"the sampled loop is unstable at Ts = {controller.ts:g} s (Kp = {controller.kp:g}, "
            f"Kd = {controller.kd:g}, {controller.law} PD law): closed-loop pole |z| = {abs(worst):.6f} "
            f"near {f:.0f} Hz; reduce the time step or the gains")
    return z


def _signal(value, n, what):
    """A constant, or an array of ``n`` samples."""
    arr = np.asarray(value, float)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise InvalidRequestError(f"{what} must be a constant or {n} samples, got shape {arr.shape}", key=what)
    return arr


@single
def simulate_loop(plant, controller=None, n_steps=10_000, disturbance=8.0, sensor="sensor",
                  actuator="actuator", inputs=None, x0=0.0, v0=0.0, record_states=False, check=True,
                  progress=None):
    """Run the sampled loop (or the open loop, ``controller=None``) for ``n_steps`` samples.

    Parameters
    ----------
    plant : SecondOrderPlant or StateSpacePlant
    controller : DiscretePD, optional
    disturbance : float or array (n_steps + 1,)
        Voltage added to the actuator command (default: the thesis's 8 V step at t = 0).
    sensor, actuator : str
        The controller reads output ``sensor`` (a sensor electrode) and drives input ``actuator``.
    inputs : dict, optional
        Other inputs (e.g. a base-acceleration column) by name: constant or samples.
    x0, v0 : float or array
        Initial displacements and velocities (e.g. a mode shape; full-order plant only).
    record_states : bool
        Also return the plant state at every sample (memory: n_states x n_steps).
    check : bool or StateSpacePlant
        Check the linear sampled loop's eigenvalues first, on ``plant.linear_model()`` or on
        the sampled model given.
    progress : callable, optional
        ``progress(k, n)`` after every 1 % of the samples (``k`` done of ``n``), e.g. a tqdm
        bar's update; it may raise to stop the run.

    Returns
    -------
    LoopResult
    """
    ports = plant.ports
    j = ports.input_index(actuator)
    if controller is not None:
        i = ports.sensor_index(sensor)
        if not np.isclose(plant.ts, controller.ts):
            raise InvalidRequestError(f"plant sampled at {plant.ts} s, controller at {controller.ts} s", key="dt")
        if check is not False:
            check_stable(plant.linear_model() if check is True else check, controller, sensor, actuator)
        controller.reset()
    n = int(n_steps) + 1
    d = _signal(disturbance, n, "disturbance")
    others = {ports.input_index(k): _signal(v, n, k) for k, v in (inputs or {}).items()}
    if j in others:
        raise InvalidRequestError(f"{actuator!r} is the controlled input; use `disturbance` for it", key="inputs")
    y_all = np.empty((n, len(ports.outputs)))
    volts = np.empty(n)
    states = None
    w = np.zeros(len(ports.inputs))
    w_prev = w.copy()
    every = max(n // 100, 1)
    for k in range(n):
        if progress is not None and k % every == 0 and k:
            progress(k, n)
        if controller is None:
            w[j] = d[k]
        else:
            w[j] = controller.saturate(controller.command() + d[k])
        for col, sig in others.items():
            w[col] = sig[k]
        if k == 0:
            plant.reset(w, x0, v0)
            if record_states:
                states = np.empty((n, plant.state.size))
        y = plant.output(w_prev)
        y_all[k], volts[k] = y, w[j]
        w_prev[:] = w
        if record_states:
            states[k] = plant.state
        if controller is not None:
            controller.measure(y[i])
        if k < n - 1:
            plant.advance(w)
    if progress is not None:
        progress(n, n)
    if not np.all(np.isfinite(y_all)):
        raise UnstableError("the simulated response is not finite")
    return LoopResult(np.arange(n) * plant.ts, y_all, volts, list(ports.outputs), states)
