"""eomotion: time- and energy-optimal point-to-point motion of servo axes.

Energies are in kJ and powers in kW throughout (the paper's Table 1 read in kW).

The names below are imported on first use, so that ``import eomotion`` (and the command line,
whose Ctrl-C handling starts in ``eomotion.cli.main``) is quick.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from eomotion.axis import Axis
    from eomotion.energy import PowerModel
    from eomotion.generators.registry import GeneratorSpec
    from eomotion.metrics import MoveMetrics, move_metrics
    from eomotion.models import AxisModel
    from eomotion.moves import MoveReport, run_move
    from eomotion.sim import Loop, Plant, Trace, simulate

__all__ = ["Axis", "AxisModel", "GeneratorSpec", "Loop", "MoveMetrics", "MoveReport", "Plant",
           "PowerModel", "Trace", "move_metrics", "run_move", "simulate"]
__version__ = "0.1.0"

_HOME = {"Axis": "eomotion.axis", "PowerModel": "eomotion.energy",
         "MoveMetrics": "eomotion.metrics", "move_metrics": "eomotion.metrics",
         "Loop": "eomotion.sim", "Plant": "eomotion.sim", "Trace": "eomotion.sim",
         "simulate": "eomotion.sim", "AxisModel": "eomotion.models",
         "GeneratorSpec": "eomotion.generators.registry", "MoveReport": "eomotion.moves",
         "run_move": "eomotion.moves"}


def __getattr__(name: str) -> Any:
    if name in _HOME:
        return getattr(importlib.import_module(_HOME[name]), name)
    raise AttributeError(f"module 'eomotion' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
