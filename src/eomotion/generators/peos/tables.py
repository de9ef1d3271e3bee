"""PEOS lookup tables: (interception time, distance, start velocity) ↦ (â, v̂), versioned JSON.

The maps of Fig. 5 and Fig. 6 on the grid ``T × y_des``, and (format version 2) a third axis,
the start velocity ``v0`` toward the target, read by bi- or trilinear interpolation. Outside
the grid the lookup clamps ``(T, d, v0)`` to the grid's box: the edge values hold (no
extrapolation). Below the shortest time of the grid that means the limits of a move of that
time (0.15 s for the shipped tables, 0.75 s on the paper's grid), gentler than a shorter
deadline needs — a PEOS property the docs and tests show.

Version 1 files (the paper's two axes) still load: their tables were tuned on moves from
rest, and :attr:`PEOSTables.assumes_rest` says so (the start velocity is then ignored).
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

from eomotion.core._io import read_json, write_json
from eomotion.core.errors import InputError, InputTypeError

_KIND = "eomotion.PEOSTables"
_VERSION = 2
_READS = (1, 2)
"""Format versions this eomotion reads (1: time × distance, tuned from rest; 2: with the
start velocity)."""
REST_NOTE = ("tables of format version 1 were tuned on moves from rest: the start velocity is "
             "ignored (retune with eomotion tune-peos for tables with a start-velocity axis)")
DEFAULT_TABLES = "peos_tables.json"
"""Package data file of the shipped tables (``eomotion/data/``)."""
PAPER_TABLES = "peos_tables_paper.json"
"""Package data file of the paper's tables: moves from rest on the paper's grid
(:meth:`PEOSTables.paper`)."""


@dataclass(frozen=True)
class PEOSTables:
    """Lookup tables of PEOS.

    Attributes
    ----------
    t_grid : ndarray, shape (nt,)
        Interception times [s], increasing.
    y_grid : ndarray, shape (ny,)
        Distances [m], increasing.
    amax, vmax : ndarray, shape (nt, ny) or (nt, ny, nv)
        â [m/s²] and v̂ [m/s] at the grid points; two dimensions for tables tuned from rest
        (format version 1), three with ``v_grid``.
    meta : dict
        How they were made: tuning settings, seed, eomotion version, axis, power model.
    pareto : ndarray, shape (m, 6) or (m, 7)
        The Pareto points they were averaged from: ``(â, v̂, y_des, E, T, 1/y_des)`` and,
        with ``v_grid``, the start velocity ``v0`` [m/s] (may be empty).
    v_grid : ndarray, shape (nv,), or None
        Start velocities toward the target [m/s], increasing (negative: moving away). None
        (default): tables tuned from rest, ``lookup`` ignores the start velocity.
    """

    t_grid: np.ndarray
    y_grid: np.ndarray
    amax: np.ndarray
    vmax: np.ndarray
    meta: dict = field(default_factory=dict)
    pareto: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    v_grid: np.ndarray | None = None
    # plain-list copies for the per-step lookup (set in __post_init__, not compared)
    _tg: list[float] = field(init=False, repr=False, compare=False)
    _yg: list[float] = field(init=False, repr=False, compare=False)
    _a: list[list[float]] = field(init=False, repr=False, compare=False)
    _v: list[list[float]] = field(init=False, repr=False, compare=False)
    _vg: list[float] = field(init=False, repr=False, compare=False)
    _a3: list = field(init=False, repr=False, compare=False)
    _v3: list = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = ("t_grid", "y_grid", "amax", "vmax", "pareto") + (
            ("v_grid",) if self.v_grid is not None else ())
        for name in names:
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if not isinstance(self.meta, dict):
            raise InputTypeError("meta", f"must be a dict, got {type(self.meta).__name__}")
        object.__setattr__(self, "meta", copy.deepcopy(self.meta))  # no alias to the caller's
        tg, yg = self.t_grid, self.y_grid
        for name, g in (("t_grid", tg), ("y_grid", yg)):
            if g.ndim != 1 or g.size < 2 or not np.all(np.diff(g) > 0) or not np.all(g > 0):
                raise InputError(name, "must hold at least two increasing positive values")
        shape: tuple[int, ...] = (tg.size, yg.size)
        if self.v_grid is not None:
            vg = self.v_grid
            if vg.ndim != 1 or vg.size < 2 or not np.all(np.diff(vg) > 0) or \
                    not np.all(np.isfinite(vg)):
                raise InputError("v_grid", f"must hold at least two increasing finite values "
                                           f"[m/s], got {vg.tolist()!r}")
            shape = (tg.size, yg.size, vg.size)
        for name in ("amax", "vmax"):
            m = getattr(self, name)
            if m.shape != shape:
                raise InputError(name, f"must have shape {shape}, got {m.shape}")
            if not np.all(np.isfinite(m)) or not np.all(m > 0):
                raise InputError(name, "must hold finite positive values")
        cols = 6 if self.v_grid is None else 7
        if self.pareto.size and (self.pareto.ndim != 2 or self.pareto.shape[1] != cols):
            raise InputError("pareto", f"must have shape (m, {cols}), got {self.pareto.shape}")
        object.__setattr__(self, "_tg", self.t_grid.tolist())
        object.__setattr__(self, "_yg", self.y_grid.tolist())
        if self.v_grid is None:
            object.__setattr__(self, "_a", self.amax.tolist())
            object.__setattr__(self, "_v", self.vmax.tolist())
        else:
            object.__setattr__(self, "_vg", self.v_grid.tolist())
            object.__setattr__(self, "_a3", self.amax.tolist())
            object.__setattr__(self, "_v3", self.vmax.tolist())

    @property
    def assumes_rest(self) -> bool:
        """Whether the tables were tuned from rest only (no start-velocity axis)."""
        return self.v_grid is None

    @property
    def pareto_points(self) -> int:
        """The Pareto points the tables were averaged from, every start velocity's: the count
        ``tune-peos`` prints and the Pareto figure's title gives."""
        return int(len(self.pareto))

    def rest_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """The ``(â, v̂)`` maps at start velocity 0 [m/s²], [m/s], shape ``(nt, ny)``
        (interpolated on the velocity axis if 0 is not a node), for display."""
        if self.v_grid is None:
            return self.amax, self.vmax
        j, w = _cell(self._vg, 0.0)
        a, v = ((1 - w) * m[:, :, j] + w * m[:, :, j + 1] for m in (self.amax, self.vmax))
        return a, v

    def lookup(self, t: float, d: float, v0: float = 0.0) -> tuple[float, float]:
        """``(â, v̂)`` for time ``t`` [s], distance ``d`` [m] and start velocity toward the
        target ``v0`` [m/s]: bi- or trilinear, clamped to the grid.

        ``v0`` is ignored by tables tuned from rest (:attr:`assumes_rest`). Written out rather
        than through ``scipy.interpolate.RegularGridInterpolator`` (tested equal) because it
        runs at every command change: about 1–2 µs here against 50 µs.
        """
        i, wt = _cell(self._tg, t)
        j, wy = _cell(self._yg, d)
        if self.v_grid is not None:
            m, wv = _cell(self._vg, v0)
            a3, v3 = self._a3, self._v3
            out = []
            for tab in (a3, v3):
                acc = 0.0
                for di, fi in ((0, 1 - wt), (1, wt)):
                    for dj, fj in ((0, 1 - wy), (1, wy)):
                        row = tab[i + di][j + dj]
                        acc += fi * fj * ((1 - wv) * row[m] + wv * row[m + 1])
                out.append(acc)
            return out[0], out[1]
        a, v = self._a, self._v
        w00, w01, w10, w11 = (1 - wt) * (1 - wy), (1 - wt) * wy, wt * (1 - wy), wt * wy
        am = w00 * a[i][j] + w01 * a[i][j + 1] + w10 * a[i + 1][j] + w11 * a[i + 1][j + 1]
        vm = w00 * v[i][j] + w01 * v[i][j + 1] + w10 * v[i + 1][j] + w11 * v[i + 1][j + 1]
        return am, vm

    # -- persistence ---------------------------------------------------------------------

    def to_dict(self) -> dict:
        """JSON-ready description with units (version 1 for tables tuned from rest, so that
        they read back as they were; version 2 with the start-velocity axis)."""
        units: dict = {"t_grid": "s", "y_grid": "m", "amax": "m/s^2", "vmax": "m/s",
                       "pareto": ["m/s^2", "m/s", "m", "kJ", "s", "1/m"]}
        out = {"kind": _KIND, "version": 1 if self.v_grid is None else _VERSION,
               "units": units, "t_grid": self.t_grid.tolist(), "y_grid": self.y_grid.tolist()}
        if self.v_grid is not None:
            units["v_grid"] = "m/s (toward the target)"
            units["pareto"] = units["pareto"] + ["m/s"]
            out["v_grid"] = self.v_grid.tolist()
        out.update({"amax": self.amax.tolist(), "vmax": self.vmax.tolist(),
                    "meta": copy.deepcopy(self.meta),
                    "pareto": [[float(f"{x:.6g}") for x in row]
                               for row in self.pareto.tolist()]})
        return out

    def save(self, path: str | os.PathLike, *, overwrite: bool = False) -> Path:
        """Write as JSON; refuses to overwrite unless asked, never leaves half a file.

        Compact (one line): thousands of Pareto points; ``eomotion tables show`` reads it.
        """
        return write_json(path, self.to_dict(), overwrite=overwrite, indent=None)

    @classmethod
    def from_dict(cls, data: object, source: str = "tables") -> PEOSTables:
        """Build from :meth:`to_dict` output; problems raise ``ValueError`` naming ``source``."""
        if not isinstance(data, dict) or data.get("kind") != _KIND:
            raise InputError(source, "is not an eomotion PEOS table file")
        version = data.get("version")
        if version not in _READS or isinstance(version, bool):
            raise InputError(source, f"has version {version!r}; this eomotion reads versions "
                                     f"{', '.join(map(str, _READS))}")
        three = version == 2
        cols = 7 if three else 6
        arrays = {}
        keys = [("t_grid", 1), ("y_grid", 1), ("amax", 3 if three else 2),
                ("vmax", 3 if three else 2), ("pareto", 2)] + ([("v_grid", 1)] if three else [])
        for key, ndim in keys:
            if key not in data:
                if key == "pareto":
                    arrays[key] = np.zeros((0, cols))
                    continue
                raise InputError(source, f"lacks key {key!r}")
            arrays[key] = _numbers(source, key, data[key], ndim)
        meta = data.get("meta", {})
        if not isinstance(meta, dict):  # a bad file is a bad value, not a programming error
            raise InputError(source,
                f": key 'meta' must be an object, got {type(meta).__name__} "
                f"{meta!r:.40}")
        for key in ("settings", "axis", "power_model"):
            if meta.get(key) is not None and not isinstance(meta[key], dict):
                raise InputError(source, f": key 'meta.{key}' must be an object, got "
                                         f"{type(meta[key]).__name__} {meta[key]!r:.40}")
        if arrays["pareto"].size == 0:
            arrays["pareto"] = np.zeros((0, cols))
        try:
            return cls(meta=meta, **arrays)
        except (ValueError, TypeError) as exc:
            raise InputError(source, f": {exc}") from None

    @classmethod
    def load(cls, path: str | os.PathLike) -> PEOSTables:
        """Read a table file; a missing, corrupt or incompatible file raises ``ValueError``."""
        p = Path(path)
        return cls.from_dict(read_json(p, "table file"), source=f"table file {str(p)!r}")

    def format(self, name: str) -> str:
        """The maps as text, rows = interception time, columns = distance; one block per start
        velocity for tables that have that axis, a note for tables tuned from rest."""
        meta = self.meta
        budget = meta.get("settings") or {}
        lines = [f"PEOS tables: {name}",
                 (f"  seed {meta.get('seed')}, {meta.get('pareto_points')} Pareto points, "
                  f"eomotion {meta.get('eomotion')}, budget "
                  f"{budget.get('generations')} x {budget.get('population')}")]
        if self.assumes_rest or self.v_grid is None:
            lines.append(f"  note: {REST_NOTE}")
            slices = [("", self.amax, self.vmax)]
        else:
            lines.append("  start velocities v0 [m/s] (toward the target): "
                         + ", ".join(f"{v:g}" for v in self.v_grid))
            slices = [(f", v0 = {v:g} m/s", self.amax[:, :, k], self.vmax[:, :, k])
                      for k, v in enumerate(self.v_grid)]
        head = "  T [s] \\ d [m] " + "".join(f"{d:>7g}" for d in self.y_grid)
        for suffix, amax, vmax in slices:
            for title, data in (("â [m/s²]", amax), ("v̂ [m/s]", vmax)):
                lines += ["", f"  {title}{suffix}", head]
                for t, row in zip(self.t_grid, data):
                    lines.append(f"  {t:>13g} " + "".join(f"{x:7.2f}" for x in row))
        return "\n".join(lines)

    @classmethod
    def default(cls) -> PEOSTables:
        """The tables shipped with eomotion (``eomotion tune-peos`` with default settings)."""
        return _packaged(DEFAULT_TABLES)

    @classmethod
    def paper(cls) -> PEOSTables:
        """The paper's tables, shipped with eomotion: tuned from rest on the paper's grid
        (``eomotion tune-peos --paper``, seed 0; format version 1). Outside the grid the edge
        values hold: a deadline under 0.75 s gets the limits of a 0.75 s move."""
        return _packaged(PAPER_TABLES)


def _packaged(name: str) -> PEOSTables:
    """A shipped table file."""
    text = resources.files("eomotion").joinpath("data", name).read_text("utf-8")
    return PEOSTables.from_dict(json.loads(text), source=f"packaged {name}")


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
        what = {1: "a list of numbers", 2: "a list of lists of numbers"}.get(
            ndim, "a list of lists of lists of numbers")
        raise InputError(source, f": key {key!r} must be {what}")
    try:
        return np.array(value, dtype=float)
    except ValueError:
        raise InputError(source, f": key {key!r} must be rectangular (rows of equal "
                                 f"length)") from None


def _cell(grid: list[float], x: float) -> tuple[int, float]:
    """Lower index of the grid cell holding ``x`` (clamped) and the weight of the upper node."""
    if x <= grid[0]:
        return 0, 0.0
    if x >= grid[-1]:
        return len(grid) - 2, 1.0
    i = bisect.bisect_right(grid, x) - 1
    return i, (x - grid[i]) / (grid[i + 1] - grid[i])
