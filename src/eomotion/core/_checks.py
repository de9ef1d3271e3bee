"""Argument checks that raise an error a person can act on.

One rule everywhere in eomotion: **numbers only**. A value that is not a real number (a
``bool``, a ``str``, ``None``, a complex number, an array) raises
:class:`~eomotion.core.errors.InputTypeError` (a ``TypeError``) naming the argument and what it
got; a real number outside its allowed range raises :class:`~eomotion.core.errors.InputError`
(a ``ValueError``) naming the argument, the value and the range. Both carry the argument's
name as ``argument``. Python ``int``/``float`` and numpy real
scalars (``np.float64``, ``np.int32``, …) are accepted.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Mapping
from typing import Any

from eomotion.core.errors import InputError, InputTypeError

__all__ = ["InputError", "InputTypeError", "finite", "instance", "integer", "known_keys",
           "nonnegative", "path", "positive", "within"]


def _describe(value: object) -> str:
    """``'str '1.0''``-style description of what was received."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{type(value).__name__} {text}"


def _real(name: str, value: object) -> float:
    """``value`` as a float if it is a real number (not a bool), else ``TypeError``."""
    # bool is an Integral; numpy.bool_ is not a Real but is refused explicitly anyway
    if isinstance(value, bool) or type(value).__name__ == "bool_" \
            or not isinstance(value, numbers.Real):
        raise InputTypeError(name, f"must be a real number, got {_describe(value)}")
    return float(value)


def finite(name: str, value: float) -> float:
    """Return ``value`` as a float if it is a finite real number.

    Raises
    ------
    TypeError
        ``value`` is not a real number (bool, str, None, complex, array, …).
    ValueError
        ``value`` is NaN or infinite.
    """
    x = _real(name, value)
    if not math.isfinite(x):
        raise InputError(name, f"must be a finite number, got {value!r}")
    return x


def positive(name: str, value: float) -> float:
    """Return ``value`` as a float if it is finite and > 0 (else as :func:`finite`)."""
    x = finite(name, value)
    if x <= 0.0:
        raise InputError(name, f"must be > 0, got {value!r}")
    return x


def nonnegative(name: str, value: float) -> float:
    """Return ``value`` as a float if it is finite and >= 0 (else as :func:`finite`)."""
    x = finite(name, value)
    if x < 0.0:
        raise InputError(name, f"must be >= 0, got {value!r}")
    return x


def within(name: str, value: float, lo: float, hi: float, unit: str = "", *,
           note: str = "") -> float:
    """Return ``value`` as a float if it is finite and in the closed interval ``[lo, hi]``.

    ``unit`` (e.g. ``"m/s"``) is quoted in the message, and ``note`` (e.g. ``"(at least one
    period)"``, why the range is what it is) after the argument's name.
    """
    x = finite(name, value)
    if not lo <= x <= hi:
        u = f" {unit}" if unit else ""
        said = f"{note} " if note else ""
        raise InputError(name, f"{said}must be in [{lo:g}, {hi:g}]{u}, got {value!r}")
    return x


def integer(name: str, value: int, lo: int | None = None, hi: int | None = None) -> int:
    """Return ``value`` as an int if it is an integer (not a bool) in ``[lo, hi]``.

    ``None`` for ``lo`` or ``hi`` leaves that side open. numpy integer scalars are accepted.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputTypeError(name, f"must be an integer, got {_describe(value)}")
    n = int(value)
    if (lo is not None and n < lo) or (hi is not None and n > hi):
        if hi is None:
            rng = f">= {lo}"
        elif lo is None:
            rng = f"<= {hi}"
        else:
            rng = f"in [{lo}, {hi}]"
        raise InputError(name, f"must be an integer {rng}, got {value!r}")
    return n


def instance(name: str, value: Any, cls: type | tuple[type, ...], *,
             optional: bool = False) -> Any:
    """Return ``value`` if it is an instance of ``cls`` (or None when ``optional``).

    Raises ``TypeError`` naming the argument, the expected type(s) and what it got.
    """
    if optional and value is None:
        return value
    if not isinstance(value, cls):
        classes = cls if isinstance(cls, tuple) else (cls,)
        want = " or ".join(c.__name__ for c in classes) + (" or None" if optional else "")
        raise InputTypeError(name, f"must be {want}, got {_describe(value)}")
    return value


def path(name: str, value: Any, *, optional: bool = False) -> str | None:
    """Return ``value`` as a ``str`` if it is a non-empty path (``str`` or ``os.PathLike``).

    An empty string is an error, never "not given": ``None`` is (when ``optional``).
    """
    if optional and value is None:
        return None
    if not isinstance(value, (str, os.PathLike)):
        raise InputTypeError(name, f"must be a file path (str or os.PathLike), "
                        f"got {_describe(value)}")
    text = os.fspath(value)
    if not isinstance(text, str):
        raise InputTypeError(name, f"must be a str path, got {_describe(value)}")
    if text == "" or text.isspace():
        raise InputError(name, f"must be a file path, got the empty string {value!r}")
    return text


def known_keys(table: Mapping, source: str, prefix: str, allowed: set[str]) -> None:
    """Refuse a key a file's table does not know (a typo must not pass as a default): a
    ``ValueError`` naming ``source``, the key with its ``prefix`` and the allowed ones."""
    unknown = sorted(str(k) for k in table if k not in allowed)
    if unknown:
        raise InputError(source, f": unknown key {prefix}{unknown[0]} (allowed: "
                                 f"{', '.join(prefix + k for k in sorted(allowed))})")
