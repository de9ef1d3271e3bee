"""Energies of held steps, of traces, of model states and of power logs [kJ].

A *held step* lasts ``dt`` from velocity ``v0`` with the plant's acceleration ``a`` and the
drive's force per nominal mass ``f`` held; its exact energy is
:meth:`~eomotion.core.power.PowerModel.step_losses` plus the standby ``c0·dt``. A trace's
arrays have one sample more than steps (the last one repeats the held quantities), so the
functions over traces read ``[:-1]`` of them. Cumulative energies start at 0 and have one
entry per sample.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from eomotion.core.drift import Drift
from eomotion.core.power import PowerModel


def step_losses(power: PowerModel, v0: np.ndarray, a: np.ndarray, dt: np.ndarray | float,
                drive: np.ndarray | None = None) -> np.ndarray:
    """Exact loss [kJ] (energy without ``c0``) of each held step: the power model's formula
    (:meth:`~eomotion.core.power.PowerModel.step_losses`), over arrays of any shape.

    Parameters
    ----------
    power : PowerModel
    v0 : ndarray
        Velocity at the start of each step [m/s].
    a : ndarray
        Acceleration held over each step [m/s²].
    dt : float or ndarray
        Step lengths [s].
    drive : ndarray or None
        The drive's force per nominal mass [m/s²] where it differs from ``a``.
    """
    return power.step_losses(v0, a, dt, drive=drive)


def step_energies(power: PowerModel, v0: np.ndarray, a: np.ndarray, dt: float,
                  drive: np.ndarray | None = None) -> np.ndarray:
    """Exact energy [kJ] of each held step, standby ``c0·dt`` included (arguments as
    :func:`step_losses`)."""
    return step_losses(power, v0, a, dt, drive=drive) + power.c0 * dt


def cumulative(steps: np.ndarray) -> np.ndarray:
    """Cumulative energy [kJ] from per-step energies: 0 first, shape ``(n + 1,)``."""
    return np.concatenate(([0.0], np.cumsum(steps)))


def standby(power: PowerModel, duration: Any) -> Any:
    """Standby energy ``c0·duration`` [kJ] of ``duration`` seconds (a float or an array)."""
    return power.c0 * duration


def held_energy(power: PowerModel, v: np.ndarray, a: np.ndarray, u: np.ndarray,
                dt: float) -> np.ndarray:
    """Cumulative energy [kJ] of a trace's held steps under ``power``.

    Parameters
    ----------
    power : PowerModel
    v, a, u : ndarray, shape (n,)
        The plant's velocity [m/s] at the samples, its mean acceleration [m/s²] and the drive's
        force per nominal mass [m/s²] over each step (the last entry of ``a`` and ``u`` is not
        read).
    dt : float
        Step [s].

    Returns
    -------
    ndarray, shape (n,)
    """
    return cumulative(step_energies(power, v[:-1], a[:-1], dt, drive=u[:-1]))


def model_energy(model: Any, power: PowerModel, states: np.ndarray, u: np.ndarray,
                 dt: float) -> np.ndarray:
    """Cumulative energy [kJ] of held steps of a model plant: exact per step (Van Loan,
    :meth:`~eomotion.core.models.AxisModel.step_cost`) plus the standby.

    Parameters
    ----------
    model : AxisModel
    power : PowerModel
    states : ndarray, shape (steps, model.n)
        The state at the start of each step.
    u : ndarray, shape (steps,)
        The input held over each step.
    dt : float
        Step [s].

    Returns
    -------
    ndarray, shape (steps + 1,)
    """
    z = np.column_stack([states, u])
    return cumulative(np.einsum("ki,ij,kj->k", z, model.step_cost(power, dt), z)
                      + power.c0 * dt)


def drift_step_energies(drift: Drift, base: PowerModel, t: np.ndarray, v0: np.ndarray,
                        a: np.ndarray, dt: float, drive: np.ndarray) -> np.ndarray:
    """Exact energy [kJ] of each held step under a drifting power model: each term of
    :func:`step_energies` with the coefficients at the step's start ``t`` [s] (absolute
    time of the drift; ``base`` the model at its start).

    ``c2`` does not drift (:data:`eomotion.core.drift.DRIFTING`).
    """
    parts = [PowerModel(0.0, 1.0, 0.0, 0.0), PowerModel(0.0, 0.0, 1.0, 0.0),
             PowerModel(0.0, 0.0, 0.0, 1.0)]
    l1, l2, l3 = (step_losses(m, v0, a, dt, drive=drive) for m in parts)
    return (base.c0 * drift.factor("c0", t) * dt + base.c1 * drift.factor("c1", t) * l1
            + base.c2 * l2 + base.c3 * drift.factor("c3", t) * l3)


def log_energy(p: np.ndarray, dt: float | np.ndarray) -> np.ndarray:
    """Cumulative energy [kJ] of a power log ``p`` [kW] sampled every ``dt`` [s] (or with
    the sample intervals ``dt``, shape ``(n - 1,)``): the trapezoid rule (a log is a sampled
    signal, not held steps). Shape like ``p``."""
    return cumulative(0.5 * (p[1:] + p[:-1]) * dt)


class Running:
    """A running loss integral over held steps, for a loop that keeps no trace (the tuning's
    batch of PTOS moves, each element its own move).

    Parameters
    ----------
    power : PowerModel
    shape : tuple of int
        Shape of the batch.
    """

    def __init__(self, power: PowerModel, shape: tuple[int, ...]) -> None:
        self.power = power
        self.loss = np.zeros(shape)
        """Loss [kJ] so far of each element (energy without ``c0``)."""

    def add(self, v0: np.ndarray, a: np.ndarray, dt: float) -> np.ndarray:
        """Add one held step from ``v0`` [m/s] at ``a`` [m/s²] for ``dt`` [s]; returns the
        loss so far [kJ]."""
        self.loss += step_losses(self.power, v0, a, dt)
        return self.loss
