"""Argument checks that raise a `ValueError` a person can act on.

Every message names the argument, the value received and the allowed range.
"""

from __future__ import annotations

import math


def finite(name: str, value: float) -> float:
    """Return ``value`` as a float, or raise if it is not a finite number."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return x


def positive(name: str, value: float) -> float:
    """Return ``value`` if it is finite and > 0."""
    x = finite(name, value)
    if x <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return x


def nonnegative(name: str, value: float) -> float:
    """Return ``value`` if it is finite and >= 0."""
    x = finite(name, value)
    if x < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return x


def within(name: str, value: float, lo: float, hi: float, unit: str = "") -> float:
    """Return ``value`` if it is finite and in the closed interval [lo, hi]."""
    x = finite(name, value)
    if not lo <= x <= hi:
        u = f" {unit}" if unit else ""
        raise ValueError(f"{name} must be in [{lo:g}, {hi:g}]{u}, got {value!r}")
    return x
