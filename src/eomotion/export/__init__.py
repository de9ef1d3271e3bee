"""Embedded export: a generator as C99 with a CMake build, and the built library as a generator.

:func:`export` writes PTOS, PEOS, TOMPC or EOMPC (on the rigid axis) into a folder: the C
runtime, the generator's own numbers as C data, DAQP's C sources of the installed version and
a ``CMakeLists.txt`` that builds a static and a shared library. :class:`Compiled` loads the
shared library and is a generator of the Python protocol, so ``simulate``, ``eomotion move``
and the rally can drive the C. ``docs/export.md`` has the details.

The folder::

    include/eomotion_<gen>.h       the API (from c/eomotion_api.h.in)
    src/                           the runtime (c/), eomotion_config.h, eomotion_<gen>_data.c
    daqp/                          DAQP's include/, src/ and LICENSE
    CMakeLists.txt, README.md      the build, the API and an example loop
    eomotion_export.json           the record: generator, precision, spec, versions, files
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.resources
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from eomotion.core.errors import InputError, InputTypeError
from eomotion.export._data import PRECISIONS, generators
from eomotion.export.compiled import Compiled  # importing it registers compiled:DIR
from eomotion.export.record import BUILD_DIR, FORMAT, KIND, MANIFEST, read_record

if TYPE_CHECKING:
    from eomotion.generators.registry import GeneratorSpec

__all__ = ["GENERATORS", "KIND", "MANIFEST", "PRECISIONS", "RAM_GOAL", "SETUP_CAP", "Compiled",
           "build_export", "export", "read_record", "single_n_max"]

SETUP_CAP = 2
"""QP set-ups a single-precision MPC step may do by default: what the measured moves need
(docs/export.md: the set-up cap)."""
SETUP_CAP_MAX = 1_000_000
"""The largest set-up cap (a C int; a family has a few hundred horizons)."""
RAM_GOAL = 32 * 1024
"""The RAM a single-precision export's default Nmax fits in [bytes]: the generator's state
and :data:`FIRMWARE_RESERVE`."""
FIRMWARE_RESERVE = 512
"""RAM of a firmware besides the generator's state [bytes] (newlib-nano's start-up alone
takes 280, docs/export.md; the stack is not counted)."""


def single_n_max(name: str) -> int:
    """The largest Nmax whose single-precision state of ``name`` (TOMPC, EOMPC) and
    :data:`FIRMWARE_RESERVE` fit in :data:`RAM_GOAL`: a single-precision export's default
    Nmax (at most the default blocking's 35)."""
    from eomotion.export import _layout

    fits = [n for n in range(2, 36)
            if _layout.state_bytes(name, n, "single") + FIRMWARE_RESERVE <= RAM_GOAL]
    return max(fits)



def __getattr__(name: str) -> Any:
    if name == "GENERATORS":  # the registry's, of the moment
        return generators()
    raise AttributeError(f"module 'eomotion.export' has no attribute {name!r}")


def _check_n_max(name: str, n_max: object) -> None:
    from eomotion.generators.registry import info, which

    if not info(name).takes("blocking"):
        raise InputError("n_max", f": only {' and '.join(which(lambda g: g.takes('blocking')))} "
                         f"have horizons of blocks, got {name!r}")
    if isinstance(n_max, bool) or not isinstance(n_max, int) or not 2 <= n_max <= 200:
        raise InputError("n_max", f"must be an integer in [2, 200], got {n_max!r}")


def _check_setup_cap(name: str, precision: str, setup_cap: object) -> None:
    from eomotion.core._checks import integer
    from eomotion.generators.registry import info, which

    integer("setup_cap", setup_cap, lo=0, hi=SETUP_CAP_MAX)  # type: ignore[arg-type]
    if not info(name).takes("blocking"):
        raise InputError("setup_cap", f": only {' and '.join(which(lambda g: g.takes('blocking')))}"
                                      f" set QPs up, got {name!r}")
    if precision != "single":
        raise InputError("setup_cap", f": only a single-precision export sets QPs up in a step "
                                      f"(a double one sets them all up in init), got precision "
                                      f"{precision!r}")


def _with_n_max(spec: GeneratorSpec, gen: Any, n_max: object) -> Any:
    """The MPC of ``spec`` (built: ``gen``) again with at most ``n_max`` blocks per horizon
    (its other settings kept)."""
    _check_n_max(spec.name, n_max)
    assert isinstance(n_max, int)
    b = gen.blocking
    if b.fixed is not None:
        raise InputError("n_max", ": the generator has a fixed blocking; give its blocks instead")
    fine = min(b.fine, n_max - 1)
    blocking = dataclasses.replace(b, n_max=n_max, fine=fine,
                                   fine_end=min(b.fine_end, n_max - fine - 1))
    return spec.replace(blocking=blocking).build()


def export(spec: GeneratorSpec, out: str | os.PathLike, *, precision: str = "double",
           daqp_src: str | os.PathLike | None = None, force: bool = False,
           build: bool = False, n_max: int | None = None, linuxcnc: bool = False,
           setup_cap: int | None = None) -> Path:
    """Write the generator of ``spec`` as C99 + CMake into the folder ``out``.

    Parameters
    ----------
    spec : GeneratorSpec
        ``ptos``, ``peos``, ``tompc`` or ``eompc`` on the rigid axis (DAQP backend). The
        generator is built from it and every number is read from that object.
    out : path
        The folder to write. Refused if it exists, unless ``force``; with ``force`` only a
        folder holding an export (its ``eomotion_export.json``) is replaced, and whatever in it
        the earlier export did not write (a ``build/`` folder, your own files) is kept.
    precision : str
        ``"double"`` (the Python generator's arithmetic) or ``"single"`` (float, no heap).
    daqp_src : path or None
        DAQP's C sources (see :mod:`eomotion.export._daqp`): a folder or a
        ``daqp-<version>.tar.gz``; default ``EOMOTION_DAQP_SRC``, the cache, ``pip download``.
    force : bool
        Replace an earlier export in ``out``.
    build : bool
        Also configure and build it with CMake (:func:`build_export`).
    n_max : int or None
        TOMPC, EOMPC: the most blocks of a horizon, in [2, 200]. None: the spec's blocking
        (``Nmax`` 35 by default) in double precision; in single precision at most
        :func:`single_n_max` (30: the largest whose state fits 32 KiB of RAM, docs/export.md).
    setup_cap : int or None
        Single precision, TOMPC, EOMPC: the QPs a step may condense and set up (each costs
        about as much as the rest of the step, docs/export.md); a step out of them falls back
        as one out of iterations. None: :data:`SETUP_CAP`; 0: no cap.
    linuxcnc : bool
        Also write ``linuxcnc/``: a LinuxCNC HAL component around the exported C (for
        ``halcompile``) and a demo ``.hal`` (:mod:`eomotion.export._linuxcnc`).

    Returns
    -------
    Path
        ``out``.

    The folder is written beside ``out`` under a temporary name and renamed into place at the
    end: after an error there is no half-written export, and an earlier one is untouched.
    """
    from eomotion.core._checks import instance
    from eomotion.export import _daqp
    from eomotion.export._data import collect
    from eomotion.generators.registry import GeneratorSpec

    instance("spec", spec, GeneratorSpec)
    if not spec.info.exports:
        raise InputError("spec", f": export writes the generators {', '.join(generators())}, "
                         f"got {spec.name!r}")
    if not spec.axis.is_rigid and not spec.info.takes("blocking"):
        raise InputError("spec", f": export writes {spec.name} on the rigid axis only (TOMPC "
                         f"and EOMPC on any model), got a {spec.axis.kind} model")
    if spec.info.takes("backend") and spec.option("backend") != "daqp":
        raise InputError("spec", f": the export solves its QPs with DAQP; the spec's backend is "
                         f"{spec.option('backend')!r} (use 'daqp')")
    if precision not in PRECISIONS:
        raise InputError("precision", f"must be one of {', '.join(PRECISIONS)}, got "
                                      f"{precision!r}")
    if precision == "single" and not spec.axis.is_rigid:
        raise InputError("precision", f": a {spec.axis.kind} model's {spec.name} exports in "
                         f"double precision only, got 'single' (its QPs' Hessians have "
                         f"condition numbers up to about 1e7, beyond a float's 6e-8: in float "
                         f"they fail and the step falls back; docs/export.md)")
    instance("force", force, bool)
    instance("build", build, bool)
    instance("linuxcnc", linuxcnc, bool)
    if linuxcnc and not spec.axis.is_rigid:
        raise InputError("linuxcnc", f": the HAL component wraps the rigid axis' exports (its "
                         f"demo and its test are the rigid axis'), got a {spec.axis.kind} model")
    if setup_cap is not None:
        _check_setup_cap(spec.name, precision, setup_cap)
    if n_max is not None:
        _check_n_max(spec.name, n_max)
    target, old = _check_out(out, force)
    sources = _daqp.find_sources(daqp_src)
    gen = spec.build()
    cap = getattr(gen, "iteration_cap", None)
    if not spec.axis.is_rigid and cap is not None:
        raise InputError("spec", f": a {spec.axis.kind} model's {spec.name} exports without an "
                         f"iteration cap, got iteration_cap = {cap} (its QPs are "
                         f"ill-conditioned: the C's and the Python's DAQP iterations differ by a "
                         f"few, and a capped step would decide otherwise than the Python's; "
                         f"docs/export.md)")
    blocking = getattr(gen, "blocking", None)
    if (n_max is None and precision == "single" and blocking is not None
            and blocking.fixed is None and blocking.n_max > single_n_max(spec.name)):
        n_max = single_n_max(spec.name)
    if n_max is not None:
        gen = _with_n_max(spec, gen, n_max)  # before anything is written
    data = collect(spec.name, gen, precision, SETUP_CAP if setup_cap is None else setup_cap)
    state_bytes, arena_bytes = _sizes(spec.name, data, precision)
    name = spec.name
    files = _files(name, data, sources, state_bytes, arena_bytes)
    if linuxcnc:
        from eomotion.core._version import __version__
        from eomotion.export._linuxcnc import hal_files

        headers = sorted(rel for rel in files if rel.endswith(".h"))
        files.update(hal_files(name, precision, __version__, data.values, headers))
    record = _record(spec, gen, data, sources, precision, (state_bytes, arena_bytes), files)
    _install(target, old, files, record)
    if build:
        build_export(target)
    return Path(out)


def _record(spec: GeneratorSpec, gen: Any, data: Any, sources: Any, precision: str,
            sizes: tuple[int, int], files: dict[str, str | Path]) -> dict[str, Any]:
    """The export's record (``eomotion_export.json``): what was exported, from what, when;
    ``sizes`` are the state's and the arena's bytes."""
    from eomotion.core._version import __version__

    state_bytes, arena_bytes = sizes
    return {"kind": KIND, "version": FORMAT, "generator": spec.name, "precision": precision,
            "spec": spec.to_dict(), "eomotion": __version__, "daqp": sources.version,
            "daqp_origin": sources.origin, "state_bytes": state_bytes,
            "arena_bytes": arena_bytes, "n_max": data.n_max, "dt": data.values["dt"],
            "setup_cap": data.values["setup_cap"],
            "blocking": (None if not hasattr(gen, "blocking") else
                         dataclasses.asdict(gen.blocking)),
            "axis": {k: data.values[k] for k in ("amax", "vmax", "ymax")},
            "model": None if spec.axis.is_rigid else spec.axis.to_dict(),
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "files": sorted(files)}


def _files(name: str, data: Any, sources: Any, state_bytes: int, arena_bytes: int
           ) -> dict[str, str | Path]:
    """The export of generator ``name``'s files, by path relative to its folder: a text to
    write, or a file to copy (DAQP's sources). ``data`` is the generator's
    :class:`~eomotion.export._data.ExportData`, ``sources`` DAQP's
    (:func:`eomotion.export._daqp.find_sources`)."""
    from eomotion.core._version import __version__
    from eomotion.export import _daqp
    from eomotion.export._build_files import TOOLCHAIN, cmake_lists, readme
    from eomotion.export._data import api_header, config_header, data_source

    files: dict[str, str | Path] = {}  # relative path -> text, or a file to copy
    runtime = importlib.resources.files("eomotion.export").joinpath("c")
    template = runtime.joinpath("eomotion_api.h.in").read_text(encoding="utf-8")
    files[f"include/eomotion_{name}.h"] = api_header(template, data, __version__, state_bytes)
    for item in sorted(runtime.iterdir(), key=lambda p: p.name):
        if item.is_file() and not item.name.endswith(".in") and not item.name.startswith("."):
            files[f"src/{item.name}"] = item.read_text(encoding="utf-8")
    files["src/eomotion_config.h"] = config_header(data, __version__, arena_bytes)
    files[f"src/eomotion_{name}_data.c"] = data_source(data, __version__)
    for h in sorted(sources.include.glob("*.h")):
        files[f"daqp/include/{h.name}"] = h
    for s in _daqp.SOURCES:
        files[f"daqp/src/{s}.c"] = sources.src / f"{s}.c"
    if sources.license is not None:
        files["daqp/LICENSE"] = sources.license
    files["CMakeLists.txt"] = cmake_lists(data, __version__)
    files["cmake/arm-none-eabi.cmake"] = TOOLCHAIN
    files["README.md"] = readme(data, __version__, sources.version, state_bytes, arena_bytes)
    return files


def _sizes(name: str, data: Any, precision: str) -> tuple[int, int]:
    """``(state_bytes, arena_bytes)`` of the runtime's layout for this export (``data``: its
    :class:`~eomotion.export._data.ExportData`)."""
    from eomotion.export import _layout

    model = (data.model_n, data.rows_max)
    return (int(_layout.state_bytes(name, data.n_max, precision, model)),
            int(_layout.arena_bytes(name, data.n_max, precision)))


# -- writing the folder: all or nothing, never over what is not ours -------------------------

def _check_out(out: str | os.PathLike, force: bool) -> tuple[Path, Path | None]:
    """The folder to write (absolute) and the earlier export it replaces (or None)."""
    if not isinstance(out, (str, os.PathLike)):
        raise InputTypeError("out", f"must be a folder path, got {type(out).__name__} {out!r}")
    if os.fspath(out) in ("", ".") or os.fspath(out).isspace():
        raise InputError("out", f"must name a new folder, got {os.fspath(out)!r}")
    p = Path(os.path.abspath(out))
    shown = repr(os.fspath(out))
    cwd = Path.cwd().resolve()
    if p.resolve() == cwd or p.resolve() in cwd.parents:
        raise InputError("out", f"{shown} is the current folder or holds it; name a new folder")
    if p.is_symlink():
        raise InputError("out", f"{shown} is a symbolic link; name the folder itself")
    if p.exists() or p.is_symlink():
        if not p.is_dir():
            raise InputError("out", f"{shown} exists and is not a folder")
        if not force:
            raise InputError("out", f"{shown} exists already; refusing to overwrite it",
                             allow="force")
        if not (p / MANIFEST).is_file():
            raise InputError("out", f"{shown} is not an eomotion export (no {MANIFEST}): refusing "
                                    f"to replace a folder eomotion did not write, even with force")
        try:
            read_record(p, any_version=True)
        except ValueError as exc:
            raise InputError("out", f"{shown}: refusing to replace it, its {MANIFEST} is not "
                                    f"an eomotion export's ({exc})") from None
        old: Path | None = p
    else:
        old = None
    ancestor = p.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir() or not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError("out", message=(
            f"folder {str(ancestor)!r} is not writable: cannot create out {shown}"))
    return p, old


def _install(target: Path, old: Path | None, files: dict[str, str | Path],
             record: dict[str, Any]) -> None:
    """Write ``files`` and the record into a temporary folder beside ``target``, then put it
    in place (replacing the export ``old``, carrying over what that export did not write)."""
    from eomotion.core._io import dumps_json

    text = dumps_json(record) + "\n"  # NaN refused before anything is written
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.tmp-"))
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write the export into {str(target)!r}: "
                                 f"{exc.strerror or exc}") from None
    try:
        for rel, content in files.items():
            dest = staging / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            if isinstance(content, Path):
                shutil.copyfile(content, dest)
            else:
                dest.write_text(content, encoding="utf-8")
        (staging / MANIFEST).write_text(text, encoding="utf-8")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(staging, 0o777 & ~umask)  # mkdtemp's 0700 would make the export private
        if old is None:
            staging.rename(target)
            return
        carry = _foreign(old)
        clash = [rel for rel in carry if (staging / rel).exists()]
        if clash:
            raise InputError("out", f"{str(target)!r} holds {clash[0]!r}, which the earlier export "
                                    f"did not write and this one would: move it away first")
        _swap(staging, target, carry)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


def _owned(folder: Path) -> set[str]:
    """The files the export in ``folder`` wrote (its record's list and the record)."""
    try:
        from eomotion.core._io import read_input_text  # a regular file only: a FIFO never blocks

        listed = json.loads(read_input_text(folder / MANIFEST, "export record")).get("files",
                                                                                     [])
    except (OSError, ValueError, AttributeError):
        listed = []
    return {str(f) for f in listed if isinstance(f, str) and _inside(str(f))} | {MANIFEST}


def _inside(rel: str) -> bool:
    """Whether ``rel`` is a plain relative path that stays inside its folder (a record that
    lists ``../x`` or ``/x`` never makes ``force`` touch them)."""
    p = Path(rel)
    return bool(rel) and not p.is_absolute() and ".." not in p.parts and not rel.startswith("~")


def _foreign(folder: Path) -> list[str]:
    """What in the export ``folder`` its export did not write, as relative paths: whole
    folders where nothing inside is the export's, else single files (and links)."""
    owned = _owned(folder)
    owned_dirs = {str(Path(f).parent.as_posix()) for f in owned}
    for d in list(owned_dirs):
        parts = d.split("/")
        owned_dirs.update("/".join(parts[:i]) for i in range(1, len(parts)))
    out: list[str] = []

    def walk(d: Path, rel: str) -> None:
        for entry in sorted(d.iterdir(), key=lambda e: e.name):
            r = f"{rel}{entry.name}"
            if entry.is_dir() and not entry.is_symlink():
                if r in owned_dirs:
                    walk(entry, r + "/")
                else:
                    out.append(r)
            elif r not in owned:
                out.append(r)

    walk(folder, "")
    return out


def _swap(staging: Path, target: Path, carry: list[str]) -> None:
    """Put ``staging`` in place of the export ``target``; move ``carry`` (what that export did
    not write) into the new one; delete only the earlier export's own files."""
    aside = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.old-"))
    os.rename(target, aside)  # onto the empty folder: POSIX renames a folder over an empty one
    try:
        os.rename(staging, target)
    except OSError:
        os.rename(aside, target)
        raise
    for rel in carry:
        dest = target / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.rename(aside / rel, dest)
    for rel in sorted(_owned(aside)):
        f = aside / rel
        if f.is_file() or f.is_symlink():
            f.unlink()
    for d in sorted((p for p in aside.rglob("*") if p.is_dir() and not p.is_symlink()),
                    key=lambda p: len(p.parts), reverse=True):
        try:
            d.rmdir()  # empty folders only: anything left is kept
        except OSError:
            pass
    try:
        aside.rmdir()
    except OSError:
        pass  # something unexpected is left there: kept, never deleted


# -- building --------------------------------------------------------------------------------

def build_export(folder: str | os.PathLike, *, jobs: int = 2) -> float:
    """Configure and build the export in ``folder`` with CMake into ``folder/build``
    (Release): ``cmake -S DIR -B DIR/build -DCMAKE_BUILD_TYPE=Release`` then ``cmake --build
    DIR/build -j jobs``.

    Returns
    -------
    float
        The time it took [s].

    Raises
    ------
    ValueError
        ``folder`` holds no export, or CMake is not installed.
    RuntimeError
        CMake or the compiler failed: the message ends with the tool's last lines.
    """
    from eomotion.core._checks import integer

    record = read_record(folder)
    integer("jobs", jobs, lo=1)
    cmake = shutil.which("cmake")
    if cmake is None:
        raise InputError("folder", message=(
            f"cmake was not found on PATH: install CMake >= 3.13 and a C compiler "
            f"to build {os.fspath(folder)!r} (or build it by hand, see its "
            f"README.md)"))
    src = Path(folder).resolve()
    build = src / BUILD_DIR
    t0 = time.perf_counter()
    for what, cmd in (("configuring", [cmake, "-S", str(src), "-B", str(build),
                                        "-DCMAKE_BUILD_TYPE=Release"]),
                      ("building", [cmake, "--build", str(build), "-j", str(jobs)])):
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, check=False,
                                  timeout=1800)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise RuntimeError(f"{what} the {record['generator']} export {str(src)!r} with "
                               f"CMake failed: {exc}") from None
        if proc.returncode != 0:
            lines = [ln.strip() for ln in (proc.stdout + "\n" + proc.stderr).splitlines()
                     if ln.strip()]
            raise RuntimeError(f"{what} the {record['generator']} export {str(src)!r} with "
                               f"CMake failed (exit {proc.returncode}): "
                               f"{' | '.join(lines[-6:])}")
    return time.perf_counter() - t0
