"""Writing result files safely: never over an earlier result unless asked, never half a file."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def check_writable(path: str | os.PathLike, *, overwrite: bool = False) -> Path:
    """Raise ``ValueError`` unless ``path`` can be written (folder exists, no file unless allowed)."""
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{str(p)!r} is a folder, expected a file path")
    if p.exists() and not overwrite:
        raise ValueError(f"{str(p)!r} exists already; refusing to overwrite it (use --force)")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ValueError(f"folder {str(parent)!r} of {str(p)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"folder {str(parent)!r} of {str(p)!r} is not writable")
    return p


def write_atomic(
    path: str | os.PathLike, write: Callable[[str], None], *, overwrite: bool = False
) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then rename it into place."""
    p = check_writable(path, overwrite=overwrite)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=p.suffix)
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would make results private
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def write_json(path: str | os.PathLike, data: object, *, overwrite: bool = False,
               indent: int | None = 2) -> Path:
    """Write ``data`` as JSON (indented unless ``indent=None``), atomically."""
    text = json.dumps(data, indent=indent) + "\n"
    return write_atomic(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"),
                        overwrite=overwrite)


def read_json(path: str | os.PathLike, what: str) -> object:
    """Parse a JSON file; a missing or unreadable one raises ``ValueError`` naming it."""
    p = Path(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(f"{what} {str(p)!r} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{what} {str(p)!r} is not readable JSON: {exc}") from None
