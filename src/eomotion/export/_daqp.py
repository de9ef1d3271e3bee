"""Finding DAQP's C sources for an export: the source distribution of the installed version.

Nothing of DAQP is kept in eomotion. An export compiles the C sources of the daqp source
distribution whose version is the one installed (the solver the Python generators ran), found
in this order:

1. ``daqp_src`` (``--daqp-src``): a folder holding ``csrc/`` (an unpacked source
   distribution), or ``include/`` and ``src/`` (DAQP's own C tree, or the ``csrc`` folder), or
   the file ``daqp-<version>.tar.gz`` (or a folder holding it: ``pip download``'s ``-d``);
2. the environment variable ``EOMOTION_DAQP_SRC``, read as ``daqp_src``;
3. the cache ``$XDG_CACHE_HOME/eomotion/daqp-<version>/`` (default ``~/.cache``);
4. once, ``python -m pip download --no-deps --no-binary daqp daqp==<version>`` (its progress
   on stderr, at most :data:`DOWNLOAD_TIMEOUT_S`), unpacked into the cache.

What is found must be of the installed version (its ``PKG-INFO``, or the name
``daqp-<version>``); a given source that is not is refused, not passed over.
"""

from __future__ import annotations

import importlib.metadata
import os
import re
import shutil
import signal
import subprocess
import sys
import tarfile
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from eomotion.core.errors import InputError, Namer

SOURCES = ("api", "avi", "auxiliary", "bnb", "daqp", "daqp_prox", "eq_elim", "factorization",
           "hierarchical", "presolve", "utils")
"""DAQP's C files (``src/<name>.c``), as its ``setup.py`` compiles them."""
HEADERS = ("api", "auxiliary", "avi", "bnb", "constants", "daqp", "daqp_prox", "eq_elim",
           "factorization", "hierarchical", "presolve", "types", "utils")
"""DAQP's headers (``include/<name>.h``)."""
ENV = "EOMOTION_DAQP_SRC"
"""The environment variable read when no ``daqp_src`` is given."""
DOWNLOAD_TIMEOUT_S = 240.0
"""Longest wait for ``pip download`` [s]: about 25 s here, so room for a slow network."""
NOTE_EVERY_S = 15.0
"""How long ``pip download`` may be silent before a note says it is still at work [s]."""


@dataclass(frozen=True)
class DaqpSources:
    """DAQP's C sources of one version.

    Attributes
    ----------
    version : str
        Their version (the installed daqp's).
    include, src : Path
        The folders of the headers and of the ``.c`` files.
    license : Path or None
        DAQP's licence file (copied beside the sources).
    origin : str
        Where they were found (for the export's record).
    """

    version: str
    include: Path
    src: Path
    license: Path | None
    origin: str


SUPPORTED = (0, 11)
"""The DAQP minor version whose C API (``setup_daqp_main``, ``daqp_update_ldp``, the workspace
and its allocation) the runtime calls, and whose 11 source files the CMake compiles."""


def installed_version() -> str:
    """The version of the installed ``daqp`` package."""
    try:
        return importlib.metadata.version("daqp")
    except importlib.metadata.PackageNotFoundError:
        raise InputError("daqp", message=(
            "daqp is not installed (pip install daqp): the export compiles the "
            "sources of the installed version")) from None


def cache_root() -> Path:
    """``$XDG_CACHE_HOME/eomotion`` (default ``~/.cache/eomotion``)."""
    base = os.environ.get("XDG_CACHE_HOME") or ""
    root = Path(base) if base.strip() and os.path.isabs(base) else Path.home() / ".cache"
    return root / "eomotion"


def pip_command(version: str) -> str:
    """The command that fetches the sources, as the error messages print it."""
    return f"python -m pip download --no-deps --no-binary daqp daqp=={version} -d DIR"


def _hint(version: str, name: Namer) -> str:
    point = name("daqp_src")  # the library's name says the command line's option beside it
    point += "" if point.startswith("--") else " (--daqp-src)"
    return (f"fetch them with `{pip_command(version)}` and point {point} at DIR "
            f"or the unpacked daqp-{version}")


def find_sources(daqp_src: str | os.PathLike | None = None, *,
                 download: bool = True) -> DaqpSources:
    """DAQP's C sources of the installed version (see the module docstring for the order).

    Parameters
    ----------
    daqp_src : path or None
        Where they are; None: ``EOMOTION_DAQP_SRC``, the cache, then ``pip download``.
    download : bool
        Whether the last resort, ``pip download``, may be tried.

    Raises
    ------
    ValueError
        Not found, or not of the installed version: one line saying so and how to point the
        export at them.
    """
    version = installed_version()
    if tuple(int(x) for x in re.findall(r"\d+", version)[:2]) != SUPPORTED:
        raise InputError("daqp", message=(
            f"daqp {version} is installed; the export's runtime calls DAQP "
            f"{SUPPORTED[0]}.{SUPPORTED[1]}'s C API: pip install "
            f"'daqp=={SUPPORTED[0]}.{SUPPORTED[1]}.*'"))
    if daqp_src is not None:
        return _from_given(daqp_src, version, "daqp_src")
    env = os.environ.get(ENV, "")
    if env.strip():
        return _from_given(env, version, f"the environment variable {ENV}")
    cache = cache_root() / f"daqp-{version}"
    found = _layout(cache)
    if found is not None and _version_of(cache) == version:
        return _sources(found, version, f"cache {cache}")
    problem = "not in the cache"
    if download:
        problem = _download(version, cache)
        found = _layout(cache)
        if problem == "" and found is not None:
            return _sources(found, version, f"pip download into {cache}")
    raise InputError("daqp_src", say=lambda n: (
        f"{n('daqp_src')}: DAQP's C sources (daqp {version}, the installed version) were not "
        f"found ({problem}; none given, {ENV} unset, nothing in {cache}): {_hint(version, n)}"))


def _from_given(given: str | os.PathLike, version: str, what: str) -> DaqpSources:
    """The sources at a place the user named: refused (never passed over) if they are not
    there or of another version."""
    if not isinstance(given, (str, os.PathLike)) or os.fspath(given) == "":
        raise InputError("daqp_src", f"must be a folder or a daqp-<version>.tar.gz, got "
                                     f"{given!r}")
    p = Path(os.path.expanduser(os.fspath(given)))

    def shown(n: Namer) -> str:
        return f"{n(what)} {os.fspath(given)!r}"

    if p.is_dir():
        tarball = p / f"daqp-{version}.tar.gz"
        if _layout(p) is None and tarball.is_file():
            p = tarball  # pip download's folder
        elif _layout(p) is None and _layout(p / f"daqp-{version}") is not None:
            p = p / f"daqp-{version}"
    if p.exists() and not p.is_dir():  # a tarball: a regular file under the cap, never a FIFO
        from eomotion.core._io import open_input

        with open_input(p, what):
            pass
    if p.is_file():
        return _from_tarball(p, version, what, shown)
    if not p.exists():
        raise InputError(what, say=lambda n: (
            f"{shown(n)} does not exist: {_hint(version, n)}"))
    found = _layout(p)
    if found is None:
        raise InputError(what, say=lambda n: (
            f"{shown(n)} holds no DAQP C sources (csrc/, or include/ and src/ with "
            f"{', '.join(s + '.c' for s in SOURCES[:3])}, …): {_hint(version, n)}"))
    have = _version_of(p)
    if have is None:
        raise InputError(what, say=lambda n: (
            f"{shown(n)}: cannot tell the version of these DAQP sources (no PKG-INFO, not named "
            f"daqp-<version>); the installed daqp is {version}: {_hint(version, n)}"))
    if have != version:
        raise InputError(what, say=lambda n: (
            f"{shown(n)} holds DAQP {have}, the installed daqp is {version}: the export compiles "
            f"the installed version's sources; {_hint(version, n)}"))
    return _sources(found, version, str(p))


def _layout(folder: Path) -> tuple[Path, Path, Path | None] | None:
    """``(include, src, license)`` of a DAQP C tree in ``folder``, or None."""
    for root in (folder / "csrc", folder):
        inc, src = root / "include", root / "src"
        if all((inc / f"{h}.h").is_file() for h in HEADERS) and \
                all((src / f"{s}.c").is_file() for s in SOURCES):
            lic = next((d / "LICENSE" for d in (folder, root, folder.parent)
                        if (d / "LICENSE").is_file()), None)
            return inc, src, lic
    return None


def _sources(found: tuple[Path, Path, Path | None], version: str, origin: str) -> DaqpSources:
    return DaqpSources(version, found[0], found[1], found[2], origin)


def _version_of(folder: Path) -> str | None:
    """The version of the sources in ``folder``: ``PKG-INFO`` (of the folder or, for a
    ``csrc`` or C tree inside a distribution, of its parent), else a ``daqp-<v>`` name."""
    for d in (folder, folder.parent):
        info = d / "PKG-INFO"
        if info.is_file():
            try:
                text = info.read_text(encoding="utf-8", errors="replace")
            except OSError:
                continue
            m = re.search(r"^Name:\s*daqp\s*$.*?^Version:\s*(\S+)", text, re.M | re.S | re.I)
            if m:
                return m.group(1)
    for d in (folder, folder.parent):
        m = re.fullmatch(r"daqp-(\d[\w.+-]*)", d.name)
        if m:
            return m.group(1)
    return None


def _from_tarball(path: Path, version: str, what: str,
                  shown: Callable[[Namer], str]) -> DaqpSources:
    """Unpack ``daqp-<version>.tar.gz`` into the cache (once) and use it."""
    m = re.fullmatch(r"daqp-(.+)\.tar\.gz", path.name)
    if m is None:
        raise InputError(what, say=lambda n: (
            f"{shown(n)} is not a daqp-<version>.tar.gz: {_hint(version, n)}"))
    if m.group(1) != version:
        raise InputError(what, say=lambda n: (
            f"{shown(n)} is DAQP {m.group(1)}, the installed daqp is {version}: "
            f"{_hint(version, n)}"))
    cache = cache_root() / f"daqp-{version}"
    if _layout(cache) is None or _version_of(cache) != version:
        problem = _unpack(path, version, cache)
        if problem:
            raise InputError(what, say=lambda n: (
                f"{shown(n)} cannot be unpacked ({problem}): {_hint(version, n)}"))
    found = _layout(cache)
    if found is None:
        raise InputError(what, say=lambda n: (
            f"{shown(n)} holds no DAQP C sources (csrc/): {_hint(version, n)}"))
    return _sources(found, version, f"{path} (unpacked into {cache})")


def _unpack(tarball: Path, version: str, cache: Path) -> str:
    """Unpack the C sources, licence and PKG-INFO of a source distribution into ``cache``,
    atomically (a temporary folder renamed into place). Returns "" or what went wrong."""
    top = f"daqp-{version}/"
    try:
        cache.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=cache.parent, prefix=f".{cache.name}.tmp-"))
    except OSError as exc:
        return f"cannot write the cache {cache.parent}: {exc.strerror or exc}"
    try:
        with tarfile.open(tarball, "r:gz") as tar:
            members = [m for m in tar.getmembers()
                       if m.name.startswith(top) and (m.isfile() or m.isdir())
                       and ".." not in m.name.split("/")
                       and m.name[len(top):].split("/")[0] in ("csrc", "LICENSE", "PKG-INFO")]
            for member in members:
                member.name = member.name[len(top):]
            if hasattr(tarfile, "data_filter"):  # Python >= 3.11.4: no links out, no devices
                tar.extractall(tmp, members=members, filter="data")
            else:  # only regular files and folders were kept above
                tar.extractall(tmp, members=members)
        if _layout(tmp) is None:
            return f"no csrc/ with DAQP's C files under {top}"
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp's 0700: a cache like any other folder
        try:
            tmp.rename(cache)
        except OSError:
            if _layout(cache) is None:  # not another process that got there first
                raise
        return ""
    except (OSError, tarfile.TarError, EOFError) as exc:
        return f"{type(exc).__name__}: {exc}"
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _download(version: str, cache: Path) -> str:
    """``pip download`` the source distribution and unpack it into ``cache``. Returns "" or
    what went wrong, in a few words.

    Only daqp itself is taken as source (``--no-binary daqp``): pip still prepares its
    metadata, which runs the sdist's build backend in an isolated environment, and its build
    requirements (setuptools, wheel, Cython) then come as wheels; ``--no-binary :all:`` compiled
    Cython from source too (220 s to over 5 minutes, against about 25 s so). What it fetches and
    why is said on stderr, then pip's own lines follow there as they come.
    """
    _say(f"eomotion: fetching DAQP {version}'s C sources for the export (the source "
         f"distribution of the installed daqp, once, into {cache}) with pip download; "
         f"--daqp-src DIR skips this")
    with tempfile.TemporaryDirectory(prefix="eomotion-daqp-") as tmp:
        cmd = [sys.executable, "-m", "pip", "download", "--no-deps", "--no-binary", "daqp",
               "--prefer-binary", "--disable-pip-version-check", f"daqp=={version}",
               "-d", tmp]
        problem = _run_pip(cmd, DOWNLOAD_TIMEOUT_S, f"DAQP {version}")
        if problem:
            return problem
        tarball = Path(tmp) / f"daqp-{version}.tar.gz"
        if not tarball.is_file():
            return f"pip download wrote no daqp-{version}.tar.gz"
        return _unpack(tarball, version, cache)


def _say(line: str) -> None:
    """One line of progress on stderr (the export's stdout is its summary, or JSON)."""
    print(line, file=sys.stderr, flush=True)


def _run_pip(cmd: list[str], timeout: float, what: str) -> str:
    """Run ``cmd`` (pip), its output passed on to stderr line by line as it comes, and a note
    when it has been silent for ``NOTE_EVERY_S``; stopped, with all it started, after
    ``timeout`` [s] or an interrupt. Returns "" or what went wrong, in a few words."""
    lines: list[str] = []
    heard = [time.monotonic()]

    def relay(stream: IO[str]) -> None:
        for raw in stream:
            line = raw.rstrip()
            if line.strip():
                lines.append(line.strip())
                heard[0] = time.monotonic()
                _say(f"  {line}")

    env = dict(os.environ, PYTHONUNBUFFERED="1")
    start = time.monotonic()
    try:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, errors="replace",
                                env=env, start_new_session=True)
    except OSError as exc:
        return f"pip download could not start: {exc.strerror or exc}"
    reader = threading.Thread(target=relay, args=(proc.stdout,), daemon=True)
    reader.start()
    try:
        while True:
            left = start + timeout - time.monotonic()
            if left <= 0:
                _stop(proc)
                return f"pip download did not finish in {timeout:.0f} s"
            try:
                proc.wait(timeout=min(left, NOTE_EVERY_S))
                break
            except subprocess.TimeoutExpired:
                if time.monotonic() - heard[0] >= NOTE_EVERY_S:
                    _say(f"eomotion: still fetching {what} "
                         f"({time.monotonic() - start:.0f} s, at most {timeout:.0f} s)")
                    heard[0] = time.monotonic()
    finally:
        if proc.poll() is None:  # an interrupt: pip and its build environment go too
            _stop(proc)
        reader.join(timeout=5.0)
        if not reader.is_alive() and proc.stdout is not None:
            proc.stdout.close()
    if proc.returncode != 0:
        errors = [ln for ln in lines if ln.lower().startswith("error")]  # ERROR:, error:
        last = (errors or lines or [f"exit {proc.returncode}"])[-1]
        return f"pip download failed: {last}"
    return ""


def _stop(proc: subprocess.Popen) -> None:
    """Kill ``proc`` and the processes it started (its own session), and reap it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (OSError, AttributeError):  # gone already, or no process groups (Windows)
        proc.kill()
    proc.wait()
