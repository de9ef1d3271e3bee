"""The linear axis: its limits and the double-integrator model (Eq. 1, 2, 11-12 of the paper).

States are ordered as in the paper, ``x = (v, y)``: velocity first, then position. The input is
the acceleration ``u`` [m/s²].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from eomotion import _checks


@dataclass(frozen=True)
class Axis:
    """Limits of a linear servo axis modelled as a double integrator.

    Parameters
    ----------
    amax : float
        Acceleration limit â [m/s²], symmetric. Default 30 (the badminton robot).
    vmax : float
        Velocity limit v̂ [m/s], symmetric. Default 3.
    ymax : float
        Stroke limit ŷ [m]: positions lie in [-ymax, ymax]. Default 1.9.
    """

    amax: float = 30.0
    vmax: float = 3.0
    ymax: float = 1.9

    def __post_init__(self) -> None:
        for name in ("amax", "vmax", "ymax"):
            object.__setattr__(self, name, _checks.positive(name, getattr(self, name)))

    # -- the model ---------------------------------------------------------------------------

    @staticmethod
    def continuous() -> tuple[np.ndarray, np.ndarray]:
        """Continuous-time model ``ẋ = A x + B u`` with ``x = (v, y)`` (Eq. 1).

        Returns
        -------
        A : ndarray, shape (2, 2)
        B : ndarray, shape (2,)
        """
        return np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([1.0, 0.0])

    @classmethod
    def discrete(cls, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Zero-order-hold discretisation for a step ``dt`` [s] (Eq. 2).

        Computed by :func:`scipy.signal.cont2discrete`; at ``dt = 0.01`` this gives
        ``A = [[1, 0], [0.01, 1]]`` and ``B = [0.01, 5e-5]``.
        """
        from scipy.signal import cont2discrete  # on use: keeps ``import eomotion`` light

        dt = _checks.positive("dt", dt)
        a, b = cls.continuous()
        ad, bd, *_ = cont2discrete((a, b[:, None], np.eye(2), np.zeros((2, 1))), dt, method="zoh")
        return np.asarray(ad), np.asarray(bd[:, 0])

    @classmethod
    def blocked(cls, ts: float, blocks: np.ndarray | list[int]) -> tuple[np.ndarray, np.ndarray]:
        """Blocked model of Eq. 11-12: block ``k`` lasts ``blocks[k]·ts`` with its input held.

        ``A_k = A^{b_k}`` and ``B_k = Σ_{i<b_k} A^i B`` with ``(A, B)`` the ZOH model at ``ts``.

        Parameters
        ----------
        ts : float
            Base sample time [s].
        blocks : sequence of int
            Block lengths ``b_k >= 1`` [samples].

        Returns
        -------
        A : ndarray, shape (n, 2, 2)
        B : ndarray, shape (n, 2)
        """
        b = np.asarray(blocks)
        if b.ndim != 1 or b.size == 0 or not np.issubdtype(b.dtype, np.integer) or np.any(b < 1):
            raise ValueError(
                f"blocks must be a non-empty sequence of integers >= 1, got {blocks!r}")
        a1, b1 = cls.discrete(ts)
        a_out = np.empty((b.size, 2, 2))
        b_out = np.empty((b.size, 2))
        for k, n in enumerate(b.tolist()):
            ak = np.eye(2)
            bk = np.zeros(2)
            for _ in range(n):
                bk = bk + ak @ b1
                ak = ak @ a1
            a_out[k], b_out[k] = ak, bk
        return a_out, b_out

    # -- analytic time-optimal motion --------------------------------------------------------

    def min_time(self, y0: float, v0: float, target: float) -> float:
        """Least time [s] to reach ``target`` at rest from ``(y0, v0)`` under â and v̂.

        The bang-(coast-)bang solution of the double integrator; when the axis cannot stop
        before the target it brakes to rest first and comes back. The stroke limit is not
        considered.
        """
        y0 = _checks.finite("y0", y0)
        v0 = _checks.within("v0", v0, -self.vmax, self.vmax, "m/s")
        target = _checks.finite("target", target)
        a, vm = self.amax, self.vmax
        d = target - y0
        if d < 0.0:  # mirror so that the target lies ahead (d >= 0)
            d, v0 = -d, -v0
        stop = v0 * abs(v0) / (2.0 * a)  # signed stopping distance
        if d < stop:  # overshoot unavoidable: brake to rest, then come back
            return v0 / a + self._rest_to_rest(stop - d)
        vp = math.sqrt((2.0 * a * d + v0 * v0) / 2.0)
        if vp <= vm:
            return (vp - v0) / a + vp / a
        cruise = d - (2.0 * vm * vm - v0 * v0) / (2.0 * a)
        return (vm - v0) / a + vm / a + cruise / vm

    def _rest_to_rest(self, d: float) -> float:
        a, vm = self.amax, self.vmax
        if a * d <= vm * vm:
            return 2.0 * math.sqrt(d / a)
        return d / vm + vm / a
