"""The identified power model of the axis (Eq. 4) and the exact energy of a motion.

``P(v, a) = c0 + c1·v² + c2·a·v + c3·a²``

Units: the paper's Table 1 lists c0..c3 as W, W s²/m², W s³/m², W s⁴/m², but its energies
(Table 3, Fig. 2) are in kJ and its power peaks near 6 kW; the only consistent reading is
**P in kW**, so every energy in eomotion is in **kJ**.

Energies are integrated exactly for piecewise-constant acceleration: over a step of length
``dt`` with acceleration ``u`` from velocity ``v0`` to ``v1 = v0 + u·dt``

``∫ P dt = dt·[c0 + c1 (v0² + v0 v1 + v1²)/3 + c2 u (v0 + v1)/2 + c3 u²]``.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from eomotion.core import _checks
from eomotion.core._io import read_json, write_json
from eomotion.core.errors import InputError

_KIND = "eomotion.PowerModel"
_VERSION = 1
COEFF_MAX = 1e3
"""Largest magnitude of a coefficient in its unit (kW, kW s²/m², …): 10⁴ times Table 1's
standby and far above any servo axis; beyond it the energies and the QPs of EOMPC lose their
numerical range (c3 = 1e308 overflows)."""


@dataclass(frozen=True)
class PowerModel:
    """Electrical power of the axis as a function of velocity and acceleration (Eq. 4).

    Parameters
    ----------
    c0 : float
        Standby power [kW]. In [0, 1e3].
    c1 : float
        Velocity-squared coefficient [kW s²/m²] (viscous and iron losses). In [0, 1e3].
    c2 : float
        Mechanical-power coefficient [kW s³/m²] (the ``a·v`` term). In [-1e3, 1e3].
    c3 : float
        Acceleration-squared coefficient [kW s⁴/m²] (copper loss). In [0, 1e3].

    Notes
    -----
    A real number is required (``TypeError`` otherwise, bools and strings included); a value
    outside its range raises ``ValueError`` naming the coefficient (:data:`COEFF_MAX`).
    """

    c0: float
    c1: float
    c2: float
    c3: float

    def __post_init__(self) -> None:
        units = {"c0": "kW", "c1": "kW s²/m²", "c2": "kW s³/m²", "c3": "kW s⁴/m²"}
        for name in ("c0", "c1", "c2", "c3"):
            lo = -COEFF_MAX if name == "c2" else 0.0
            object.__setattr__(self, name, _checks.within(name, getattr(self, name), lo,
                                                          COEFF_MAX, units[name]))

    def check_spends(self, source: str = "the power model") -> PowerModel:
        """Return ``self`` if some motion or standby costs energy, else raise ``ValueError``.

        With ``c0 = c1 = c3 = 0`` every rest-to-rest motion costs nothing (``c2`` integrates
        to the kinetic-energy difference), so savings and gaps to a bound are 0/0: the rally
        and the tuning refuse such a model up front. ``source`` names it in the message.
        """
        if self.c0 == 0.0 and self.c1 == 0.0 and self.c3 == 0.0:
            raise InputError(source, (
                "has c0 = c1 = c3 = 0: no motion costs energy, so "
                "energies cannot be compared; at least one of c0, c1, c3 must "
                "be > 0"))
        return self

    @classmethod
    def table1(cls) -> PowerModel:
        """The badminton robot's model of the paper's Table 1, read in kW."""
        return cls(c0=0.120, c1=0.081, c2=0.062, c3=0.005)

    # -- evaluation ----------------------------------------------------------------------------

    def power(self, v: np.ndarray | float, a: np.ndarray | float) -> np.ndarray | float:
        """Instantaneous power [kW] at velocity ``v`` [m/s] and acceleration ``a`` [m/s²]."""
        return self.c0 + self.c1 * v * v + self.c2 * a * v + self.c3 * a * a

    def step_losses(
        self, v0: np.ndarray, a: np.ndarray, dt: np.ndarray | float,
        drive: np.ndarray | None = None,
    ) -> np.ndarray:
        """Exact loss [kJ] (energy without c0) of each constant-acceleration step.

        Parameters
        ----------
        v0 : ndarray, shape (n,)
            Velocity at the start of each step [m/s].
        a : ndarray, shape (n,)
            Acceleration held over each step [m/s²]: the velocity goes linearly to
            ``v0 + a·dt``.
        dt : float or ndarray, shape (n,)
            Step lengths [s].
        drive : ndarray, shape (n,), or None
            The motor's force per nominal mass [m/s²], if it differs from ``a`` (a plant with
            friction or a mass error): the ``c2`` (mechanical power) and ``c3`` (copper loss)
            terms are the force's. Default: ``a``.
        """
        v0 = np.asarray(v0, dtype=float)
        a = np.asarray(a, dtype=float)
        f = a if drive is None else np.asarray(drive, dtype=float)
        v1 = v0 + a * dt
        return dt * (
            self.c1 * (v0 * v0 + v0 * v1 + v1 * v1) / 3.0
            + self.c2 * f * (v0 + v1) / 2.0
            + self.c3 * f * f
        )

    def loss(self, a: np.ndarray, dt: np.ndarray | float, v0: float = 0.0) -> float:
        """Exact loss [kJ] of a piecewise-constant-acceleration motion starting at ``v0``.

        Parameters
        ----------
        a : ndarray, shape (n,)
            Acceleration of each step [m/s²].
        dt : float or ndarray, shape (n,)
            Step lengths [s]; a scalar means uniform steps.
        v0 : float
            Initial velocity [m/s].
        """
        a = np.asarray(a, dtype=float)
        dts = np.broadcast_to(np.asarray(dt, dtype=float), a.shape)
        v_start = v0 + np.concatenate(([0.0], np.cumsum(a * dts)[:-1]))
        return float(np.sum(self.step_losses(v_start, a, dts)))

    def energy(self, a: np.ndarray, dt: np.ndarray | float, v0: float = 0.0) -> float:
        """Exact energy [kJ] (standby included) of the motion of :meth:`loss`."""
        a = np.asarray(a, dtype=float)
        duration = float(np.sum(np.broadcast_to(np.asarray(dt, dtype=float), a.shape)))
        return self.loss(a, dt, v0) + self.c0 * duration

    # -- persistence ---------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """A JSON-ready description with its units."""
        return {
            "kind": _KIND,
            "version": _VERSION,
            "units": {"c0": "kW", "c1": "kW s^2/m^2", "c2": "kW s^3/m^2", "c3": "kW s^4/m^2"},
            **asdict(self),
        }

    def save(self, path: str | os.PathLike, *, overwrite: bool = False) -> Path:
        """Write the model as JSON; never overwrites unless asked, never leaves half a file."""
        return write_json(path, self.to_dict(), overwrite=overwrite)

    @classmethod
    def load(cls, path: str | os.PathLike) -> PowerModel:
        """Read a model written by :meth:`save`; any problem raises ``ValueError`` naming the
        file (and the coefficient, for a value out of range)."""
        p = Path(path)
        data = read_json(p, "power model file")
        if not isinstance(data, dict) or data.get("kind") != _KIND:
            raise InputError("path", message=(
                f"power model file {str(p)!r} is not an eomotion power model"))
        if data.get("version") != _VERSION:
            raise InputError("path", message=(
                f"power model file {str(p)!r} has version {data.get('version')!r}, "
                f"this eomotion reads version {_VERSION}"))
        try:
            return cls(**{k: data[k] for k in ("c0", "c1", "c2", "c3")})
        except KeyError as exc:
            raise InputError("path", message=(
                f"power model file {str(p)!r} lacks coefficient {exc}")) from None
        except (ValueError, TypeError) as exc:
            raise InputError("path", message=f"power model file {str(p)!r}: {exc}") from None

