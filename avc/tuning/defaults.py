"""The design defaults, defined once: :func:`avc.api.tune` / :func:`avc.api.design`, ``avc tune`` and
``avc run`` read them from here (and ``avc tune --help`` prints them from here).

References
----------
Thesis Sections 3.6.1 (+-12 V supplies, R_in = 10 kOhm), 3.6.2.2 (8 V step disturbance), 3.6.3
(Ts = 20 us); ``docs/control.md`` (the design and its defaults).
"""

from __future__ import annotations

#: The controller families the design tunes (:func:`avc.tuning.controllers.family`).
FAMILIES = ("pd", "d", "ppf", "irc")

#: Keyword defaults of :func:`avc.tuning.design.design` (and so of the API, the CLI and the run).
DESIGN = {
    "controller": "pd",          # pd, d, ppf, irc
    "objective": "damping",      # damping, peak (attenuation in dB), decay (modal settling), settling
                                 # (the shortest settling time of settling_signal, by bisection on it)
    "target_modes": (2, 3),      # among the modes the actuator-sensor pair sees, by frequency
    "ms_max": 2.0,               # on every plant, continuous loop with the delay
    "delay": 20e-6,              # loop delay of the continuous loop (one sample)
    "pade_order": 2,             # its Pade approximant in the eigenvalues (the Ms grid has it exactly)
    "ts": 20e-6,                 # the sampled loop (Tustin controller, ZOH plant)
    "disturbance": 8.0,          # step on the actuator (V), Section 3.6.2.2
    "rails": 12.0,               # |u + d| <= rails (V), the TL074 supplies
    "settling_max": None,        # s: settling time limit of settling_signal after the step disturbance
    "settling_signal": "sensor", # sensor, command, actuator, a further output of the plants (tip_uz), or
                                 # modal (ln(50) / decay of the target modes); avc.tuning.settling
    "settling_band": None,       # in the signal's unit; default 70 mV (sensor), 2 % of the open-loop peak
    "starts": 4,                 # local solves from the best points of a space-filling scan
    "scan": 256,                 # points of that scan
    "bounds": {},                # per-parameter (lo, hi) overrides, e.g. {"kp": (0, 1000)}
    "polarity": "loop",          # "loop": each plant times the sign of its static gain (u = -C y is
                                 # negative feedback at DC, as api.loop_plant); "raw": as given
}

#: Parameter ranges of each family (what a potentiometer and an op-amp stage allow; gain signs free
#: unless the law defines them): ``(lo, hi)``; PPF's filter frequency lies within a factor ``span``
#: of its target mode.
BOUNDS = {
    "pd": {"kp": (-1e3, 1e3), "kd": (-0.1, 0.1), "tau": (1e-5, 1e-2)},
    "d": {"kd": (-0.1, 0.1), "tau": (1e-5, 1e-2)},
    "ppf": {"g": (0.0, 50.0), "zeta": (0.01, 1.0), "span": 1.5},
    "irc": {"gamma": (1.0, 1e6), "d": (1e-3, 100.0)},
}

#: The full model as the design sees it: modes of the modal state space (static correction on).
FULL_MODEL_MODES = 40

#: Keyword defaults of the PD settling tuning (:func:`avc.api.tune_settling`, and so of ``avc tune`` on
#: frequency data or with ``--band``, ``--wc-max-hz``, ``--v-max``): a tuned derivative filter, the
#: loop delay and the step disturbance of :data:`DESIGN`, ``|W T| < 1`` with
#: :func:`avc.api.uncertainty_weight`, the settling of modes 2 and 3 (``avc.api.settling_band``).
SETTLING_TUNING = {
    "ms_max": DESIGN["ms_max"],
    "kp_bounds": (0.0, 1000.0),
    "kd_bounds": (0.0, 0.1),
    "tau": (1e-6, 1e-3),          # s: tuned within; a number fixes it, None is the ideal derivative
    "delay": DESIGN["delay"],
    "disturbance": DESIGN["disturbance"],
    "weight": "default",          # avc.api.uncertainty_weight(); None: no weight
    "band": "modes 2-3",          # rad/s (lo, hi), or the 2nd and 3rd resonances +-20 % (avc.api.settling_band)
    "objective": "decay",         # decay (rational plants) or peak (the band's peak of y/d; frequency data)
}
