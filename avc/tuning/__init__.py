"""Controller design: Ziegler-Nichols, PD controllers, CasADi PD tuning.

``import avc.tuning`` does not import CasADi: :func:`tune_pd` loads it when called.
"""

from avc.tuning.pd import (PDController, closed_loop_matrices, dc_gain_change,
                           disturbance_response)
from avc.tuning.tune import PDTuningProblem, TuneResult, tune_pd
from avc.tuning.verify import PlantCheck, band_decay_rate, verify_pd
from avc.tuning.ziegler_nichols import UltimateGain, ultimate_gain, ziegler_nichols

__all__ = ["PDController", "closed_loop_matrices", "dc_gain_change", "disturbance_response",
           "PDTuningProblem", "TuneResult", "tune_pd", "PlantCheck", "band_decay_rate",
           "verify_pd", "UltimateGain", "ultimate_gain", "ziegler_nichols"]
