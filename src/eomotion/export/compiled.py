"""The built C of an export as a generator of the Python protocol (ctypes, no compiler needed).

``Compiled(DIR)`` loads ``DIR/build/libeomotion_<gen>.so`` (``eomotion export … --build``, or
``cmake -S DIR -B DIR/build && cmake --build DIR/build``) and answers ``dt``, ``axis``,
``reset(y, v)`` and ``step(target, time_to_go) -> Setpoint`` like the Python generator it was
exported from, so ``simulate``, ``eomotion move --generator compiled:DIR`` and the rally drive
the C. Arguments are checked in Python exactly as the Python generators check them (the same
``ValueError``/``TypeError``); a negative return of the C is a ``ValueError`` naming the call.
"""

from __future__ import annotations

import ctypes
import math
import os
import sys
import threading
from pathlib import Path
from typing import Any

from eomotion.core.axis import Axis
from eomotion.core.errors import InputError, InputTypeError
from eomotion.core.models import AxisModel
from eomotion.generators.base import (
    GeneratorBase,
    Setpoint,
    Status,
    check_command,
    check_state,
)

STATUSES = (Status.MOVING, Status.SETTLED, Status.LATE, Status.FALLBACK)
"""``Status`` by the C's status code (``EOMOTION_MOVING`` 0 … ``EOMOTION_FALLBACK`` 3)."""
ERRORS = {-1: "EOMOTION_ERR_ARGUMENT", -2: "EOMOTION_ERR_INIT"}
"""The C's error codes."""
ALIGN = 16
"""Alignment of the state buffer [bytes]."""
_FLT_MAX = 3.4028234663852886e38
"""The largest float: a longer time to go given to a single-precision library."""
_LOCKS: dict[str, threading.Lock] = {}
"""One lock per loaded single-precision library (see ``Compiled.step``)."""


def library_name(gen: str) -> str:
    """The shared library's file name on this platform."""
    if sys.platform == "darwin":
        return f"libeomotion_{gen}.dylib"
    if sys.platform == "win32":
        return f"eomotion_{gen}.dll"
    return f"libeomotion_{gen}.so"


def _structs(real: Any) -> tuple[type[ctypes.Structure], type[ctypes.Structure]]:
    """The setpoint and info structs of ``include/eomotion_<gen>.h`` with ``real``."""

    class Point(ctypes.Structure):
        _fields_ = [("y", real), ("v", real), ("a", real), ("status", ctypes.c_int),
                    ("qps", ctypes.c_int), ("iterations", ctypes.c_int),
                    ("setups", ctypes.c_int)]

    class Info(ctypes.Structure):
        _fields_ = [("dt", ctypes.c_double), ("amax", ctypes.c_double),
                    ("vmax", ctypes.c_double), ("ymax", ctypes.c_double),
                    ("precision", ctypes.c_int), ("iter_limit", ctypes.c_int),
                    ("iteration_cap", ctypes.c_int), ("setup_cap", ctypes.c_int),
                    ("n_horizons", ctypes.c_int), ("heap", ctypes.c_int),
                    ("arena_bytes", ctypes.c_size_t), ("arena_used", ctypes.c_size_t)]

    return Point, Info


class Compiled(GeneratorBase):
    """The generator of an export, running its built shared library.

    Parameters
    ----------
    folder : path
        The export (``eomotion export --out DIR``), built into ``DIR/build``.

    Attributes
    ----------
    generator : str
        Which generator the export is (``ptos`` … ``eompc``).
    precision : str
        ``double`` or ``single``.
    last_qps, last_iterations, last_setups : int
        QPs solved and their DAQP iterations in the last step (0 for PTOS and PEOS), and the
        QPs it condensed and set up (single precision; 0 in double).
    """

    def __init__(self, folder: str | os.PathLike) -> None:
        from eomotion.export.record import MANIFEST, read_record

        if not isinstance(folder, (str, os.PathLike)):
            raise InputTypeError("folder", (
                f"must be an export folder path, got "
                f"{type(folder).__name__} {folder!r}"))
        self._handle = None  # set last: close() and __del__ are safe on any failure below
        record = read_record(folder)
        self.folder = Path(folder)
        self.generator: str = record["generator"]
        self.precision: str = record["precision"]
        self.record = record
        gen = self.generator
        shown = os.fspath(folder)
        lib_path = _built_library(self.folder, gen, shown)
        axis = record["axis"]
        # the axis, the period, the rigid model and the reference state, as every generator
        super().__init__(Axis(amax=float(axis["amax"]), vmax=float(axis["vmax"]),
                              ymax=float(axis["ymax"])), float(record["dt"]))
        # a model's export steps that model's state: its setpoints carry it (the loop
        # interpolates the reference with the model, as for the Python generator)
        self._stepped = (None if record.get("model") is None
                         else AxisModel.from_dict(record["model"], "the export's record"))
        real = ctypes.c_double if self.precision == "double" else ctypes.c_float
        self._point_t, info_t = _structs(real)
        try:
            lib = ctypes.CDLL(str(lib_path.resolve()))
        except OSError as exc:
            raise InputError("folder", message=(
                f"{str(lib_path)!r} cannot be loaded: {exc}")) from None
        self._lib = lib
        p = ctypes.c_void_p
        try:
            self._init = self._function(f"eomotion_{gen}_init", [p], ctypes.c_int)
            self._reset = self._function(f"eomotion_{gen}_reset", [p, real, real], ctypes.c_int)
            self._step = self._function(f"eomotion_{gen}_step",
                                        [p, real, real, ctypes.POINTER(self._point_t)],
                                        ctypes.c_int)
            self._get_info = self._function(f"eomotion_{gen}_get_info",
                                            [p, ctypes.POINTER(info_t)], ctypes.c_int)
            self._free = self._function(f"eomotion_{gen}_free", [p], None)
            self._get_state = None if self._stepped is None else self._function(
                f"eomotion_{gen}_get_state", [p, ctypes.POINTER(real), ctypes.c_int,
                                              ctypes.POINTER(real)], ctypes.c_int)
            state_size = self._function(f"eomotion_{gen}_state_size", [], ctypes.c_size_t)
        except AttributeError as exc:
            raise InputError("folder", message=(
                f"{str(lib_path)!r} is not the library of a {gen} export: "
                f"{exc}")) from None
        size = int(state_size())  # the library's own sizeof, not the record's word for it
        if size < int(record["state_bytes"]):
            raise InputError("folder", message=(
                f"{str(lib_path)!r} does not match its export ({MANIFEST}: "
                f"state_bytes differ): build it again with "
                f"`cmake --build {os.fspath(folder)}/build`"))
        # a single-precision library condenses its QPs through one pointer it shares between
        # its states: its calls are serialised (ctypes lets go of the GIL during a call)
        self._lock = _LOCKS.setdefault(str(lib_path.resolve()), threading.Lock()) \
            if self.precision == "single" else None
        self._buffer = (ctypes.c_ubyte * (size + ALIGN))()
        address = ctypes.addressof(self._buffer)
        self._state = ctypes.c_void_p(address + (-address) % ALIGN)
        rc = self._init(self._state)
        self._handle = self._state  # from here on free() releases what init allocated
        if rc != 0:
            self.close()
            raise ValueError(self._error(f"eomotion_{gen}_init", rc))
        self._info_t = info_t
        want = {"dt": float(record["dt"]), "amax": self._axis.amax, "vmax": self._axis.vmax,
                "ymax": self._axis.ymax}
        bits = 64 if self.precision == "double" else 32
        tol = 1e-12 if bits == 64 else 1e-6
        now = self.info
        off = [k for k, x in want.items() if not abs(now[k] - x) <= tol * abs(x)]
        if off or now["precision"] != bits:
            self.close()
            raise InputError("folder", message=(
                f"{str(lib_path)!r} does not match its export ({MANIFEST}: "
                f"{', '.join(off) or 'precision'} differ): build it again with "
                f"`cmake --build {shown}/build`"))
        self._point = self._point_t()
        self._point_ref = ctypes.byref(self._point)
        n_x = 0 if self._stepped is None else self._stepped.n
        self._x = (real * max(n_x, 1))()
        self._u = real()
        self.last_qps = 0
        self.last_iterations = 0
        self.last_setups = 0

    @property
    def info(self) -> dict[str, Any]:
        """What ``get_info`` says now: ``dt``, limits, ``precision`` (64 or 32),
        ``iter_limit``, ``iteration_cap``, ``setup_cap``, ``n_horizons``, ``heap``, ``arena_bytes``,
        ``arena_used`` (the most of the arena used so far)."""
        self._live()
        info = self._info_t()
        self._check(f"eomotion_{self.generator}_get_info",
                    self._get_info(self._state, ctypes.byref(info)))
        return {f[0]: getattr(info, f[0]) for f in self._info_t._fields_}

    def _function(self, name: str, argtypes: list[Any], restype: Any) -> Any:
        f = getattr(self._lib, name)
        f.argtypes = argtypes
        f.restype = restype
        return f

    @staticmethod
    def _error(call: str, rc: int) -> str:
        return f"{call} returned {rc} ({ERRORS.get(rc, 'an error')})"

    def _check(self, call: str, rc: int) -> None:
        if rc < 0:
            raise ValueError(self._error(call, rc))

    # -- the generator protocol -----------------------------------------------------------

    def reset(self, y: float, v: float = 0.0) -> None:
        """Set the reference state to ``y`` [m], ``v`` [m/s] (inside the axis limits)."""
        y, v = check_state(self._axis, y, v)
        self._live()
        self._check(f"eomotion_{self.generator}_reset", self._reset(self._state, y, v))
        self._y, self._v = y, v

    def step(self, target: float, time_to_go: float | None = None) -> Setpoint:
        """Advance by ``dt`` toward ``target`` [m] with ``time_to_go`` [s] left (None: no
        deadline)."""
        ttg = check_command(self._axis, target, time_to_go)
        if self._handle is None:
            self._live()
        if ttg is not None and self.precision == "single" and ttg > _FLT_MAX:
            ttg = _FLT_MAX  # a finite deadline stays finite in a float (inf: none at all)
        if self._lock is None:
            rc = self._step(self._state, float(target), math.inf if ttg is None else ttg,
                            self._point_ref)
        else:
            with self._lock:
                rc = self._step(self._state, float(target), math.inf if ttg is None else ttg,
                                self._point_ref)
        if not 0 <= rc < 4:
            raise ValueError(self._error(f"eomotion_{self.generator}_step", rc))
        p = self._point
        self.last_qps = p.qps
        self.last_iterations = p.iterations
        self.last_setups = p.setups
        if self._stepped is None or self._get_state is None:
            return Setpoint(p.y, p.v, p.a, STATUSES[rc], (), 0.0, p.iterations)
        n_x = self._stepped.n
        self._check(f"eomotion_{self.generator}_get_state",
                    self._get_state(self._state, self._x, n_x, ctypes.byref(self._u)))
        return Setpoint(p.y, p.v, p.a, STATUSES[rc], tuple(self._x[:n_x]), self._u.value,
                        p.iterations)

    @property
    def setpoint_model(self) -> AxisModel:
        """The model whose state and input the setpoints carry: a model's export's own (the
        record's), else the rigid axis."""
        return self._stepped if self._stepped is not None else super().setpoint_model

    # -- lifetime ----------------------------------------------------------------------------

    def _live(self) -> None:
        if self._handle is None:
            raise ValueError(f"the compiled {self.generator} of {os.fspath(self.folder)!r} is "
                             f"closed")

    def close(self) -> None:
        """Release what ``init`` allocated (``free``); the generator cannot step after."""
        handle, self._handle = getattr(self, "_handle", None), None
        if handle is not None:
            self._free(handle)

    def __enter__(self) -> Compiled:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # at interpreter exit ctypes may be gone: nothing left to free
            pass

    def __repr__(self) -> str:
        return (f"Compiled({os.fspath(self.folder)!r}: {self.generator.upper()}, "
                f"{self.precision})")


# -- the name compiled:DIR in the registry ----------------------------------------------------

NAME = "compiled"
"""The registry's name of an export's built C, given as ``compiled:DIR`` (DIR: the export's
folder)."""


def _library(name: str, value: Any) -> str:
    if not isinstance(value, (str, os.PathLike)) or os.fspath(value).strip() == "":
        raise InputError("library", message=
            f"generator {NAME} needs the export's folder: {NAME}:DIR, got "
            f"{value!r}")
    return os.fspath(value)


def _prepare(model: Any, options: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """The export's own axis, and its folder made absolute (worker processes find it)."""
    from eomotion.export.record import read_record

    lib = options.get("library")
    if lib is None:
        raise InputError("library", message=
            f"generator {NAME} needs the export's folder: {NAME}:DIR")
    record = read_record(lib)
    axis = record["axis"]
    export_model = (AxisModel.from_dict(record["model"], "the export's record")
                    if record.get("model") is not None else
                    AxisModel.rigid(float(axis["amax"]), float(axis["vmax"]),
                                    float(axis["ymax"])))
    if model != export_model and model != AxisModel.rigid():
        raise InputError("axis", f": the compiled {record['generator']} of {lib!r} plans on the "
                         f"axis of its export (amax {export_model.amax:g}, vmax "
                         f"{export_model.vmax:g}, ymax {export_model.ymax:g}); export again "
                         f"for another")
    return export_model, {**options,
                          "library": os.path.abspath(os.path.expanduser(lib))}


def _label(spec: Any) -> str:
    """``EOMPC-C`` for a compiled EOMPC, ``EOMPC-C32`` in single precision."""
    from eomotion.export.record import read_record

    record = read_record(spec.options["library"])
    bits = "32" if record.get("precision") == "single" else ""
    return f"{str(record.get('generator')).upper()}-C{bits}"


def _factory(model: Any, *, library: str) -> Compiled:
    return Compiled(library)


def register() -> None:
    """Enter ``compiled`` (``compiled:DIR``) in :mod:`eomotion.generators.registry` (done when
    this module is imported; the entry point ``eomotion.generators: compiled`` names it)."""
    from eomotion.core.models import KINDS
    from eomotion.generators.registry import Option
    from eomotion.generators.registry import register as enter

    # (the model is the export's own: a rigid axis' export, or TOMPC/EOMPC on any model)
    enter(NAME, _factory, kinds=KINDS, accepts={"library": Option(None, _library)},
          label=_label, argument="library", prepare=_prepare, replace=True,
          hint=f"the {NAME} generator has them fixed in its export; export again to change "
               f"them")


register()
def _built_library(folder: Path, gen: str, shown: str) -> Path:
    """The built library of the export of ``gen`` in ``folder`` (``shown`` as the user gave
    it); a ``ValueError`` saying how to build it if it is missing or older than the export."""
    from eomotion.export.record import BUILD_DIR, MANIFEST

    lib_path = folder / BUILD_DIR / library_name(gen)
    if not lib_path.is_file():
        raise InputError("folder", message=
            f"{shown!r} is not built ({BUILD_DIR}/{library_name(gen)} is "
            f"missing): build it with `cmake -S {shown} -B {shown}/build && "
            f"cmake --build {shown}/build` or `eomotion export … --build`")
    if lib_path.stat().st_mtime_ns < (folder / MANIFEST).stat().st_mtime_ns:
        raise InputError("folder", message=
            f"{shown!r}: {BUILD_DIR}/{library_name(gen)} is older than the "
            f"export ({MANIFEST}), built from an earlier one: build it again "
            f"with `cmake --build {shown}/build`")
    return lib_path
