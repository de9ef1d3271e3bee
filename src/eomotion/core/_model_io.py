"""A model's file form: :meth:`AxisModel.to_dict`, ``from_dict`` and ``load``
(:mod:`eomotion.core.models`)."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

from eomotion.core import _checks
from eomotion.core.errors import InputError

KINDS = ("rigid", "jerk_limited", "two_mass", "matrices")
"""The kinds of model, as written in a model file's ``"kind"``."""


def to_dict(model: Any) -> dict:
    """``model`` as a JSON-able dict ``{"kind": …, parameters…}``."""
    out: dict[str, Any] = {"kind": model.kind}
    for name, value in model.params:
        out[name] = [list(r) for r in value] if name == "a" else (
            list(value) if isinstance(value, tuple) else value)
    if "state_max" in out:  # no box: null (JSON has no infinity)
        out["state_max"] = [None if math.isinf(x) else x for x in out["state_max"]]
    return out


def from_dict(makers: Mapping[str, Callable[..., Any]], data: Any, source: str) -> Any:
    """A model of ``data`` (:func:`to_dict`'s form) by the maker of its kind; ``ValueError``
    naming ``source`` and the key."""
    if not isinstance(data, dict):
        raise InputError(source, f": expected a JSON object with a 'kind', got "
                                 f"{type(data).__name__}")
    kind = data.get("kind")
    if not isinstance(kind, str) or kind not in makers:
        raise InputError(source, f": 'kind' must be one of {', '.join(KINDS)}, got {kind!r}")
    args = {k: v for k, v in data.items() if k != "kind"}
    if isinstance(args.get("state_max"), list):
        args["state_max"] = [math.inf if x is None else x for x in args["state_max"]]
    try:
        return makers[kind](**args)
    except TypeError as exc:
        raise InputError(source, f": {exc}") from None
    except ValueError as exc:
        raise InputError(source, f": {exc}") from None


def load(from_data: Callable[..., Any], path: Any) -> Any:
    """Read a model file (JSON of :func:`to_dict`) through ``from_data(data, source=...)``."""
    import json

    from eomotion.core._io import read_input_text

    p = _checks.path("path", path)
    assert p is not None
    # only a regular file under the size cap (never a device, a FIFO or a folder)
    text = read_input_text(p, "model file")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError("path", message=f"model file {p} is not JSON: {exc}") from None
    return from_data(data, source=f"model file {p}")
