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
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path


def _shown(path: str | os.PathLike) -> str:
    return repr(os.fspath(path))


def check_writable(path: str | os.PathLike, *, overwrite: bool = False) -> Path:
    """Raise ``ValueError`` unless ``path`` can be written; return the real path to write.

    ``path`` may not be empty; if it exists it must be a regular file (or a link to one) and
    ``overwrite`` must be true; its folder must exist and be writable. A symbolic link is
    resolved: the returned path is its target.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__} "
                        f"{path!r}")
    if os.fspath(path) == "":
        raise ValueError("the output path is the empty string; name a file")
    real = Path(os.path.realpath(path))
    try:
        st = os.stat(real)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise ValueError(f"{_shown(path)} cannot be inspected: {exc.strerror}") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise ValueError(f"{_shown(path)} is a folder, expected a file path")
        if not stat.S_ISREG(st.st_mode):
            raise ValueError(f"{_shown(path)} exists and is not a regular file (a device, "
                             f"FIFO or socket); refusing to write to it")
        if not overwrite:
            raise ValueError(f"{_shown(path)} exists already; refusing to overwrite it "
                             f"(pass overwrite=True)")
    parent = real.parent
    # the folder written into: the link's target's for a symbolic link
    shown_parent = str(parent) if Path(path).is_symlink() else str(Path(path).parent)
    via = f" (the target of the link {_shown(path)})" if Path(path).is_symlink() else ""
    if not parent.is_dir():
        raise ValueError(f"folder {shown_parent!r} of {_shown(path)} does not exist{via}")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"folder {shown_parent!r} of {_shown(path)} is not writable{via}")
    return real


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
        raise ValueError(f"the result is not finite at {key!r} (NaN or infinity: "
                         f"the input drives the simulation out of its numerical range)"
                         ) from None


def write_json(path: str | os.PathLike, data: object, *, overwrite: bool = False,
               indent: int | None = 2) -> Path:
    """Write ``data`` as JSON (indented unless ``indent=None``), atomically; NaN is refused."""
    text = dumps_json(data, indent=indent) + "\n"
    return write_text(path, text, overwrite=overwrite)


def read_json(path: str | os.PathLike, what: str) -> object:
    """Parse a JSON file; a missing or unreadable one raises ``ValueError`` naming it.

    ``NaN``/``Infinity`` literals (not JSON) are refused too.
    """
    if os.fspath(path) == "":
        raise ValueError(f"{what} path is the empty string; name a file")
    p = Path(path)

    def _no_constant(name: str) -> float:
        raise ValueError(f"{name} is not a JSON number")

    try:
        return json.loads(p.read_text(encoding="utf-8"), parse_constant=_no_constant)
    except FileNotFoundError:
        raise ValueError(f"{what} {str(p)!r} does not exist") from None
    except IsADirectoryError:
        raise ValueError(f"{what} {str(p)!r} is a folder, expected a file") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"{what} {str(p)!r} is not readable JSON: {exc}") from None
