"""The ``eomotion`` command: one module per command, the dispatch in :mod:`.app`."""

from __future__ import annotations


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``eomotion`` command (:func:`eomotion.cli.app.main`).

    Imported from :mod:`.app` when called, so that ``python -m eomotion.cli.app`` finds the
    module not loaded yet (runpy warns of a module run as ``__main__`` that its package
    already imported).
    """
    from eomotion.cli.app import main as run

    return run(argv)


__all__ = ["main"]
