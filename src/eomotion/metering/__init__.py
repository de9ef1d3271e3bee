"""Metering: the energy of sampled motion, in one place.

Every energy integral of eomotion is computed here, from what a meter would see: the held
steps of a trace (velocity at the start of each step, the plant's acceleration and the
drive's force held over it) under a power model (:mod:`.energy`), under a power model that
drifts over time, and — through :class:`EnergyMeter` — whichever of the two a plant has.
The loop meters its traces with it, the rally its windows and idle stretches, the tuning its
batches of moves and the identification its power logs; nothing else integrates power.

The per-step formula itself is :meth:`eomotion.core.power.PowerModel.step_losses` (exact for
piecewise-constant acceleration); a model plant's steps are metered by the model's exact
quadratic form (:meth:`eomotion.core.models.AxisModel.step_cost`).
"""

from eomotion.metering.energy import (
    Running,
    cumulative,
    drift_step_energies,
    held_energy,
    log_energy,
    model_energy,
    standby,
    step_energies,
    step_losses,
)
from eomotion.metering.meter import EnergyMeter, WindowEnergy

__all__ = ["EnergyMeter", "Running", "WindowEnergy", "cumulative", "drift_step_energies",
           "held_energy", "log_energy", "model_energy", "standby", "step_energies",
           "step_losses"]
