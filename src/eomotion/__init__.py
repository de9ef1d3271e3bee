"""eomotion: time- and energy-optimal point-to-point motion of servo axes.

Energies are in kJ and powers in kW throughout (the paper's Table 1 read in kW).

The names below are imported on first use, so that ``import eomotion`` (and the command line,
whose Ctrl-C handling starts in ``eomotion.cli.app.main``) is quick.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from eomotion.core._version import __version__ as __version__

if TYPE_CHECKING:
    from eomotion.analysis.metrics import MoveMetrics, move_metrics
    from eomotion.analysis.moves import MoveReport, run_move
    from eomotion.core.axis import Axis
    from eomotion.core.models import AxisModel
    from eomotion.core.power import PowerModel
    from eomotion.generators.registry import GeneratorSpec
    from eomotion.loop.plant import Plant
    from eomotion.loop.sim import Loop, Trace, simulate

__all__ = ["Axis", "AxisModel", "GeneratorSpec", "Loop", "MoveMetrics", "MoveReport", "Plant",
           "PowerModel", "Trace", "move_metrics", "run_move", "simulate"]

_HOME = {"Axis": "eomotion.core.axis", "PowerModel": "eomotion.core.power",
         "MoveMetrics": "eomotion.analysis.metrics", "move_metrics": "eomotion.analysis.metrics",
         "Loop": "eomotion.loop.sim", "Plant": "eomotion.loop.plant", "Trace": "eomotion.loop.sim",
         "simulate": "eomotion.loop.sim", "AxisModel": "eomotion.core.models",
         "GeneratorSpec": "eomotion.generators.registry", "MoveReport": "eomotion.analysis.moves",
         "run_move": "eomotion.analysis.moves"}


def __getattr__(name: str) -> Any:
    if name in _HOME:
        return getattr(importlib.import_module(_HOME[name]), name)
    raise AttributeError(f"module 'eomotion' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
