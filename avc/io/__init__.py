"""File input and output: model files, matrix files, FRF files.

Imports only :mod:`avc.errors` from avc.
"""
