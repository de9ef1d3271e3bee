"""PEOS lookup tables: (interception time, distance) ↦ (â, v̂), as a versioned JSON value.

The maps of Fig. 5 and Fig. 6 on the grid ``T × y_des``, read by bilinear interpolation.
Outside the grid the lookup clamps ``(T, d)`` to the grid's box: the edge values hold (no
extrapolation). Below the shortest time of the grid that means the limits of a 0.75 s move,
gentler than a shorter deadline needs — a PEOS property the docs and tests show.
"""

from __future__ import annotations

import bisect
import copy
import json
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from eomotion._io import read_json, write_json

_KIND = "eomotion.PEOSTables"
_VERSION = 1
DEFAULT_TABLES = "peos_tables.json"
"""Package data file of the shipped tables (``eomotion/data/``)."""


@dataclass(frozen=True)
class PEOSTables:
    """Lookup tables of PEOS.

    Attributes
    ----------
    t_grid : ndarray, shape (nt,)
        Interception times [s], increasing.
    y_grid : ndarray, shape (ny,)
        Distances [m], increasing.
    amax, vmax : ndarray, shape (nt, ny)
        â [m/s²] and v̂ [m/s] at the grid points.
    meta : dict
        How they were made: tuning settings, seed, eomotion version, axis, power model.
    pareto : ndarray, shape (m, 6)
        The Pareto points they were averaged from: ``(â, v̂, y_des, E, T, 1/y_des)``
        (may be empty).
    """

    t_grid: np.ndarray
    y_grid: np.ndarray
    amax: np.ndarray
    vmax: np.ndarray
    meta: dict = field(default_factory=dict)
    pareto: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    # plain-list copies for the per-step lookup (set in __post_init__, not compared)
    _tg: list[float] = field(init=False, repr=False, compare=False)
    _yg: list[float] = field(init=False, repr=False, compare=False)
    _a: list[list[float]] = field(init=False, repr=False, compare=False)
    _v: list[list[float]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("t_grid", "y_grid", "amax", "vmax", "pareto"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if not isinstance(self.meta, dict):
            raise TypeError(f"meta must be a dict, got {type(self.meta).__name__}")
        object.__setattr__(self, "meta", copy.deepcopy(self.meta))  # no alias to the caller's
        tg, yg = self.t_grid, self.y_grid
        for name, g in (("t_grid", tg), ("y_grid", yg)):
            if g.ndim != 1 or g.size < 2 or not np.all(np.diff(g) > 0) or not np.all(g > 0):
                raise ValueError(f"{name} must hold at least two increasing positive values")
        for name in ("amax", "vmax"):
            m = getattr(self, name)
            if m.shape != (tg.size, yg.size):
                raise ValueError(f"{name} must have shape {(tg.size, yg.size)}, got {m.shape}")
            if not np.all(np.isfinite(m)) or not np.all(m > 0):
                raise ValueError(f"{name} must hold finite positive values")
        if self.pareto.size and (self.pareto.ndim != 2 or self.pareto.shape[1] != 6):
            raise ValueError(f"pareto must have shape (m, 6), got {self.pareto.shape}")
        object.__setattr__(self, "_tg", self.t_grid.tolist())
        object.__setattr__(self, "_yg", self.y_grid.tolist())
        object.__setattr__(self, "_a", self.amax.tolist())
        object.__setattr__(self, "_v", self.vmax.tolist())

    def lookup(self, t: float, d: float) -> tuple[float, float]:
        """``(â, v̂)`` for time ``t`` [s] and distance ``d`` [m]: bilinear, clamped to the grid.

        Written out rather than through ``scipy.interpolate.RegularGridInterpolator``
        (tested equal) because it runs at every 1 ms step: about 1 µs here against 50 µs.
        """
        i, wt = _cell(self._tg, t)
        j, wy = _cell(self._yg, d)
        a, v = self._a, self._v
        w00, w01, w10, w11 = (1 - wt) * (1 - wy), (1 - wt) * wy, wt * (1 - wy), wt * wy
        am = w00 * a[i][j] + w01 * a[i][j + 1] + w10 * a[i + 1][j] + w11 * a[i + 1][j + 1]
        vm = w00 * v[i][j] + w01 * v[i][j + 1] + w10 * v[i + 1][j] + w11 * v[i + 1][j + 1]
        return am, vm

    # -- persistence ---------------------------------------------------------------------

    def to_dict(self) -> dict:
        """JSON-ready description with units."""
        return {"kind": _KIND, "version": _VERSION,
                "units": {"t_grid": "s", "y_grid": "m", "amax": "m/s^2", "vmax": "m/s",
                          "pareto": ["m/s^2", "m/s", "m", "kJ", "s", "1/m"]},
                "t_grid": self.t_grid.tolist(), "y_grid": self.y_grid.tolist(),
                "amax": self.amax.tolist(), "vmax": self.vmax.tolist(),
                "meta": copy.deepcopy(self.meta),
                "pareto": [[float(f"{x:.6g}") for x in row] for row in self.pareto.tolist()]}

    def save(self, path: str | os.PathLike, *, overwrite: bool = False) -> Path:
        """Write as JSON; refuses to overwrite unless asked, never leaves half a file.

        Compact (one line): thousands of Pareto points; ``eomotion tables show`` reads it.
        """
        return write_json(path, self.to_dict(), overwrite=overwrite, indent=None)

    @classmethod
    def from_dict(cls, data: object, source: str = "tables") -> PEOSTables:
        """Build from :meth:`to_dict` output; problems raise ``ValueError`` naming ``source``."""
        if not isinstance(data, dict) or data.get("kind") != _KIND:
            raise ValueError(f"{source} is not an eomotion PEOS table file")
        if data.get("version") != _VERSION:
            raise ValueError(f"{source} has version {data.get('version')!r}; this eomotion "
                             f"reads version {_VERSION}")
        arrays = {}
        for key, ndim in (("t_grid", 1), ("y_grid", 1), ("amax", 2), ("vmax", 2),
                          ("pareto", 2)):
            if key not in data:
                if key == "pareto":
                    arrays[key] = np.zeros((0, 6))
                    continue
                raise ValueError(f"{source} lacks key {key!r}")
            arrays[key] = _numbers(source, key, data[key], ndim)
        meta = data.get("meta", {})
        if not isinstance(meta, dict):  # a bad file is a bad value, not a programming error
            raise ValueError(
                f"{source}: key 'meta' must be an object, got {type(meta).__name__} "
                f"{meta!r:.40}")
        for key in ("settings", "axis", "power_model"):
            if meta.get(key) is not None and not isinstance(meta[key], dict):
                raise ValueError(f"{source}: key 'meta.{key}' must be an object, got "
                                 f"{type(meta[key]).__name__} {meta[key]!r:.40}")
        if arrays["pareto"].size == 0:
            arrays["pareto"] = np.zeros((0, 6))
        try:
            return cls(meta=meta, **arrays)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{source}: {exc}") from None

    @classmethod
    def load(cls, path: str | os.PathLike) -> PEOSTables:
        """Read a table file; a missing, corrupt or incompatible file raises ``ValueError``."""
        p = Path(path)
        return cls.from_dict(read_json(p, "table file"), source=f"table file {str(p)!r}")

    @classmethod
    def default(cls) -> PEOSTables:
        """The tables shipped with eomotion (``eomotion tune-peos`` with default settings)."""
        text = resources.files("eomotion").joinpath("data", DEFAULT_TABLES).read_text("utf-8")
        return cls.from_dict(json.loads(text), source=f"packaged {DEFAULT_TABLES}")


def _numbers(source: str, key: str, value: object, ndim: int) -> np.ndarray:
    """``value`` as a float array of ``ndim`` dimensions, or a ``ValueError`` naming the key.

    Only JSON numbers are accepted (no strings, booleans or nulls), in a rectangular nesting.
    """
    def ok(x: object, depth: int) -> bool:
        if depth == 0:
            return isinstance(x, (int, float)) and not isinstance(x, bool)
        return isinstance(x, list) and all(ok(e, depth - 1) for e in x)

    empty_ok = key == "pareto" and value == []
    if not empty_ok and not ok(value, ndim):
        what = "a list of numbers" if ndim == 1 else "a list of lists of numbers"
        raise ValueError(f"{source}: key {key!r} must be {what}")
    try:
        return np.array(value, dtype=float)
    except ValueError:
        raise ValueError(f"{source}: key {key!r} must be rectangular (rows of equal "
                         f"length)") from None


def _cell(grid: list[float], x: float) -> tuple[int, float]:
    """Lower index of the grid cell holding ``x`` (clamped) and the weight of the upper node."""
    if x <= grid[0]:
        return 0, 0.0
    if x >= grid[-1]:
        return len(grid) - 2, 1.0
    i = bisect.bisect_right(grid, x) - 1
    return i, (x - grid[i]) / (grid[i + 1] - grid[i])
