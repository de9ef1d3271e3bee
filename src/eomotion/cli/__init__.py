"""The ``eomotion`` command: one module per command, the parser in :mod:`._args`."""

from eomotion.cli.app import main

__all__ = ["main"]
