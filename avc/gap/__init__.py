"""Sim-to-real gap diagnosis: candidate effects, their fit to measurements, and the ranking.

This first part works on modal tables (frequencies and damping ratios per
mode): :mod:`avc.gap.effects` declares bounded physical effects that modify a
model file (clamp compliance, bond layer, added mass, thickness and position
deviations, PZT constants, damping model); :mod:`avc.gap.predict` re-assembles
the FEM with them and returns the modal table; :mod:`avc.gap.attribution`
fits every candidate to the measured modes and ranks them by information
criteria and held-out error.
"""
