"""The generators by name: a table of what each one is built from and what it can do.

Every generator eomotion knows is one entry of this table, made by :func:`register`; the
CLI's choices and checks, the rally and its worker processes, ``move``, the bench and the
export all ask the table (:func:`info`) instead of comparing names. A generator is built
from a :class:`GeneratorSpec`: a frozen, picklable, JSON-able value of its name, the
:class:`~eomotion.core.models.AxisModel` it plans on and its options, each checked against
what the generator accepts.

Adding a generator
------------------
One module with the generator (a class of the protocol of :mod:`eomotion.generators.base`),
and one call; here PTOS with its period as an option::

    from eomotion.core.errors import InputError
    from eomotion.generators.ptos import PTOS
    from eomotion.generators.registry import GeneratorSpec, Option, register

    def period(name, value):  # an option's check: the value kept, or an error naming it
        if not 0.0 < value <= 0.01:
            raise InputError(name, f"must be in (0, 0.01] s, got {value!r}")
        return float(value)

    register("ptos-slow", lambda model, **options: PTOS(model.axis(), **options),
             kinds=("rigid",), accepts={"dt": Option(1e-3, period)}, deadline=False)
    GeneratorSpec("ptos-slow", dt=2e-3).build()   # and move, the rally, the contract test

``register(name, factory, *, kinds=("rigid",), accepts=None, deadline=True, adapts=False,
exports=False, label=None, argument=None, prepare=None, hint="", replace=False) ->
GeneratorInfo``:

- ``factory(model, **options) -> Generator``: ``model`` an ``AxisModel`` of one of ``kinds``;
  ``options`` those of the spec that differ from their default (an adapting generator is also
  given ``adapt=source``, a live model source: :meth:`GeneratorSpec.build`);
- ``kinds``: the ``AxisModel`` kinds it plans on (a spec on another is refused);
- ``accepts``: option name -> :class:`Option` (its default, check and JSON form); any other
  option is refused with a ``ValueError`` naming it. Whether a generator has a power-model
  objective, PEOS tables, a QP backend or horizons of blocks is whether it accepts ``power``,
  ``tables``, ``backend`` or ``blocking`` (:meth:`GeneratorInfo.takes`);
- ``deadline``: whether it uses the time to go (False: time-optimal, it ignores it);
- ``adapts``: whether it follows an online power model (``build(adapt=source)``);
- ``exports``: whether :func:`eomotion.export.export` writes it as C;
- ``label(spec) -> str``: its name in reports and tables (default the name in upper case);
- ``argument``: the option a name ``NAME:ARG`` sets (``compiled:DIR`` sets ``library``);
- ``prepare(model, options) -> (model, options)``: a last check of a spec (the compiled
  generator reads its export's record there); ``hint``: words added to a refused option's
  message.

The six shipped generators (PTOS, PEOS, TOMPC, EOMPC, RUCKIG, RUCKIG-JIT) are registered in
the table at the end of this module: the generator modules stay free of the registry (this
module imports them; they never import it, so there is no cycle) and their factories import
them only when one is built. Other packages register theirs where they live:
``eomotion.export`` registers ``compiled`` when it is imported, and a package may declare an
entry point in the group :data:`ENTRY_POINTS` (``[project.entry-points."eomotion.generators"]``,
``name = "package.module"`` or ``"package.module:function"``), which the table loads, once,
when it is asked about a name it does not hold (or lists its names): a worker process that
unpickles a spec finds such a generator the same way. ``tests/test_contract.py`` holds every
entry to the protocol's promises.
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from eomotion.core import _checks
from eomotion.core.axis import Axis
from eomotion.core.errors import InputError
from eomotion.core.models import KINDS, AxisModel, as_model
from eomotion.generators._options import (
    BACKEND,
    BACKENDS,
    BLOCKING,
    ITERATION_CAP,
    POWER,
    TABLES,
    TS,
    Option,
)
from eomotion.generators.base import Generator

ENTRY_POINTS = "eomotion.generators"
"""The entry-point group of generators other packages register (loaded lazily)."""

__all__ = ["BACKENDS", "ENTRY_POINTS", "GeneratorInfo", "GeneratorSpec", "Option",
           "argument_names", "build", "has_argument", "info", "kinds", "names", "plain_names",
           "register", "unregister", "which"]
@dataclass(frozen=True)
class GeneratorInfo:
    """An entry of the table: what :func:`register` was given (see the module's docstring)."""

    name: str
    factory: Callable[..., Generator]
    kinds: tuple[str, ...]
    accepts: Mapping[str, Option]
    deadline: bool
    adapts: bool
    exports: bool
    label_of: Callable[[GeneratorSpec], str] | None = None
    argument: str | None = None
    prepare: Callable[[AxisModel, dict[str, Any]], tuple[AxisModel, dict[str, Any]]] | None \
        = None
    hint: str = ""

    @property
    def label(self) -> str:
        """The name as reports write it (upper case)."""
        return self.name.upper()

    def takes(self, option: str) -> bool:
        """Whether the generator accepts ``option`` (``"power"``: it has a power-model
        objective; ``"tables"``: PEOS tables; ``"blocking"``: horizons of blocks)."""
        return option in self.accepts

    def plans_on(self, kind: str) -> bool:
        """Whether it plans on ``AxisModel`` models of ``kind``."""
        return kind in self.kinds


_TABLE: dict[str, GeneratorInfo] = {}
_PLUGINS_LOADED = False


def register(name: str, factory: Callable[..., Generator], *,
             kinds: tuple[str, ...] = ("rigid",), accepts: Mapping[str, Option] | None = None,
             deadline: bool = True, adapts: bool = False, exports: bool = False,
             label: Callable[[GeneratorSpec], str] | None = None, argument: str | None = None,
             prepare: Callable[[AxisModel, dict[str, Any]],
                               tuple[AxisModel, dict[str, Any]]] | None = None,
             hint: str = "", replace: bool = False) -> GeneratorInfo:
    """Enter the generator ``name`` in the table (see the module's docstring).

    ``name``: lower case letters, digits and ``-``, not yet registered (unless ``replace``).
    Returns the entry.
    """
    if not isinstance(name, str) or not name or name != name.lower() or not all(
            c.isalnum() or c == "-" for c in name):
        raise _checks.InputError("name",
            f"must be lower-case letters, digits and '-', got {name!r}")
    if name.endswith("-oracle"):  # the rally's oracle rows are NAME-ORACLE
        raise _checks.InputError("name", f"may not end in '-oracle' (the rally's oracle rows "
                                         f"are named so), got {name!r}")
    if name in _TABLE and not replace:
        raise _checks.InputError("name", f": a generator {name!r} is registered already")
    if not callable(factory):
        raise _checks.InputTypeError("factory", f"must be callable, got {type(factory).__name__}")
    if isinstance(kinds, str) or not kinds or any(k not in KINDS for k in kinds):
        raise _checks.InputError("kinds", f"must be a tuple of {', '.join(KINDS)}, got {kinds!r}")
    accepts = dict(accepts or {})
    bad = [k for k, v in accepts.items() if not isinstance(k, str) or not isinstance(v, Option)
           or k in ("name", "axis")]
    if bad:
        raise _checks.InputTypeError("accepts",
            f"must map option names (not 'name' or 'axis') to Option, "
            f"got {bad!r}")
    if argument is not None and argument not in accepts:
        raise ValueError(f"argument {argument!r} must be one of the accepted options")
    for flag, value in (("deadline", deadline), ("adapts", adapts), ("exports", exports)):
        _checks.instance(flag, value, bool)
    entry = GeneratorInfo(name, factory, tuple(kinds), types.MappingProxyType(accepts),
                          deadline, adapts, exports, label, argument, prepare, hint)
    _TABLE[name] = entry
    return entry


def unregister(name: str) -> None:
    """Remove ``name`` from the table (a test's toy generator)."""
    _TABLE.pop(name, None)


def _load_plugins() -> None:
    """Import every entry point of :data:`ENTRY_POINTS` once (each registers its own)."""
    global _PLUGINS_LOADED
    if _PLUGINS_LOADED:
        return
    _PLUGINS_LOADED = True
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINTS):
        if ep.name in _TABLE:
            continue
        loaded = ep.load()
        if callable(loaded) and not isinstance(loaded, types.ModuleType):
            loaded()


def _split(name: object) -> tuple[str, str | None]:
    """``NAME`` or ``NAME:ARG`` as (lower-case name, ARG or None)."""
    if not isinstance(name, str):
        raise _checks.InputTypeError("generator",
            f"must be a name, got {type(name).__name__} {name!r}")
    base, sep, arg = name.partition(":")
    return base.strip().lower(), (arg if sep else None)


def info(name: str) -> GeneratorInfo:
    """The entry of the generator ``name`` (any case; ``NAME:ARG`` names its ``NAME``)."""
    base, _ = _split(name)
    if base not in _TABLE:
        _load_plugins()
    if base not in _TABLE:
        raise _checks.InputError("generator",
            f"must be one of {', '.join(_choices())}, got {name!r}")
    return _TABLE[base]


def _choices() -> list[str]:
    return [n if e.argument is None else f"{n}:{e.argument.upper()}" for n, e in _TABLE.items()]


def names(*, plugins: bool = True) -> tuple[str, ...]:
    """Every registered name, in registration order (the shipped ones first), ``compiled``
    too; with ``plugins`` after loading the entry points (:data:`ENTRY_POINTS`)."""
    if plugins:
        _load_plugins()
    return tuple(_TABLE)


def plain_names() -> tuple[str, ...]:
    """The generators built from their name alone (no ``NAME:ARG``), in order."""
    return tuple(n for n in names() if _TABLE[n].argument is None)


def argument_names() -> tuple[str, ...]:
    """The generators named ``NAME:ARG`` (``compiled``), in order."""
    return tuple(n for n in names() if _TABLE[n].argument is not None)


def has_argument(name: object) -> bool:
    """Whether ``name`` is of the form ``NAME:ARG`` of a registered generator with an
    argument (``compiled:DIR``)."""
    if not isinstance(name, str) or ":" not in name:
        return False
    try:
        return info(name).argument is not None
    except ValueError:
        return False


def which(predicate: Callable[[GeneratorInfo], bool]) -> tuple[str, ...]:
    """The names whose entry satisfies ``predicate`` (e.g. ``lambda g: g.adapts``)."""
    return tuple(n for n in names() if predicate(_TABLE[n]))


def kinds(name: str) -> tuple[str, ...]:
    """The :class:`~eomotion.core.models.AxisModel` kinds the generator ``name`` (any case;
    ``compiled:DIR`` too) plans on."""
    return info(name).kinds


def _jmax_message(entry: GeneratorInfo) -> str:
    takers = ", ".join(which(lambda g: g.plans_on("jerk_limited")))
    return (f"jmax: the jerk limit is the model's: plan on AxisModel.jerk_limited(amax, vmax, "
            f"ymax, jmax) ({takers} plan on one; {entry.label} plans on "
            f"{' or '.join(entry.kinds)} models)")


class GeneratorSpec:
    """A generator as a value: its name, the model it plans on and its options.

    Parameters
    ----------
    name : str
        A registered name (:func:`names`, any case; stored in lower case), or ``NAME:ARG``
        for a generator with an argument (``compiled:DIR``: ``library`` = DIR).
    axis : Axis or AxisModel or None
        The model it plans on (an ``Axis`` is taken as its rigid model). Default the rigid
        axis. It must be of a kind the generator plans on (:func:`kinds`); the jerk limit is
        the model's (``AxisModel.jerk_limited``), for Ruckig as for the MPCs.
    options : mapping or None
        The generator's options (what its entry ``accepts``: EOMPC's ``power``, PEOS's
        ``tables``, the MPCs' ``backend``, ``blocking`` and ``ts``, …); also given as
        keywords. Any other is refused with a ``ValueError`` naming it.

    Attributes
    ----------
    options : mapping
        The options given with another value than their default (read-only). An accepted
        option also reads as an attribute (``spec.power``: given or default).
    """

    __slots__ = ("_axis", "_name", "_options")

    def __init__(self, name: str, axis: Axis | AxisModel | None = None,
                 options: Mapping[str, Any] | None = None, **more: Any) -> None:
        base, arg = _split(name)
        entry = info(name)
        if options is not None and not isinstance(options, Mapping):
            raise _checks.InputTypeError("options",
                f"must be a mapping of option names to values, got "
                f"{type(options).__name__}")
        given = dict(options or {})
        clash = sorted(set(given) & set(more))
        if clash:
            raise InputError(clash[0], message=
                f"{', '.join(clash)}: given twice, in options and as a keyword")
        given.update(more)
        given = {k: v for k, v in given.items() if v is not None}  # None: not given
        if arg is not None:
            if entry.argument is None:
                raise InputError("generator", message=
                    f"generator {name!r}: {entry.label} takes no argument "
                    f"({base}, not {base}:…)")
            if entry.argument in given:
                raise InputError("generator", message=
                    f"generator {name!r}: give the {entry.argument} once, as "
                    f"{base}:{entry.argument.upper()} or as {entry.argument}, "
                    f"not both")
            given[entry.argument] = arg
        if "jmax" in given and "jmax" not in entry.accepts:
            if given["jmax"] == math.inf:
                del given["jmax"]
            else:
                raise InputError("jmax", message=_jmax_message(entry))
        unknown = sorted(k for k in given if k not in entry.accepts)
        if unknown:
            took = ", ".join(entry.accepts) or "none"
            raise InputError(unknown[0], message=
                f"{', '.join(unknown)}: not an option of {entry.label} (it "
                f"accepts: {took})" + (f"; {entry.hint}" if entry.hint else ""))
        stored = {}
        for key, opt in entry.accepts.items():
            if key not in given:
                continue
            value = opt.check(key, given[key])
            if value is None or (isinstance(value, (str, int, float)) and value == opt.default
                                 and type(value) is type(opt.default)):
                continue
            stored[key] = value
        if axis is not None and not isinstance(axis, Axis | AxisModel):
            raise _checks.InputTypeError("axis", f"must be an Axis or an AxisModel, got "
                            f"{type(axis).__name__}")
        model = as_model(axis)
        if entry.prepare is not None:
            model, stored = entry.prepare(model, stored)
        if not entry.plans_on(model.kind):
            raise _checks.InputError("axis",
                f": {entry.label} plans on {' or '.join(entry.kinds)} models "
                f"only, got a {model.kind} model (TOMPC and EOMPC plan on any "
                f"model)")
        object.__setattr__(self, "_name", entry.name)
        object.__setattr__(self, "_axis", model)
        object.__setattr__(self, "_options", types.MappingProxyType(stored))

    # -- the value ---------------------------------------------------------------------

    @property
    def name(self) -> str:
        """The registered name (lower case; ``compiled`` for ``compiled:DIR``)."""
        return self._name

    @property
    def axis(self) -> AxisModel:
        """The model it plans on."""
        return self._axis

    @property
    def model(self) -> AxisModel:
        """The model it plans on (as :attr:`axis`)."""
        return self._axis

    @property
    def options(self) -> Mapping[str, Any]:
        """The options given with another value than their default (read-only)."""
        return self._options

    @property
    def info(self) -> GeneratorInfo:
        """Its entry of the table: what it can do."""
        return info(self._name)

    def option(self, key: str) -> Any:
        """The option ``key``: as given, else its default; ``ValueError`` if the generator
        does not accept it."""
        entry = self.info
        if key not in entry.accepts:
            raise InputError(key, message=f"{key}: not an option of {entry.label} (it accepts: "
                             f"{', '.join(entry.accepts) or 'none'})")
        return self._options.get(key, entry.accepts[key].default)

    def __getattr__(self, key: str) -> Any:
        if key.startswith("_"):
            raise AttributeError(key)
        try:
            entry = info(object.__getattribute__(self, "_name"))
        except (AttributeError, ValueError):
            raise AttributeError(key) from None
        if key not in entry.accepts:
            raise AttributeError(f"{type(self).__name__} of {entry.label} has no attribute "
                                 f"{key!r} (its options: {', '.join(entry.accepts) or 'none'})")
        return self._options.get(key, entry.accepts[key].default)

    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError(f"a GeneratorSpec is frozen (cannot set {key!r}); make another "
                             f"with replace()")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GeneratorSpec):
            return NotImplemented
        return (self._name, self._axis, dict(self._options)) == (
            other._name, other._axis, dict(other._options))

    def __hash__(self) -> int:  # as a frozen value's (TypeError for unhashable options)
        return hash((self._name, self._axis, tuple(sorted(self._options.items()))))

    def __repr__(self) -> str:
        opts = "".join(f", {k}={v!r}" for k, v in self._options.items())
        return f"GeneratorSpec({self._name!r}, {self._axis!r}{opts})"

    def __reduce__(self) -> tuple[Any, ...]:
        # rebuilt through __init__ in a worker: the entry is looked up (and a plugin
        # loaded) there
        return (_rebuild, (self._name, self._axis, dict(self._options)))

    @property
    def label(self) -> str:
        """The name as reports write it (upper case; ``EOMPC-C`` for a compiled EOMPC)."""
        entry = self.info
        return entry.label_of(self) if entry.label_of is not None else entry.label

    def replace(self, axis: Axis | AxisModel | None = None, **options: Any) -> GeneratorSpec:
        """The spec with another model and/or options (an option given None returns to its
        default)."""
        merged = {**self._options, **options}
        return GeneratorSpec(self._name, self._axis if axis is None else axis,
                             {k: v for k, v in merged.items() if v is not None})

    def with_defaults(self, **offered: Any) -> GeneratorSpec:
        """The spec with each ``offered`` option that the generator accepts and the spec
        leaves at its default (None offers nothing); the others are ignored. The rally offers
        its power model (EOMPC's objective) and tables (PEOS's) to every generator so."""
        entry = self.info
        take = {k: v for k, v in offered.items()
                if v is not None and k in entry.accepts and k not in self._options}
        return self.replace(**take) if take else self

    def build(self, *, adapt: Any = None) -> Generator:
        """A fresh generator. ``adapt`` (a model source, ``model() -> PowerModel``) is handed
        to a generator that adapts (:attr:`GeneratorInfo.adapts`); refused by the others."""
        entry = self.info
        if adapt is None:
            return entry.factory(self._axis, **self._options)
        if not entry.adapts:
            raise _checks.InputError("adapt", f"needs a generator with a power model to adapt "
                             f"({', '.join(which(lambda g: g.adapts))}), got {self._name}")
        return entry.factory(self._axis, **self._options, adapt=adapt)

    # -- JSON --------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The spec as a JSON-able dict: ``name``, ``axis`` and the options given."""
        entry = self.info
        return {"name": self._name, "axis": self._axis.to_dict(),
                **{k: entry.accepts[k].encode(v) for k, v in self._options.items()}}

    @classmethod
    def from_dict(cls, data: Any) -> GeneratorSpec:
        """The spec of :meth:`to_dict`; also of earlier eomotion's, which wrote ``power``,
        ``tables``, ``jmax`` and ``backend`` for every generator (at their defaults for those
        that do not take them, and Ruckig's jerk limit as ``jmax`` beside a rigid axis)."""
        if not isinstance(data, dict) or not isinstance(data.get("name"), str):
            raise InputError("data", message=
                f"a generator spec must be a dict with a 'name', got {data!r}")
        entry = info(data["name"])
        model = AxisModel.from_dict(data["axis"]) if data.get("axis") else AxisModel.rigid()
        options: dict[str, Any] = {}
        for key, value in data.items():
            if key in ("name", "axis"):
                continue
            legacy_default = value is None or (key == "backend" and value == "daqp")
            if key not in entry.accepts and key in _LEGACY and legacy_default:
                continue  # an earlier eomotion's field of another generator, at its default
            if key == "jmax" and "jmax" not in entry.accepts:
                model = _jerk_model(entry, model, value)
                continue
            opt = entry.accepts.get(key)
            if opt is None:
                options[key] = value  # refused, by name, below
            else:
                options[key] = None if value is None else opt.decode(value)
        try:
            return cls(data["name"], model, options)
        except ValueError as exc:
            raise InputError(getattr(exc, "argument", "data"), message=
                f"generator spec: {exc}") from None


_LEGACY = ("power", "tables", "jmax", "backend")
"""The fields earlier eomotion wrote into every spec."""


def _rebuild(name: str, axis: AxisModel, options: dict[str, Any]) -> GeneratorSpec:
    return GeneratorSpec(name, axis, options)


def _jerk_model(entry: GeneratorInfo, model: AxisModel, jmax: Any) -> AxisModel:
    """An earlier spec's ``jmax`` (Ruckig's jerk limit) as the model's."""
    j = _checks._real("jmax", jmax)
    if math.isinf(j) and j > 0:
        return model
    if not entry.plans_on("jerk_limited"):
        raise InputError("jmax", message=f"generator spec: {_jmax_message(entry)}")
    if model.kind == "jerk_limited":
        j = min(j, model.jmax)
    elif not model.is_rigid:
        raise InputError("jmax", message=f"generator spec: jmax {j:g} beside a {model.kind} model")
    return AxisModel.jerk_limited(model.amax, model.vmax, model.ymax, j)


def build(name: str, axis: Axis | AxisModel | None = None, **options: Any) -> Generator:
    """A fresh generator: ``GeneratorSpec(name, axis, options).build()``."""
    return GeneratorSpec(name, axis, options).build()


def __getattr__(attr: str) -> Any:
    if attr == "NAMES":  # the names of the moment (a plugin may have added some)
        return plain_names()
    raise AttributeError(f"module {__name__!r} has no attribute {attr!r}")


# -- the shipped generators -----------------------------------------------------------------

def _rigid(model: AxisModel) -> Axis | AxisModel:
    """The rigid generators' own value of a rigid model's limits (an ``Axis``)."""
    return model.axis() if model.is_rigid else model


def _ptos(model: AxisModel) -> Generator:
    from eomotion.generators.ptos import PTOS

    return PTOS(model.axis())


def _peos(model: AxisModel, **options: Any) -> Generator:
    from eomotion.generators.peos.law import PEOS

    return PEOS(model.axis(), **options)


def _peos_paper(model: AxisModel, **options: Any) -> Generator:
    from eomotion.generators.peos.law import PEOS

    return PEOS.paper(model.axis(), **options)


def _tompc(model: AxisModel, **options: Any) -> Generator:
    from eomotion.generators.mpc.two_layer import TOMPC

    return TOMPC(_rigid(model), **options)


def _eompc(model: AxisModel, **options: Any) -> Generator:
    from eomotion.generators.mpc.two_layer import EOMPC

    return EOMPC(_rigid(model), **options)


def _ruckig(model: AxisModel) -> Generator:
    from eomotion.generators.ruckig_gen import RuckigGenerator

    return RuckigGenerator(_rigid(model))


def _ruckig_jit(model: AxisModel) -> Generator:
    from eomotion.generators.ruckig_gen import RuckigGenerator

    return RuckigGenerator(_rigid(model), just_in_time=True)


_MPC = {"backend": BACKEND, "blocking": BLOCKING, "ts": TS, "iteration_cap": ITERATION_CAP}
register("ptos", _ptos, deadline=False, exports=True)
register("peos", _peos, accepts={"tables": TABLES}, exports=True)
register("tompc", _tompc, kinds=KINDS, accepts=_MPC, deadline=False, exports=True)
register("eompc", _eompc, kinds=KINDS, accepts={"power": POWER, **_MPC}, adapts=True,
         exports=True)
register("ruckig", _ruckig, kinds=("rigid", "jerk_limited"), deadline=False)
register("ruckig-jit", _ruckig_jit, kinds=("rigid", "jerk_limited"))
register("peos-paper", _peos_paper, accepts={"tables": TABLES})
