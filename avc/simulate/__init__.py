"""Time-domain simulation: HHT-alpha, the sampled PD loop, modal fast path, metrics.

References
----------
Thesis Sections 2.1.3.2 (HHT-alpha), 2.4.2 (plant), 3.6.3 (numerical control).
"""

from avc.simulate.discrete import DiscretePD, lowpass_zoh  # noqa: F401
from avc.simulate.hht import HHTIntegrator, hht_parameters, integrate  # noqa: F401
from avc.simulate.loop import LoopResult, check_stable, closed_loop_poles, simulate_loop  # noqa: F401
from avc.simulate.piezo import LoopSystem, loop_system  # noqa: F401
from avc.simulate.plants import Ports, SecondOrderPlant, StateSpacePlant, zoh  # noqa: F401
