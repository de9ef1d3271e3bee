"""Stereo vision of the shuttle and the interception estimate.

**Measurements.** The cameras stand behind the robot, at ``(−1, 0, 2.5)`` m, and see the
shuttle once it is within ``X_VIEW`` = 6.5 m of the robot's plane (about a metre past the
net) and below ``Z_VIEW`` = 5 m (their vertical field of view: a high clear is seen only as it
comes down), at 100 Hz. Each frame reports its position with independent Gaussian noise per
axis of ``0.002 m + 0.002·range``: stereo error growing with distance (1.6 cm at 7 m, a few mm
near the robot).

**Estimator.** An extended Kalman filter on the drag model: state ``(x, y, z, vx, vy, vz)``,
propagated frame to frame by one RK4 step of the flight ODE with a first-order covariance
transition, process noise of 0.05 m/s² on the acceleration (the filter's model is the flight
model; a little noise keeps it from locking), started from the first three frames (position
and central-difference velocity). From the fifth frame, once the predicted interception
point's standard deviation (first order, ``y + v_y·T``) is below ``PUBLISH_SIGMA`` = 10 cm,
every frame publishes an estimate: the filtered state flown forward (RK4, 10 ms steps) to the
robot's plane gives the interception point ``y`` and time. Early estimates are off by
centimetres to decimetres; they converge as the shuttle approaches and the noise shrinks.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from eomotion.badminton.shuttle import TERMINAL_SPEED, G, fly

FRAME_DT = 0.01
"""Frame period [s] (100 Hz)."""
X_VIEW = 6.5
"""Distance from the robot's plane within which the cameras see the shuttle [m]."""
Z_VIEW = 5.0
"""Height below which the cameras see the shuttle [m]."""
CAMERA = np.array([-1.0, 0.0, 2.5])
NOISE_BASE, NOISE_PER_M = 0.002, 0.002
FIRST_ESTIMATE_FRAME = 5
ACCEL_NOISE = 0.05
PUBLISH_SIGMA = 0.10
"""An estimate is published once the predicted interception point's standard deviation is below
this [m] (and from then on every frame)."""


@dataclass(frozen=True)
class Estimates:
    """The interception estimates of one flight, one per frame once the filter runs.

    Attributes
    ----------
    t : ndarray
        Frame times, after launch [s].
    y : ndarray
        Estimated interception point [m].
    t_hit : ndarray
        Estimated interception time, after launch [s].
    """

    t: np.ndarray
    y: np.ndarray
    t_hit: np.ndarray


def measure(state0: np.ndarray, t_cross: float, rng: np.random.Generator
            ) -> tuple[np.ndarray, np.ndarray]:
    """Noisy frames of a flight while it is in view and before it reaches the plane."""
    frames = np.arange(0.0, t_cross, FRAME_DT)
    sol = fly(state0, t_cross + FRAME_DT)
    pos = sol.sol(frames)[:3].T
    seen = (pos[:, 0] <= X_VIEW) & (pos[:, 2] <= Z_VIEW)
    # in view from the first frame that is, for good (a clear may dip in and out at the top)
    first = int(np.argmax(seen)) if seen.any() else frames.size
    seen = np.arange(frames.size) >= first
    frames, pos = frames[seen], pos[seen]
    rng_ = np.linalg.norm(pos - CAMERA, axis=1)
    sigma = NOISE_BASE + NOISE_PER_M * rng_
    return frames, pos + rng.normal(0.0, 1.0, pos.shape) * sigma[:, None]


def _acc(vx, vy, vz, k):
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    return -k * s * vx, -k * s * vy, -k * s * vz - G


def _rk4(s: Iterable[float], h: float, k: float) -> list[float]:
    """One RK4 step of the drag flight for the state ``s = (x, y, z, vx, vy, vz)``."""
    x, y, z, vx, vy, vz = (float(e) for e in s)
    a1 = _acc(vx, vy, vz, k)
    b = (vx + 0.5 * h * a1[0], vy + 0.5 * h * a1[1], vz + 0.5 * h * a1[2])
    a2 = _acc(*b, k)
    c = (vx + 0.5 * h * a2[0], vy + 0.5 * h * a2[1], vz + 0.5 * h * a2[2])
    a3 = _acc(*c, k)
    d = (vx + h * a3[0], vy + h * a3[1], vz + h * a3[2])
    a4 = _acc(*d, k)
    x += h / 6 * (vx + 2 * b[0] + 2 * c[0] + d[0])
    y += h / 6 * (vy + 2 * b[1] + 2 * c[1] + d[1])
    z += h / 6 * (vz + 2 * b[2] + 2 * c[2] + d[2])
    vx += h / 6 * (a1[0] + 2 * a2[0] + 2 * a3[0] + a4[0])
    vy += h / 6 * (a1[1] + 2 * a2[1] + 2 * a3[1] + a4[1])
    vz += h / 6 * (a1[2] + 2 * a2[2] + 2 * a3[2] + a4[2])
    return [x, y, z, vx, vy, vz]


def predict_crossing(state: np.ndarray, *, h: float = 0.01, t_max: float = 3.0,
                     u_inf: float = TERMINAL_SPEED) -> tuple[float, float] | None:
    """Fly a state forward to ``x = 0``: ``(time from now, y)``, or None (floor or too far)."""
    k = G / (u_inf * u_inf)
    s = [float(v) for v in state]
    if s[0] <= 0.0:
        return 0.0, s[1]
    t = 0.0
    while t < t_max:
        n = _rk4(s, h, k)
        if n[0] <= 0.0:
            w = s[0] / (s[0] - n[0])  # linear interpolation inside the step
            return t + w * h, s[1] + w * (n[1] - s[1])
        if n[2] < 0.0:
            return None
        s, t = n, t + h
    return None


def estimate(frames: np.ndarray, meas: np.ndarray, *, u_inf: float = TERMINAL_SPEED
             ) -> Estimates:
    """Run the EKF over the frames and publish an interception estimate per frame."""
    k = G / (u_inf * u_inf)
    n = frames.size
    ts: list[float] = []
    ys: list[float] = []
    ths: list[float] = []
    if n < 3:
        return Estimates(np.zeros(0), np.zeros(0), np.zeros(0))
    sig = NOISE_BASE + NOISE_PER_M * np.linalg.norm(meas - CAMERA, axis=1)
    x = np.concatenate([meas[2], (meas[2] - meas[0]) / (frames[2] - frames[0])])
    p = np.diag(np.concatenate([np.full(3, sig[2] ** 2),
                                np.full(3, 2 * (sig[2] / (frames[2] - frames[0])) ** 2)]))
    h_mat = np.hstack([np.eye(3), np.zeros((3, 3))])
    for i in range(3, n):
        dt = frames[i] - frames[i - 1]
        # predict
        v = x[3:]
        speed = float(np.linalg.norm(v))
        jac_v = -k * (speed * np.eye(3) + np.outer(v, v) / max(speed, 1e-9))
        f = np.zeros((6, 6))
        f[:3, 3:] = np.eye(3)
        f[3:, 3:] = jac_v
        phi = np.eye(6) + f * dt + 0.5 * (f @ f) * dt * dt
        x = np.array(_rk4(x, dt, k))
        q = np.zeros((6, 6))
        q[:3, :3] = np.eye(3) * dt**4 / 4
        q[:3, 3:] = q[3:, :3] = np.eye(3) * dt**3 / 2
        q[3:, 3:] = np.eye(3) * dt**2
        p = phi @ p @ phi.T + q * ACCEL_NOISE**2
        # update
        r = np.eye(3) * sig[i] ** 2
        s_mat = p[:3, :3] + r
        gain = p[:, :3] @ np.linalg.inv(s_mat)
        x = x + gain @ (meas[i] - x[:3])
        p = (np.eye(6) - gain @ h_mat) @ p
        if i + 1 >= FIRST_ESTIMATE_FRAME:
            pred = predict_crossing(x, u_inf=u_inf)
            if pred is not None and not ts:
                # first estimate only once it is usable: σ of y + vy·T (first order)
                t_rem = pred[0]
                var = p[1, 1] + 2 * t_rem * p[1, 4] + t_rem * t_rem * p[4, 4]
                if var > PUBLISH_SIGMA**2:
                    pred = None
            if pred is not None:
                ts.append(frames[i])
                ys.append(pred[1])
                ths.append(frames[i] + pred[0])
    return Estimates(np.array(ts), np.array(ys), np.array(ths))
