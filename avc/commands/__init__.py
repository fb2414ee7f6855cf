"""Subcommands of the ``avc`` command, one module per area (see :mod:`avc.cli`)."""
