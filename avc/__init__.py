"""avc: active vibration control of piezo-laminated structures.

The package is organised as in ``DESIGN.md``: ``avc.cuf`` (CUF beam finite
elements), ``avc.systems`` (sparse second-order and descriptor systems),
``avc.identify`` (transfer-function estimation), ``avc.analysis`` and
``avc.tuning`` (margins, sensitivity, PD design), ``avc.simulate`` (time
integration), ``avc.circuits`` (SPICE netlists and ngspice) and ``avc.gap``
(sim-to-real diagnosis).

``import avc`` is light: it loads none of matplotlib, casadi or dask.
"""

__version__ = "0.1.0"

from avc.errors import AvcError, UserError, NumericalError  # noqa: E402,F401
