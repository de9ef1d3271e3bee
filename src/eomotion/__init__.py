"""eomotion: time- and energy-optimal point-to-point motion of servo axes.

Energies are in kJ and powers in kW throughout (the paper's Table 1 read in kW).
"""

from eomotion.axis import Axis
from eomotion.energy import PowerModel
from eomotion.metrics import MoveMetrics, move_metrics
from eomotion.sim import Loop, Plant, Trace, simulate

__all__ = [
           "Axis",
           "Loop",
           "MoveMetrics",
           "Plant",
           "PowerModel",
           "Trace",
           "move_metrics",
           "simulate",
]
__version__ = "0.1.0"
