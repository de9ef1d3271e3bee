"""An export's folder as a record: the file that names it (:data:`MANIFEST`), where it is built
(:data:`BUILD_DIR`) and :func:`read_record`, which the writer (:func:`eomotion.export.export`)
and the reader of the built library (:class:`eomotion.export.compiled.Compiled`) share."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from eomotion.core.errors import InputError
from eomotion.export._data import PRECISIONS, generators

MANIFEST = "eomotion_export.json"
"""The record of an export, in its folder."""
KIND, FORMAT = "eomotion-export", 2
"""The record's ``kind`` and ``version`` (2: the setpoint's ``setups`` and the info's
``setup_cap``; a library of version 1 has other structs and is refused)."""
BUILD_DIR = "build"
"""Where :func:`build_export` builds (and :class:`Compiled` looks for the library)."""


def read_record(folder: str | os.PathLike, *, any_version: bool = False) -> dict[str, Any]:
    """The record (``eomotion_export.json``) of the export in ``folder``.

    Raises ``ValueError`` if ``folder`` holds no export of this format (``any_version``: of
    any format version, as ``export(..., force=True)`` replaces an older export).
    """
    from eomotion.core._io import read_json

    path = Path(folder) / MANIFEST
    if not path.is_file():
        raise InputError("folder", message=
            f"{os.fspath(folder)!r} is not an eomotion export (no {MANIFEST}); "
            f"write one with eomotion export --generator … --out DIR")
    data = read_json(path, "export record")
    if not isinstance(data, dict) or data.get("kind") != KIND:
        raise InputError("folder", message=
            f"{os.fspath(path)!r} is not an eomotion export record (kind "
            f"{KIND!r})")
    if data.get("version") != FORMAT and not (any_version and isinstance(data.get("version"),
                                                                         int)):
        raise InputError("folder", message=
            f"{os.fspath(path)!r} has format version {data.get('version')!r}; "
            f"this eomotion reads version {FORMAT}: export again")
    for key, kind in (("generator", str), ("precision", str), ("state_bytes", int),
                      ("files", list), ("axis", dict), ("dt", float)):
        if not isinstance(data.get(key), kind) or isinstance(data.get(key), bool):
            raise InputError("folder", message=f"{os.fspath(path)!r}: {key!r} is missing or not a "
                             f"{kind.__name__}")
    if data["generator"] not in generators() or data["precision"] not in PRECISIONS:
        raise InputError("folder", message=
            f"{os.fspath(path)!r}: generator {data['generator']!r} or precision "
            f"{data['precision']!r} unknown")
    return data
