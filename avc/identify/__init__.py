"""Transfer-function estimation, fit metrics, modal and damping estimation.

``tfest`` fits a rational model to frequency-response data (vector fitting
then a CasADi/IPOPT refinement; thesis Section 2.3.2).  ``damping`` holds the
half-power, decay-envelope and Rayleigh estimators (Sections 2.2.7, 3.3.2).

CasADi is imported only when a fit runs.
"""

from avc.identify.damping import (decay_envelope_damping, half_power_damping,  # noqa: F401
                                  rayleigh_fit, rayleigh_zeta)
from avc.identify.modal import Mode, modal_table  # noqa: F401
from avc.identify.estimate import TfestResult, select_order, tfest  # noqa: F401
