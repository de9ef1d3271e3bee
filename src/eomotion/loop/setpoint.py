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

    def start(self, previous: Setpoint | None, sp: Setpoint) -> tuple[float, float]:
        """A generator step: ``sp`` is held from now, from the end of ``previous`` (None at
        the first step: from the start state); its first loop period (as :meth:`at`)."""

    def at(self, j: int) -> tuple[float, float]:
        """Loop period ``j >= 1`` of the held step (called for ``j = 1, 2, …`` in turn): the
        feed-forward [m/s²] and the motor position [m] the tracking loop follows."""

    def end(self, j: int, whole: bool) -> None:
        """The last loop period was ``j`` of the last step (``whole``: it ended the step)."""

    def setpoints(self) -> list[Setpoint]:
        """The generator's setpoints so far."""

    def arrays(self, steps: int, n_sub: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference at every loop instant of the ``steps`` periods, the end's included:
        position of interest [m], velocity [m/s] and the feed-forward held over each period
        [m/s²] (its last entry repeats the one before); ``n_sub`` loop periods per generator
        step."""


def setpoint_hold(model: AxisModel, dt: float, y0: float, v0: float, *,
                  closed_form: bool = True) -> SetpointHold:
    """The reference of a generator planning on ``model`` at loop period ``dt`` [s] from
    ``(y0, v0)``; ``closed_form`` (default) lets the rigid axis use its closed form."""
    if model.is_rigid and closed_form:
        return _RigidHold(dt, y0, v0)
    return _ModelHold(model, dt, y0, v0)


class _RigidHold:
    """The rigid axis' setpoint in closed form from the start of the generator's step (its
    state in closures: the loop's fast path). The loop periods' samples are not recorded one
    by one: :meth:`arrays` evaluates the same closed form over all of them at the end."""

    def __init__(self, dt: float, y0: float, v0: float) -> None:
        self.dt, self.y0, self.v0 = dt, y0, v0
        self.sps: list[Setpoint] = []
        self.final = (y0, v0)
        yb, vb, acc = y0, v0, 0.0
        sp_add = self.sps.append

        def start(previous: Setpoint | None, sp: Setpoint) -> tuple[float, float]:
            nonlocal yb, vb, acc
            if previous is not None:
                yb, vb = previous.y, previous.v
            acc = sp.a
            sp_add(sp)
            return acc, yb + (vb + 0.5 * acc * 0.0) * 0.0  # τ = 0, as at(0) would

        def at(j: int) -> tuple[float, float]:
            tau = j * dt
            return acc, yb + (vb + 0.5 * acc * tau) * tau

        def end(j: int, whole: bool) -> None:
            if whole:
                self.final = (self.sps[-1].y, self.sps[-1].v)
            else:
                tau = (j + 1) * dt
                self.final = (yb + (vb + 0.5 * acc * tau) * tau, vb + acc * tau)

        self.start, self.at, self.end = start, at, end

    def setpoints(self) -> list[Setpoint]:
        return self.sps

    def arrays(self, steps: int, n_sub: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        sps = self.sps
        a = np.array([s.a for s in sps])
        yb = np.array([self.y0] + [s.y for s in sps[:-1]])
        vb = np.array([self.v0] + [s.v for s in sps[:-1]])
        k = np.arange(steps)
        g, tau = k // n_sub, (k % n_sub) * self.dt
        ag, vg = a[g], vb[g]
        y = yb[g] + (vg + 0.5 * ag * tau) * tau  # the order of at()'s operations
        v = vg + ag * tau
        return (np.append(y, self.final[0]), np.append(v, self.final[1]),
                np.append(ag, ag[-1]))


class _ModelHold:
    """A model's setpoint: its exact ZOH at the loop period from the generator's state (its
    state in closures, like the rigid axis')."""

    def __init__(self, model: AxisModel, dt: float, y0: float, v0: float) -> None:
        generic = not model.is_rigid
        jerk = generic and model.acceleration is not None
        ad, bd = model.discrete(dt)
        ip, iv, im = model.position, model.velocity, model.motor_position
        x, held = model.state(y0, v0), 0.0
        xl = x.tolist()  # the state as floats: read faster than the array's items
        self.y: list[float] = []
        self.v: list[float] = []
        self.ff: list[float] = []
        self.sps: list[Setpoint] = []
        y_add, v_add, ff_add, sp_add = self.y.append, self.v.append, self.ff.append, \
            self.sps.append

        def start(previous: Setpoint | None, sp: Setpoint) -> tuple[float, float]:
            nonlocal x, xl, held
            if previous is not None:  # the step starts from the generator's own state
                x = np.array(previous.state) if generic else np.array([previous.y, previous.v])
                xl = x.tolist()
            held = sp.u if generic else sp.a
            sp_add(sp)
            return at(0)

        def at(j: int) -> tuple[float, float]:
            nonlocal x, xl
            x_prev = xl
            x = ad @ x + bd * held
            xl = x.tolist()
            ff = (xl[iv] - x_prev[iv]) / dt if jerk else held
            y_add(x_prev[ip])
            v_add(x_prev[iv])
            ff_add(ff)
            return ff, x_prev[im]

        def end(j: int, whole: bool) -> None:
            y_add(xl[ip])
            v_add(xl[iv])
            ff_add(self.ff[-1])

        self.start, self.at, self.end = start, at, end

    def setpoints(self) -> list[Setpoint]:
        return self.sps

    def arrays(self, steps: int, n_sub: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.array(self.y), np.array(self.v), np.array(self.ff)
