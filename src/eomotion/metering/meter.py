"""The energy a plant draws, whether its power model is fixed or drifts (:class:`EnergyMeter`).

A rally (or any run of windows) meters each simulated window and each idle stretch between
windows with one meter; the meter knows whether the plant's power model drifts, its caller
does not need to.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from eomotion.core import _checks
from eomotion.core.drift import Drift
from eomotion.core.power import PowerModel
from eomotion.metering.energy import cumulative, drift_step_energies, standby


@dataclass(frozen=True)
class WindowEnergy:
    """The metered energy of one simulated window.

    Attributes
    ----------
    cumulative : ndarray, shape like the trace's ``t``
        Energy since the window's start [kJ].
    energy_kJ : float
        The window's energy, standby included [kJ].
    loss_kJ : float
        The window's energy without standby [kJ].
    """

    cumulative: np.ndarray
    energy_kJ: float
    loss_kJ: float


@dataclass(frozen=True)
class EnergyMeter:
    """Meters a plant whose true power model is ``power``, drifting as ``drift`` says.

    Parameters
    ----------
    power : PowerModel
        The plant's power model (at time 0 when it drifts).
    drift : Drift or None
        How the coefficients drift over absolute time [s]; None: they are fixed.
    """

    power: PowerModel
    drift: Drift | None = None

    def __post_init__(self) -> None:
        _checks.instance("power", self.power, PowerModel)
        _checks.instance("drift", self.drift, Drift, optional=True)

    def standby(self, t0: float, t1: float) -> float:
        """Energy [kJ] at rest over ``[t0, t1]`` [s] (absolute times)."""
        if self.drift is None:
            return standby(self.power, t1 - t0)
        return self.drift.standby(self.power, t0, t1)

    def least(self, t0: float, t1: float) -> PowerModel:
        """The coefficient-wise least power model over ``[t0, t1]`` [s] (a lower bound's)."""
        if self.drift is None:
            return self.power
        return self.drift.lowest(self.power, t0, t1)

    def window(self, trace: Any, t0: float) -> WindowEnergy:
        """The energy of a simulated window (a :class:`~eomotion.loop.sim.Trace`) that starts
        at absolute time ``t0`` [s].

        Fixed: the trace's own energy, metered by the loop with this power model (a trace of
        another power model raises ``ValueError``). Drifting: every held step with the
        coefficients at its start (:func:`~eomotion.metering.energy.drift_step_energies`).
        """
        if self.drift is None:
            if trace.power_model != self.power:
                raise _checks.InputError("trace",
                    f": metered with {trace.power_model}, not with this "
                    f"meter's {self.power}")
            cum = trace.energy
            return WindowEnergy(cum, float(cum[-1]), trace.loss_kJ)
        steps = drift_step_energies(self.drift, self.power, t0 + trace.t[:-1], trace.v[:-1],
                                    trace.a[:-1], trace.dt, trace.u[:-1])
        cum = cumulative(steps)
        e_win = float(cum[-1])
        return WindowEnergy(cum, e_win,
                            e_win - self.drift.standby(self.power, t0, t0 + float(trace.t[-1])))
