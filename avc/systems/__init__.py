"""Sparse second-order and descriptor systems built from CUF structures.

:mod:`avc.systems.condensation` partitions a piezoelectric structure into
displacements, free potentials and driven electrodes and condenses the
potentials explicitly (dense, small models) or implicitly (sparse).
"""
