"""One shuttle as every generator sees it (:class:`Hit`: its estimates over time) and the
interception logic of its window as a value (:class:`HitSchedule`: the command the rally's loop
follows, the latest estimate until the hit, then home)."""

from __future__ import annotations

import bisect
import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from eomotion.core.axis import Axis


@dataclass(frozen=True)
class Hit:
    """One shuttle, as every generator sees it. Times are absolute, from the rally's start [s].

    Attributes
    ----------
    index, kind : int, str
    t_launch, t_hit : float
        The opponent's shot and the true crossing of the robot's plane.
    y_true : float
        True interception point [m].
    est_t, est_y, est_t_hit : ndarray
        Frame times of the estimates, estimated interception point and time.
    t_next : float
        When the next shot is played (end of this cycle).
    """

    index: int
    kind: str
    t_launch: float
    t_hit: float
    y_true: float
    est_t: np.ndarray
    est_y: np.ndarray
    est_t_hit: np.ndarray
    t_next: float

    @property
    def y_final(self) -> float:
        """The final interception reference: the last estimate before the hit [m]."""
        before = np.flatnonzero(self.est_t < self.t_hit)
        return float(self.est_y[before[-1]]) if before.size else float(self.est_y[0])

    def oracle(self) -> Hit:
        """The hit as an oracle sees it: at every frame of the estimates, the final
        interception reference (:attr:`y_final`, what the hit is scored against) and the
        true hit time. What the oracle is told is what the rally's lower bound assumes known
        (``docs/rally.md``): the difference to a run on the estimates is the price of not
        knowing the future."""
        n = self.est_t.size
        return dataclasses.replace(self, est_y=np.full(n, self.y_final),
                                   est_t_hit=np.full(n, self.t_hit))


@dataclass(frozen=True)
class HitSchedule:
    """The interception logic of one hit's window, as a value: the latest estimate until the
    hit, then home. ``schedule(t) -> (target [m], time to go [s])`` with ``t`` from the first
    estimate [s] (a :data:`eomotion.loop.sim.Command`); the same ``t`` gives the same command,
    whatever was asked before.

    Attributes
    ----------
    est_t, est_y, est_t_hit : tuple of float
        Times of the estimates [s], the estimated interception positions [m] and times [s].
    t_hit : float
        The shuttle's true interception time [s].
    home, homing : float
        Home position [m] and the time allowed to get there after the hit [s].
    ymax : float
        The stroke: estimates outside it are clipped to it [m].
    """

    est_t: tuple[float, ...]
    est_y: tuple[float, ...]
    est_t_hit: tuple[float, ...]
    t_hit: float
    home: float
    homing: float
    ymax: float

    @classmethod
    def of(cls, hit: Hit, axis: Axis, home: float, homing: float) -> HitSchedule:
        """The schedule of ``hit``."""
        return cls(tuple(hit.est_t.tolist()), tuple(hit.est_y.tolist()),
                   tuple(hit.est_t_hit.tolist()), hit.t_hit, home, homing, axis.ymax)

    def __call__(self, t_rel: float) -> tuple[float, float | None]:
        t = self.est_t[0] + t_rel
        if t >= self.t_hit:
            return self.home, max(self.t_hit + self.homing - t, 0.0)
        i = max(0, bisect.bisect_right(self.est_t, t + 1e-9) - 1)  # the latest estimate
        y = min(max(self.est_y[i], -self.ymax), self.ymax)
        return y, max(self.est_t_hit[i] - t, 0.0)
