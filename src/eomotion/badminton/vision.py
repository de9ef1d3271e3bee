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

**Regimes** (:data:`REGIMES`, :class:`VisionRegime`). ``default`` is the above. ``paper``
follows the paper's description of its vision (Sect. 2.1: the trajectory "is known with a
large uncertainty immediately after the human player has hit the shuttlecock", the estimates
"can change drastically during the motion"): the shuttle is tracked from the opponent's racket
on (seen within 12 m) and estimates are published from the fifth frame, without waiting for
them to settle; cameras and filter are the default's. ``poor`` goes beyond it: 2.5 times the
stereo noise, and a filter whose drag model is off by up to ±10 % per flight (so its
predictions are still moving late in the flight), with the process noise raised to 1 m/s² to
keep it consistent. The reasoning and the measured effect are in ``docs/rally.md``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from eomotion.badminton.shuttle import TERMINAL_SPEED, G, fly
from eomotion.core.errors import InputError, InputTypeError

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
class VisionRegime:
    """What the cameras see and when the filter publishes.

    Parameters
    ----------
    name : str
        The regime's name (a key of :data:`REGIMES`).
    x_view : float
        Distance from the robot's plane within which the shuttle is seen [m], in (0, 20].
    noise_base, noise_per_m : float
        Stereo noise per axis: standard deviation ``noise_base + noise_per_m·range`` [m],
        [m/m]; each in [0, 0.1], not both 0.
    publish_sigma : float
        The first estimate is published once the predicted interception point's standard
        deviation is below this [m], in (0, inf]; inf publishes from the fifth frame on.
    drag_error : float
        Half-width of the filter's relative error on the terminal speed ``U∞`` [-], in
        [0, 0.5]: per flight the filter assumes ``U∞·(1 + δ)``, δ uniform in ±drag_error
        (a real shuttle's drag differs from the model's; the prediction of a wrong model
        converges only as the remaining flight shortens). 0: the filter's model is the
        flight's.
    accel_noise : float
        The filter's process noise on the acceleration [m/s²], in (0, 100]: how much it
        distrusts its own flight model (a filter whose model may be wrong needs more).
    """

    name: str
    x_view: float = X_VIEW
    noise_base: float = NOISE_BASE
    noise_per_m: float = NOISE_PER_M
    publish_sigma: float = PUBLISH_SIGMA
    drag_error: float = 0.0
    accel_noise: float = ACCEL_NOISE

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InputTypeError("name", f"must be a non-empty str, got {self.name!r}")
        for key, hi in (("x_view", 20.0), ("noise_base", 0.1), ("noise_per_m", 0.1),
                        ("drag_error", 0.5), ("accel_noise", 100.0)):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputTypeError(key, f"must be a number, got {type(value).__name__} {value!r}")
            strict = key in ("x_view", "accel_noise")
            if not 0.0 <= value <= hi or (strict and value == 0.0):
                raise InputError(key, f"must be in {'(0' if strict else '[0'}, {hi}], got "
                                      f"{value!r}")
        if self.noise_base == 0.0 and self.noise_per_m == 0.0:
            raise InputError("noise_base", "and noise_per_m must not both be 0 (the filter needs "
                                           "a measurement noise)")
        ps = self.publish_sigma
        if isinstance(ps, bool) or not isinstance(ps, (int, float)):
            raise InputTypeError("publish_sigma", (
                f"must be a number, got {type(ps).__name__} {ps!r}"))
        if not ps > 0.0:
            raise InputError("publish_sigma", f"must be in (0, inf] [m], got {ps!r}")


REGIMES = {
    "default": VisionRegime("default"),
    "paper": VisionRegime("paper", x_view=12.0, publish_sigma=math.inf),
    "poor": VisionRegime("poor", x_view=12.0, noise_base=0.005, noise_per_m=0.005,
                         publish_sigma=math.inf, drag_error=0.1, accel_noise=1.0),
}
"""The vision regimes by name: ``default`` (benign, as calibrated), ``paper`` (estimates from
the opponent's hit on, as the paper describes them) and ``poor`` (beyond it)."""


def regime(name: str | VisionRegime) -> VisionRegime:
    """The regime of a name (or the regime itself); ``ValueError`` naming the allowed ones."""
    if isinstance(name, VisionRegime):
        return name
    if not isinstance(name, str) or name not in REGIMES:
        raise InputError("vision", f"must be one of {', '.join(REGIMES)}, got {name!r}")
    return REGIMES[name]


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


def measure(state0: np.ndarray, t_cross: float, rng: np.random.Generator,
            vision: VisionRegime = REGIMES["default"]) -> tuple[np.ndarray, np.ndarray]:
    """Noisy frames of a flight while it is in view and before it reaches the plane."""
    frames = np.arange(0.0, t_cross, FRAME_DT)
    sol = fly(state0, t_cross + FRAME_DT)
    pos = sol.sol(frames)[:3].T
    seen = (pos[:, 0] <= vision.x_view) & (pos[:, 2] <= Z_VIEW)
    # in view from the first frame that is, for good (a clear may dip in and out at the top)
    first = int(np.argmax(seen)) if seen.any() else frames.size
    seen = np.arange(frames.size) >= first
    frames, pos = frames[seen], pos[seen]
    rng_ = np.linalg.norm(pos - CAMERA, axis=1)
    sigma = vision.noise_base + vision.noise_per_m * rng_
    return frames, pos + rng.normal(0.0, 1.0, pos.shape) * sigma[:, None]


def _acc(vx: float, vy: float, vz: float, k: float) -> tuple[float, float, float]:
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


def estimate(frames: np.ndarray, meas: np.ndarray, *, u_inf: float = TERMINAL_SPEED,
             vision: VisionRegime = REGIMES["default"]) -> Estimates:
    """Run the EKF over the frames and publish an interception estimate per frame."""
    k = G / (u_inf * u_inf)
    n = frames.size
    ts: list[float] = []
    ys: list[float] = []
    ths: list[float] = []
    if n < 3:
        return Estimates(np.zeros(0), np.zeros(0), np.zeros(0))
    sig = vision.noise_base + vision.noise_per_m * np.linalg.norm(meas - CAMERA, axis=1)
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
        p = phi @ p @ phi.T + q * vision.accel_noise**2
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
                if var > vision.publish_sigma**2:
                    pred = None
            if pred is not None:
                ts.append(frames[i])
                ys.append(pred[1])
                ths.append(frames[i] + pred[0])
    return Estimates(np.array(ts), np.array(ys), np.array(ths))
