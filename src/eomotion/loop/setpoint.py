"""The generator's setpoint between its steps, at the loop rate (:func:`setpoint_hold`).

A generator steps every ``n_sub`` loop periods; in between, its held input is integrated by
its own model, so that the loop's reference is exact and smooth:

- the rigid axis in closed form from the step's start, ``y(τ) = y_b + (v_b + a·τ/2)·τ``,
  ``v(τ) = v_b + a·τ`` (the acceleration held *between the two integrators*);
- any model (and the rigid axis in a loop with a model on either side, see
  :mod:`eomotion.loop.plant`) by its exact zero-order hold at the loop period,
  ``x ← Ad x + Bd u``, restarted from the generator's own state at each of its steps.

The feed-forward of a loop period is the planned force per mass: the held input of a
force-driven model, the mean acceleration over the period of a jerk-limited one.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from eomotion.core.models import AxisModel
from eomotion.generators.base import Setpoint


class SetpointHold(Protocol):
    """The loop's reference between a generator's steps (made by :func:`setpoint_hold`)."""

    def start(self, previous: Setpoint | None, sp: Setpoint) -> None:
        """A generator step: ``sp`` is held from now, from the end of ``previous`` (None at
        the first step: from the start state)."""

    def at(self, j: int) -> tuple[float, float, float, float]:
        """Loop period ``j`` of the held step (called for ``j = 0, 1, …`` in turn):
        reference position of interest [m], velocity [m/s], feed-forward [m/s²] and the motor
        position [m] the tracking loop follows, at the period's start."""

    def end(self, j: int, sp: Setpoint, whole: bool) -> tuple[float, float]:
        """Reference position [m] and velocity [m/s] after period ``j`` of ``sp`` (the last
        loop period; ``whole``: it ended the generator's step)."""


def setpoint_hold(model: AxisModel, dt: float, y0: float, v0: float, *,
                  closed_form: bool = True) -> SetpointHold:
    """The reference of a generator planning on ``model`` at loop period ``dt`` [s], from
    ``(y0, v0)``; ``closed_form`` (default) lets the rigid axis use its closed form."""
    if model.is_rigid and closed_form:
        return _RigidHold(dt, y0, v0)
    return _ModelHold(model, dt, y0, v0)


class _RigidHold:
    """The rigid axis' setpoint in closed form from the start of the generator's step."""

    def __init__(self, dt: float, y0: float, v0: float) -> None:
        self.dt, self.yb, self.vb, self.a = dt, y0, v0, 0.0

    def start(self, previous: Setpoint | None, sp: Setpoint) -> None:
        if previous is not None:
            self.yb, self.vb = previous.y, previous.v
        self.a = sp.a

    def at(self, j: int) -> tuple[float, float, float, float]:
        tau = j * self.dt
        a = self.a
        y = self.yb + (self.vb + 0.5 * a * tau) * tau
        return y, self.vb + a * tau, a, y

    def end(self, j: int, sp: Setpoint, whole: bool) -> tuple[float, float]:
        if whole:
            return sp.y, sp.v
        tau = (j + 1) * self.dt
        return self.yb + (self.vb + 0.5 * self.a * tau) * tau, self.vb + self.a * tau


class _ModelHold:
    """A model's setpoint: its exact ZOH at the loop period from the generator's state."""

    def __init__(self, model: AxisModel, dt: float, y0: float, v0: float) -> None:
        self.m, self.dt = model, dt
        self.generic = not model.is_rigid
        self.jerk = self.generic and model.acceleration is not None
        self.ad, self.bd = model.discrete(dt)
        self.x = model.state(y0, v0)
        self.held = 0.0

    def start(self, previous: Setpoint | None, sp: Setpoint) -> None:
        if previous is not None:  # the step starts from the generator's own state
            self.x = np.array(previous.state) if self.generic else np.array(
                [previous.y, previous.v])
        self.held = sp.u if self.generic else sp.a

    def at(self, j: int) -> tuple[float, float, float, float]:
        m, x = self.m, self.x
        x_next = self.ad @ x + self.bd * self.held
        ff = (x_next[m.velocity] - x[m.velocity]) / self.dt if self.jerk else self.held
        self.x = x_next
        return x[m.position], x[m.velocity], ff, x[m.motor_position]

    def end(self, j: int, sp: Setpoint, whole: bool) -> tuple[float, float]:
        return self.x[self.m.position], self.x[self.m.velocity]
