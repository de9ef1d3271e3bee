"""The input files several commands read: an axis model, a power model, PEOS tables.

Each is loaded inside the command (the library is imported here, not at module level).
"""

from __future__ import annotations

import sys
from typing import Any

from eomotion.core.errors import InputError


def _with_compiled() -> None:
    """Register ``compiled:DIR`` (:mod:`eomotion.export.compiled`): the registry's entry point
    does it in an installed eomotion; this keeps a source tree on ``PYTHONPATH`` working."""
    import eomotion.export.compiled  # noqa: F401


def _tables(path: str | None, option: str, *, note: bool = False) -> Any:
    """The PEOS tables of ``path`` (the shipped ones for None); with ``note``, a note on stderr
    when they assume the axis at rest."""
    from eomotion.generators.peos.tables import REST_NOTE, PEOSTables

    tables = PEOSTables.load(path) if path is not None else PEOSTables.default()
    if note and tables.assumes_rest:
        print(f"eomotion: note: {option} {path}: {REST_NOTE}", file=sys.stderr)
    return tables


def _power(path: str | None) -> Any:
    """The power model of ``path`` (the paper's Table 1 for None)."""
    from eomotion.core.power import PowerModel

    return PowerModel.load(path) if path is not None else PowerModel.table1()


def _model_file(path: str, option: str) -> Any:
    """The axis model of the file ``path`` given as ``option``."""
    from eomotion.core.models import AxisModel

    try:
        return AxisModel.load(path)
    except ValueError as exc:
        raise InputError(option, f": {exc}") from None
