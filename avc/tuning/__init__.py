"""Controller design: Ziegler-Nichols, PD controllers, CasADi PD tuning, and the damping design of
PD, D, PPF, IRC and H2 controllers on several plants (``avc.tuning.design``, ``docs/control.md``).

The names below are loaded on first use (``from avc.tuning import PDController``; the function
``design`` shares its module's name: ``from avc.tuning.design import design``), so that
``avc.tuning.defaults`` (what the command line reads to state its defaults) costs nothing; the
controllers are python-control transfer functions (:class:`avc.tuning.controllers.LTIController`), so
using one imports python-control. CasADi is loaded only by :func:`tune_pd` and :func:`design`.
"""

import importlib

# the rule shares its module's name: bound here, after the module, so the name is the function
from avc.tuning.ziegler_nichols import UltimateGain, ultimate_gain, ziegler_nichols

_NAMES = {
    "SectionController": "controllers", "family": "controllers", "LTIController": "controllers",
    "DesignProblem": "design", "DesignResult": "design",
    "PDController": "pd", "closed_loop_matrices": "pd", "dc_gain_change": "pd", "disturbance_response": "pd",
    "PDTuningProblem": "tune", "TuneResult": "tune", "tune_pd": "tune",
    "PlantCheck": "verify", "band_decay_rate": "verify", "verify_pd": "verify",
}

__all__ = list(_NAMES) + ["UltimateGain", "ultimate_gain", "ziegler_nichols"]


def __getattr__(name):
    if name in _NAMES:
        value = getattr(importlib.import_module(f"avc.tuning.{_NAMES[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'avc.tuning' has no attribute {name!r}")
