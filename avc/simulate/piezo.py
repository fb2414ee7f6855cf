"""The loop system of a piezo plant: actuator (and base) in, one sensor and probes out.

:class:`~avc.systems.plant.PiezoPlant` already holds the uncondensed system (free
potentials as algebraic unknowns, Rayleigh damping, named inputs incl. base
acceleration, sensor and probe outputs).  :func:`loop_system` selects the signals of
the sampled loop from it and adds what the plant does not decide: the **sign** with
which the sensor voltage is read.

``polarity="raw"`` reads the electrode potential as the model gives it.  On
``thesis_plate`` (both patches poled +z, the actuator on top) the static gain from the
actuator to the sensor is then -0.074 V/V.  ``polarity="positive"`` flips the sensor
so that this static gain is positive, like the thesis's reduced model (reference
``[rom]``, +0.081 V/V).  The choice decides the sign of the loop: the same PD gains
give negative feedback with one polarity and positive feedback with the other (see
``docs/simulate.md``; the thesis's closed-loop results fit the raw polarity with the
printed eq. 3.17).

References
----------
.. [1] Thesis eqs. 2.58-2.60, 2.72; Table 11 (Rayleigh 4.5, 2.25e-6); Section 3.6.3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from avc.defaults import RAYLEIGH as RAYLEIGH_TABLE_11
from avc.errors import InvalidRequestError
from avc.simulate.plants import SecondOrderPlant, StateSpacePlant
from avc.systems.second_order import SecondOrderSystem

POLARITIES = ("raw", "positive")
TIP = {"tip": "tip_uz"}


@dataclass
class LoopSystem:
    """The selected system of a sampled loop and the names the loop needs."""

    system: SecondOrderSystem
    sensor: str
    actuator: str
    sign: float
    rayleigh: tuple | None = None

    def plant(self, ts, alpha=0.0, substeps=1, check_modes=20) -> SecondOrderPlant:
        """Full order, HHT-alpha, sampled at ``ts``."""
        return SecondOrderPlant(self.system, ts, [self.sensor], alpha, substeps, self.rayleigh, check_modes)

    def modal_plant(self, ts, n_modes=40) -> StateSpacePlant:
        """The fast path: ZOH-exact sampled modal reduction with static correction."""
        return StateSpacePlant.from_system(self.system, ts, n_modes, [self.sensor])


def loop_system(plant, sensor=None, actuator=None, probes=TIP, polarity="raw") -> LoopSystem:
    """The loop's system from a :class:`~avc.systems.plant.PiezoPlant`.

    Parameters
    ----------
    plant : PiezoPlant
    sensor, actuator : str, optional
        Electrode names (default: the first sensor and the first driven electrode).
        Every input of the plant is kept (other actuators, base acceleration).
    probes : dict
        Loop output name -> plant output (default ``{"tip": "tip_uz"}``, m).
    polarity : {"raw", "positive"}
        Read the sensor potential as is, or with the sign that makes its static gain
        from ``actuator`` positive (module docstring).

    Returns
    -------
    LoopSystem
        Outputs ``[sensor, *probes]``, inputs those of the plant.
    """
    if polarity not in POLARITIES:
        raise InvalidRequestError(f"sensor polarity {polarity!r}: expected one of {POLARITIES}", key="polarity")
    if not plant.sensors:
        raise InvalidRequestError("the model has no open-circuit sensor electrode", key="sensor")
    sensor = sensor or plant.sensors[0]
    if sensor not in plant.sensors:
        raise InvalidRequestError(f"{sensor!r} is not a sensor electrode; sensors: {plant.sensors}", key="sensor")
    actuator = actuator or plant.part.inputs[0]
    sys = plant.select(None, [sensor, *probes.values()])
    if actuator not in sys.inputs:
        raise InvalidRequestError(f"the plant has no input {actuator!r}; inputs: {sys.inputs}", key="actuator")
    sign = 1.0
    if polarity == "positive":
        sign = float(np.sign(static_gain(sys, 0, sys.inputs.index(actuator))) or 1.0)
    S = sp.diags(np.r_[sign, np.ones(len(probes))])
    sys = SecondOrderSystem(sys.M, sys.D, sys.K, sys.B, S @ sys.C_d, S @ sys.C_v, np.asarray(S @ sys.F),
                            sys.D_lowrank, sys.inputs, [sensor, *probes], sys.damping_name)
    rayleigh = plant.damping["rayleigh"] if plant.damping["stiffness"] == "K_uu" else None
    return LoopSystem(sys, sensor, actuator, sign, rayleigh)


def static_gain(system, output=0, input=0) -> float:
    """Static gain of a SecondOrderSystem from ``input`` to ``output`` (one sparse solve of K)."""
    from avc.cuf.solvers import factorize
    x = factorize(system.K, "the stiffness matrix").solve(system.B[:, input])
    return float((system.C_d[output] @ x)[0] + system.F[output, input])
