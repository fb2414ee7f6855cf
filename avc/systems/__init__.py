"""Sparse second-order and descriptor systems built from CUF structures.

:mod:`avc.systems.condensation` partitions a piezoelectric structure into
displacements, free potentials and driven electrodes and condenses the
potentials explicitly (dense, small models) or implicitly (sparse).
:class:`SecondOrderSystem` and :class:`DescriptorSystem` are the sparse system
types (like MATLAB's ``mechss`` and ``sparss``); :class:`PiezoPlant` builds one
from a structure; :mod:`avc.systems.damping` adds Rayleigh or modal damping;
:mod:`avc.systems.frequency` computes exact and fast frequency responses.
"""

from avc.systems.damping import modal_damping, rayleigh
from avc.systems.descriptor import DescriptorSystem
from avc.systems.second_order import SecondOrderSystem

__all__ = ["DescriptorSystem", "SecondOrderSystem", "modal_damping", "rayleigh", "PiezoPlant"]


def __getattr__(name):
    if name == "PiezoPlant":
        from avc.systems.plant import PiezoPlant
        return PiezoPlant
    raise AttributeError(name)
