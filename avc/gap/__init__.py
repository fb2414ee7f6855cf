"""Sim-to-real gap diagnosis: candidate effects, their fit to measurements, and the ranking.

This first part works on modal tables (frequencies and damping ratios per
mode): :mod:`avc.gap.effects` declares bounded physical effects that modify a
model file (clamp compliance, bond layer, added mass, thickness and position
deviations, PZT constants, damping model); :mod:`avc.gap.predict` re-assembles
the FEM with them and returns the modal table; :mod:`avc.gap.attribution`
fits every candidate to the measured modes and ranks them by information
criteria and held-out error.

Measured data and the diagnosis: :mod:`avc.gap.manifest` reads a TOML manifest
of modal tables, FRFs and time records; :mod:`avc.gap.localise` says where the
model departs (paired modes, FRF peaks and zeros, k_eff^2, band residuals, the
pole / zero / chain signature); :mod:`avc.gap.frf` gives the model's FRF with
measurement-chain candidates and the FRF residual; :mod:`avc.gap.diagnose`
runs it all for a prototype and :mod:`avc.gap.report` writes the report
(``avc diagnose``, docs/gap.md).
"""
