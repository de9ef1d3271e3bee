"""The options of the shipped generators, as the registry checks, stores and writes them.

:class:`Option` describes one option a generator accepts (the ``accepts`` of
:func:`eomotion.generators.registry.register`); the values here are those of PEOS
(``tables``), EOMPC (``power``) and the MPCs (``backend``, ``blocking``, ``ts``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from eomotion.core import _checks
from eomotion.core.errors import InputError
from eomotion.core.power import PowerModel

BACKENDS = ("daqp", "qpoases")
"""QP solvers of TOMPC and EOMPC."""


def _same(value: Any) -> Any:
    return value


def _anything(name: str, value: Any) -> Any:
    return value


@dataclass(frozen=True)
class Option:
    """One option a generator accepts.

    Parameters
    ----------
    default : object
        Its value when not given (None: the generator's own default). A spec stores only the
        options given with another value.
    check : callable
        ``check(name, value) -> value``: the value to store, or ``TypeError``/``ValueError``
        naming ``name``, the value and what is allowed.
    encode, decode : callable
        The value to its JSON form and back (:meth:`GeneratorSpec.to_dict`, ``from_dict``).
    doc : str
        What it is, in a few words.
    """

    default: Any = None
    check: Callable[[str, Any], Any] = _anything
    encode: Callable[[Any], Any] = _same
    decode: Callable[[Any], Any] = _same
    doc: str = ""


def _power(name: str, value: Any) -> PowerModel:
    return _checks.instance(name, value, PowerModel)


def _tables(name: str, value: Any) -> Any:
    from eomotion.generators.peos.tables import PEOSTables

    return _checks.instance(name, value, PEOSTables)


def _backend(name: str, value: Any) -> str:
    if value not in BACKENDS:
        raise InputError(name, f"must be one of {', '.join(BACKENDS)}, got {value!r}")
    return str(value)


def _blocking(name: str, value: Any) -> Any:
    from eomotion.generators.mpc.blocking import Blocking

    return _checks.instance(name, value, Blocking)


def _ts(name: str, value: Any) -> float:
    return _checks.positive(name, value)


def _cap(name: str, value: Any) -> int:
    return _checks.integer(name, value, 1, 10 ** 6)


def _decode_power(data: Any) -> PowerModel:
    if not isinstance(data, dict):
        raise _checks.InputError("power", f"must be a power model's dict, got {data!r}")
    return PowerModel(**{k: data[k] for k in ("c0", "c1", "c2", "c3")})


def _decode_tables(data: Any) -> Any:
    from eomotion.generators.peos.tables import PEOSTables

    return PEOSTables.from_dict(data)


def _encode_blocking(b: Any) -> dict[str, Any]:
    import dataclasses

    out = dataclasses.asdict(b)
    out["fixed"] = None if b.fixed is None else list(b.fixed)
    return out


def _decode_blocking(data: Any) -> Any:
    from eomotion.generators.mpc.blocking import Blocking

    if not isinstance(data, dict):
        raise _checks.InputError("blocking", f"must be a Blocking's dict, got {data!r}")
    fixed = data.get("fixed")
    return Blocking(**{**data, "fixed": None if fixed is None else tuple(fixed)})


POWER = Option(None, _power, lambda p: p.to_dict(), _decode_power,
               "the energy objective (default PowerModel.table1(), or the meter's)")
TABLES = Option(None, _tables, lambda t: t.to_dict(), _decode_tables,
                "PEOS's lookup tables (default the shipped ones)")
BACKEND = Option("daqp", _backend, doc="the QP solver, one of " + ", ".join(BACKENDS))
BLOCKING = Option(None, _blocking, _encode_blocking, _decode_blocking,
                  "the horizons' blocking (default Blocking(): Nmax 35)")
TS = Option(None, _ts, doc="the sample time and update period [s] (default 0.01)")
ITERATION_CAP = Option(None, _cap, doc="DAQP iterations per step, over all its QPs (default "
                                       "25 on the rigid axis, none on other models)")
