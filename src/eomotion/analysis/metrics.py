"""Summary figures of one simulated point-to-point motion."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from eomotion.core.axis import ARRIVAL_TOL, Axis
from eomotion.loop.sim import Trace

_REL = 1e-9  # relative slack on the limit checks (floating point only)
VIBRATION_WINDOW_S = 0.5
"""Window after the motion is done (arrival, or the deadline if later) over which residual
vibration is measured [s]."""


@dataclass(frozen=True)
class MoveMetrics:
    """What a user reads off a move.

    Attributes
    ----------
    energy_kJ : ∫P dt over the window [kJ], standby included
    loss_kJ : ∫(P − c0) dt [kJ]
    window_s : simulated window [s]
    arrival_s : first time the plant is within 1 mm of the target and stays there [s];
        None if it is not there at the end of the window
    error_at_deadline_m : |y − target| at the deadline [m]; None without a deadline
    peak_velocity : max |v| of the plant [m/s]
    peak_acceleration : max |a| of the plant [m/s²]
    limits_ok : plant position, velocity and acceleration (a force-limited plant: the drive's
        force per mass) within the axis limits
    peak_jerk : max |Δu_ff|/dt of the feed-forward at the loop rate [m/s³] (of a jerk-limited
        reference at most its ĵ; of a held-acceleration reference the steps divided by dt)
    residual_vibration_m : peak-to-peak deviation [m] of the position of interest from the
        target over the :data:`VIBRATION_WINDOW_S` from the moment the motion is done: arrival,
        or the deadline if it comes later (a late move is measured from its arrival, not while
        it still travels; the window's end if shorter); from the deadline if it never arrives;
        None without a deadline and no arrival
    final_error_m : |y − target| at the window's end [m]
    """

    energy_kJ: float
    loss_kJ: float
    window_s: float
    arrival_s: float | None
    error_at_deadline_m: float | None
    peak_velocity: float
    peak_acceleration: float
    limits_ok: bool
    peak_jerk: float = 0.0
    residual_vibration_m: float | None = None
    final_error_m: float = 0.0

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return asdict(self)


def arrival_time(trace: Trace, target: float, tol: float = ARRIVAL_TOL) -> float | None:
    """First time [s] after which ``|y − target| <= tol`` holds to the end; None if never."""
    outside = np.flatnonzero(np.abs(trace.y - target) > tol)
    if outside.size == 0:
        return float(trace.t[0])
    last = outside[-1]
    if last == trace.t.size - 1:
        return None
    return float(trace.t[last + 1])


def move_metrics(trace: Trace, axis: Axis, target: float, deadline: float | None, *,
                 force_limited: bool = False) -> MoveMetrics:
    """Summarise a fixed-target move.

    ``force_limited``: the plant's â bounds the drive's force per mass (``trace.u``), not the
    motor's acceleration — a two-mass plant, whose motor accelerates past â as its spring
    pulls."""
    arrival = arrival_time(trace, target)
    peak_v = float(np.max(np.abs(trace.v)))
    peak_a = float(np.max(np.abs(trace.a)))
    ok = (
        peak_v <= axis.vmax * (1 + _REL)
        and (float(np.max(np.abs(trace.u))) if force_limited else peak_a)
        <= axis.amax * (1 + _REL)
        and float(np.max(np.abs(trace.y))) <= axis.ymax * (1 + _REL)
    )
    error = None
    if deadline is not None:
        k = min(int(round(deadline / trace.dt)), trace.t.size - 1)
        error = float(abs(trace.y[k] - target))
    # from the moment the motion is done: a late arrival's own travel is no vibration
    start = deadline if arrival is None else arrival if deadline is None \
        else max(deadline, arrival)
    vibration = None
    if start is not None:
        k0 = min(int(round(start / trace.dt)), trace.t.size - 1)
        k1 = min(int(round((start + VIBRATION_WINDOW_S) / trace.dt)), trace.t.size - 1)
        seg = trace.y[k0:k1 + 1] - target
        vibration = float(seg.max() - seg.min())
    jerk = float(np.max(np.abs(np.diff(trace.u_ff)))) / trace.dt if trace.t.size > 1 else 0.0
    return MoveMetrics(
        energy_kJ=trace.energy_kJ,
        loss_kJ=trace.loss_kJ,
        window_s=float(trace.t[-1] - trace.t[0]),
        arrival_s=arrival,
        error_at_deadline_m=error,
        peak_velocity=peak_v,
        peak_acceleration=peak_a,
        limits_ok=bool(ok),
        peak_jerk=jerk,
        residual_vibration_m=vibration,
        final_error_m=float(abs(trace.y[-1] - target)),
    )
