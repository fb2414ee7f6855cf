"""The derivatives the design gives to CasADi (frequency-grid constraints, eigenvalue callbacks of the
continuous, sampled and analog loops, the actuator simulation) against central finite differences."""

import control
import numpy as np
import pytest

from avc.tuning.design import DesignProblem
from test_analysis_plants import rom

ANALOG = control.ss(control.tf([1e-3, 0.0], [1e-3, 1.0]) * control.tf([3e6], [1.0, 3e6]))


@pytest.mark.parametrize("controller, objective, point", [
    ("pd", "damping", [-1.2, 4e-4, 2e-4]),
    ("irc", "decay", [4000.0, 0.9]),
    ("ppf", "peak", [0.4, 3300.0, 0.1, 0.3, 8700.0, 0.12]),
])
def test_jacobian_matches_central_differences(reference, controller, objective, point):
    """Every constraint row of the NLP, the lazy ones included (sampled loop, analog loop, actuator
    peak), on the ROM of eq. 3.4: CasADi's Jacobian (exact: eigenvalue perturbation, closed-form
    section derivatives, forward sensitivities) against central differences (step 1e-5 of the scaled
    variables): within 1e-5 relative, or 1e-8 absolute, the differences' rounding floor on the
    stability rows (Re lambda in units of 1e3 1/s, of a matrix whose poles reach 3e6 1/s)."""
    import casadi as ca
    prob = DesignProblem([rom(reference)], controller=controller, objective=objective, analog=ANALOG,
                         starts=1, scan=0)
    prob.lazy = {(0, "sampled"), (0, "analog"), (0, "actuator")}
    fg, tags = prob.functions()
    x0 = np.r_[prob.family.z_of(point), 0.3]
    x = ca.MX.sym("x", x0.size)
    J = np.asarray(ca.Function("j", [x], [ca.jacobian(fg(x)[1], x)])(x0))
    for i in range(x0.size):
        h = 1e-5 * max(1.0, abs(x0[i]))
        e = np.zeros_like(x0)
        e[i] = h
        fd = (np.asarray(fg(x0 + e)[1]) - np.asarray(fg(x0 - e)[1])).ravel() / (2 * h)
        bad = np.abs(J[:, i] - fd) > 1e-5 * np.abs(fd) + 1e-8
        assert not np.any(bad), (i, [tags[k] for k in np.nonzero(bad)[0][:3]])
