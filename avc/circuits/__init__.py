"""Analog implementation: netlists of the op-amp PD and the RLC plant, checked in ngspice.

* :mod:`~avc.circuits.netlist` -- data model (identifiers and values checked);
  :func:`~avc.circuits.spice.write_spice` -- the pure SPICE writer.
* :mod:`~avc.circuits.opamp` -- behavioural (TL07x-like), ideal-ish and vendor op-amps.
* Generators: :mod:`~avc.circuits.pd` (Figure 73), :mod:`~avc.circuits.rlc`
  (Section 3.4.2), :mod:`~avc.circuits.filters` (Figure 34),
  :mod:`~avc.circuits.loop` (closed loop).
* :mod:`~avc.circuits.eseries` -- standard values; :mod:`~avc.circuits.bom`.
* :mod:`~avc.circuits.ngspice` -- batch runner; :mod:`~avc.circuits.raw` -- raw files.
"""

from avc.circuits.netlist import Netlist
from avc.circuits.spice import write_spice

__all__ = ["Netlist", "write_spice"]
