"""Writing result files safely: never over an earlier result unless asked, never half a file.

Every file eomotion writes goes through :func:`write_atomic`:

- the path is resolved first, so a symbolic link is written *through* (its target is
  replaced, the link stays);
- an existing path that is not a regular file (a folder, a device, a FIFO, a socket) is
  refused, with or without ``overwrite``;
- the content goes to a temporary file in the target's own folder, is flushed to disk
  (``fsync``) and then renamed onto the target with ``os.replace`` (atomic on POSIX and
  Windows): a reader sees the old file or the new one, never a mixture;
- any error names the path the user gave, never the temporary file.

Every file eomotion reads at a user's word goes through :func:`open_input` (or
:func:`read_input_text`): only a regular file (or a link to one) is opened, never a device,
a FIFO or a folder (they could block for ever or never end), and no more than a size cap is
read (:data:`MAX_TEXT_BYTES` for JSON and TOML, :data:`MAX_CSV_BYTES` for logs).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import BinaryIO

from eomotion.core.errors import InputError, InputTypeError

MAX_TEXT_BYTES = 64 * 2**20
"""The largest JSON or TOML input read [bytes]: 64 MiB. The largest such file eomotion
writes is the PEOS tables, 2.1 MB at the shipped resolution (a tuning checkpoint and a model
are smaller): the cap leaves 30 times that room, and parsing the most it admits takes about a
second and well under 1 GB."""
MAX_CSV_BYTES = 256 * 2**20
"""The largest CSV log read [bytes]: 256 MiB, about 10 million rows of ``t, y, P`` (nearly
3 h at 1 kHz, months at 1 Hz). Identification holds about ten float64 columns of every row
(about 0.8 GB at the cap), what a laptop can spare."""


def _shown(path: str | os.PathLike) -> str:
    return repr(os.fspath(path))


def check_writable(path: str | os.PathLike, *, overwrite: bool = False) -> Path:
    """Raise ``ValueError`` unless ``path`` can be written; return the real path to write.

    ``path`` may not be empty; if it exists it must be a regular file (or a link to one) and
    ``overwrite`` must be true; its folder must exist and be writable. A symbolic link is
    resolved: the returned path is its target.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InputTypeError("path", f"must be a str or os.PathLike, got {type(path).__name__} "
                                     f"{path!r}")
    if os.fspath(path) == "":
        raise InputError("path", message="the output path is the empty string; name a file")
    real = Path(os.path.realpath(path))
    try:
        st = os.stat(real)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise InputError("path", message=(
            f"{_shown(path)} cannot be inspected: {exc.strerror}")) from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise InputError("path", message=f"{_shown(path)} is a folder, expected a file path")
        if not stat.S_ISREG(st.st_mode):
            raise InputError("path", message=(
                f"{_shown(path)} exists and is not a regular file (a device, "
                f"FIFO or socket); refusing to write to it"))
        if not overwrite:
            raise InputError("path", message=f"{_shown(path)} exists already; refusing to "
                                             f"overwrite it", allow="overwrite")
    parent = real.parent
    # the folder written into: the link's target's for a symbolic link
    shown_parent = str(parent) if Path(path).is_symlink() else str(Path(path).parent)
    via = f" (the target of the link {_shown(path)})" if Path(path).is_symlink() else ""
    if not parent.is_dir():
        raise InputError("path", message=(
            f"folder {shown_parent!r} of {_shown(path)} does not exist{via}"))
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError("path", message=(
            f"folder {shown_parent!r} of {_shown(path)} is not writable{via}"))
    return real


def stdout_reader_gone() -> bool:
    """Whether the reader of stdout has gone (``… | head`` ended): its pipe or socket polls
    as an error or a hang-up. True where that cannot be told (no ``poll``, no descriptor)."""
    import sys

    try:
        import select

        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
    except (AttributeError, OSError, ValueError):
        return True


def discard_stdout() -> None:
    """Point stdout's descriptor at the null device, so that what is still buffered for a
    reader that has gone is dropped at exit instead of raising there."""
    import sys

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no real stdout (embedded, tests)
        pass


def check_folder(path: str | os.PathLike, names: tuple[str, ...], *, overwrite: bool = False,
                 what: str = "folder") -> None:
    """Raise ``ValueError`` unless the files ``names`` can be written into the folder ``path``:
    an existing folder in which each may be written (:func:`check_writable`), or one that can
    be created (the nearest existing folder above it is writable, and nothing in the way is
    a file). Creates nothing."""
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise InputError(what, f"{_shown(path)} is a file, expected a folder")
        for name in names:
            check_writable(p / name, overwrite=overwrite)
        return
    ancestor = p.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir() or not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError(what, f"{_shown(path)}: cannot create the folder in "
                               f"{str(ancestor)!r} (not a writable folder)")


def write_atomic(
    path: str | os.PathLike, write: Callable[[str], None], *, overwrite: bool = False
) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then rename it into place.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write; a symbolic link is written through (see :func:`check_writable`).
    write : callable
        Writes the whole content into the file named by its argument.
    overwrite : bool
        Replace an existing regular file.

    Returns
    -------
    Path
        ``path`` as given (not the resolved one).

    Raises
    ------
    ValueError
        ``path`` may not be written (see :func:`check_writable`).
    OSError
        Writing failed (disk full, permissions…); its ``filename`` is ``path``.
    """
    real = check_writable(path, overwrite=overwrite)
    try:
        fd, tmp = tempfile.mkstemp(dir=real.parent, prefix=f".{real.name}.", suffix=".tmp")
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, os.fspath(path)) from None
    os.close(fd)
    try:
        try:
            write(tmp)
            try:
                mode = stat.S_IMODE(os.stat(real).st_mode)  # keep an existing file's mode
            except FileNotFoundError:
                umask = os.umask(0)
                os.umask(umask)
                mode = 0o666 & ~umask  # mkstemp's 0600 would make results private
            os.chmod(tmp, mode)
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, real)
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, os.fspath(path)) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_folder(real.parent)
    return Path(path)


def _fsync_folder(folder: Path) -> None:
    """Make the rename durable where the platform allows it (POSIX)."""
    with contextlib.suppress(OSError, AttributeError):
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_text(path: str | os.PathLike, text: str, *, overwrite: bool = False) -> Path:
    """Write ``text`` (UTF-8) atomically (see :func:`write_atomic`)."""
    def write(tmp: str) -> None:
        Path(tmp).write_text(text, encoding="utf-8")

    return write_atomic(path, write, overwrite=overwrite)


def nonfinite_key(data: object, where: str = "") -> str | None:
    """The key path (``a.b[2]``) of the first NaN or infinity in ``data``, or None."""
    if isinstance(data, float):
        return None if math.isfinite(data) else (where or "the value")
    if isinstance(data, dict):
        for k, v in data.items():
            found = nonfinite_key(v, f"{where}.{k}" if where else str(k))
            if found is not None:
                return found
    elif isinstance(data, (list, tuple)):
        for i, v in enumerate(data):
            found = nonfinite_key(v, f"{where}[{i}]")
            if found is not None:
                return found
    return None


def dumps_json(data: object, *, indent: int | None = 2) -> str:
    """``json.dumps`` that refuses NaN and infinity (they are not JSON) with a ``ValueError``
    naming the key that holds one."""
    try:
        return json.dumps(data, indent=indent, allow_nan=False)
    except ValueError:
        key = nonfinite_key(data)
        raise InputError("data", message=(
            f"the result is not finite at {key!r} (NaN or infinity: "
            f"the input drives the simulation out of its numerical range)"
            )) from None


def write_json(path: str | os.PathLike, data: object, *, overwrite: bool = False,
               indent: int | None = 2) -> Path:
    """Write ``data`` as JSON (indented unless ``indent=None``), atomically; NaN is refused."""
    text = dumps_json(data, indent=indent) + "\n"
    return write_text(path, text, overwrite=overwrite)


def _megabytes(n: int) -> str:
    return f"{n / 2**20:.3g} MiB"


def _refuse_kind(mode: int, what: str, shown: str) -> None:
    if stat.S_ISDIR(mode):
        raise InputError(what, f"{shown} is a folder, expected a file")
    if not stat.S_ISREG(mode):
        kind = ("a FIFO" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode)
                else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a file")
        raise InputError(what, f"{shown} is {kind}, not a regular file; refusing to read it")


class _Capped(io.RawIOBase):
    """A read-only file that refuses (``ValueError``) to yield more than ``limit`` bytes: the
    cap holds for a file that grows while it is read, or one whose size its file system does
    not tell (``/proc``)."""

    def __init__(self, fh: io.RawIOBase, limit: int, what: str, shown: str) -> None:
        super().__init__()
        self._fh, self._left, self._limit = fh, limit, limit
        self._what, self._shown = what, shown

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: bytearray | memoryview) -> int:  # type: ignore[override]
        # one byte more than is left tells a file at the cap from one beyond it
        view = memoryview(buffer).cast("B")[:self._left + 1]
        n = self._fh.readinto(view) or 0
        if n > self._left:
            raise InputError(self._what, f"{self._shown} is larger than "
                                         f"{_megabytes(self._limit)}, the most an input file "
                                         f"may be")
        self._left -= n
        return n

    def close(self) -> None:
        self._fh.close()
        super().close()


@contextlib.contextmanager
def open_input(path: str | os.PathLike, what: str, *, max_bytes: int | None = None
               ) -> Iterator[BinaryIO]:
    """Open a file the user named for reading, in binary; refuse anything else at once.

    Parameters
    ----------
    path : str or os.PathLike
        The file; a symbolic link is followed.
    what : str
        What the file is, for the messages ("power model file").
    max_bytes : int or None
        The most that may be read [bytes] (None: :data:`MAX_TEXT_BYTES`): a larger file is
        refused before it is read, and a read that would pass the cap raises too.

    Raises
    ------
    TypeError
        ``path`` is not a path.
    ValueError
        ``path`` is empty, missing, unreadable, a folder, a device, a FIFO or a socket (those
        are refused from a ``stat``, before any open or read that could block or never end),
        or larger than ``max_bytes``; the message names ``what`` and the path.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InputTypeError(what, f"must be a file path (str or os.PathLike), got "
                                   f"{type(path).__name__} {path!r}")
    if os.fspath(path) == "":
        raise InputError(what, "path is the empty string; name a file")
    shown = _shown(path)
    if max_bytes is None:
        max_bytes = MAX_TEXT_BYTES
    try:
        _refuse_kind(os.stat(path).st_mode, what, shown)  # a stat never blocks
        # O_NONBLOCK: a FIFO swapped in after the stat opens without waiting for a writer
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0)
                     | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0))
    except FileNotFoundError:
        raise InputError(what, f"{shown} does not exist") from None
    except IsADirectoryError:
        raise InputError(what, f"{shown} is a folder, expected a file") from None
    except OSError as exc:
        raise InputError(what, f"{shown} cannot be read: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        _refuse_kind(st.st_mode, what, shown)  # what was opened, not what was stat'ed
        if st.st_size > max_bytes:
            raise InputError(what, f"{shown} is {_megabytes(st.st_size)}, more than "
                                   f"{_megabytes(max_bytes)}, the most an input file may be")
        raw = io.FileIO(fd, "rb", closefd=True)  # closed with the reader below
    except BaseException:
        os.close(fd)
        raise
    with io.BufferedReader(_Capped(raw, max_bytes, what, shown)) as fh:
        try:
            yield fh
        except OSError as exc:
            raise InputError(what, f"{shown} cannot be read: {exc.strerror or exc}"
                                   ) from None


def read_input_text(path: str | os.PathLike, what: str, *,
                    max_bytes: int | None = None) -> str:
    """The UTF-8 text of an input file, checked as :func:`open_input` does; text that is not
    UTF-8 raises ``ValueError`` naming the file."""
    with open_input(path, what, max_bytes=max_bytes) as fh:
        data = fh.read()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(what, f"{_shown(path)} is not UTF-8 text: {exc}") from None


def read_toml(path: str | os.PathLike, what: str) -> tuple[dict, str]:
    """The table of a TOML input file and the file's name as errors say it
    (``"<what> '<path>'"``); a file that is not TOML raises ``ValueError`` naming it."""
    import tomllib

    source = f"{what} {os.fspath(path)!r}"
    text = read_input_text(path, what)
    try:
        return tomllib.loads(text), source
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, f": not valid TOML ({exc})") from None


def read_json(path: str | os.PathLike, what: str) -> object:
    """Parse a JSON file (read as :func:`read_input_text` does); a missing, unreadable or
    non-regular one raises ``ValueError`` naming it.

    ``NaN``/``Infinity`` literals (not JSON) are refused too.
    """
    with open_input(path, what) as fh:
        data = fh.read()

    def _no_constant(name: str) -> float:
        raise InputError(name, "is not a JSON number")

    try:
        return json.loads(data.decode("utf-8"), parse_constant=_no_constant)
    except ValueError as exc:
        raise InputError(what, f"{_shown(path)} is not readable JSON: {exc}") from None
