"""Every generator eomotion ships, by name, and the value that builds one.

:class:`GeneratorSpec` is a frozen, serialisable description of a generator (its name and the
values that shape it: the axis model it plans on, EOMPC's power model, PEOS's tables, Ruckig's
jerk limit, the QP backend); :meth:`GeneratorSpec.build` constructs a fresh one. The CLI, the
rally and its worker processes, ``simulate-log`` and the bench all build from it. A generator
added to eomotion is added here, and the contract test (``tests/test_contract.py``) then holds
it to the protocol's promises.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from eomotion.core import _checks
from eomotion.core.axis import Axis
from eomotion.core.models import AxisModel, as_model
from eomotion.core.power import PowerModel
from eomotion.generators.base import Generator
from eomotion.generators.peos.tables import PEOSTables

NAMES = ("ptos", "peos", "tompc", "eompc", "ruckig", "ruckig-jit")
"""The generators, by their names (case-insensitive; reports write them in upper case)."""

COMPILED = "compiled"
"""The name of an exported generator's built C (:class:`eomotion.export.Compiled`), given as
``compiled:DIR`` (DIR: the export's folder)."""

BACKENDS = ("daqp", "qpoases")
"""QP solvers of TOMPC and EOMPC."""


@dataclass(frozen=True)
class GeneratorSpec:
    """A generator as a value: what :meth:`build` needs to construct a fresh one.

    Parameters
    ----------
    name : str
        One of :data:`NAMES` (case-insensitive; stored in lower case).
    axis : AxisModel
        The model it plans on (an ``Axis`` is taken as its rigid model). Default the rigid
        axis. PTOS and PEOS plan on the rigid axis only, Ruckig on the rigid or jerk-limited
        one (whose ĵ it takes); TOMPC and EOMPC on any.
    power : PowerModel or None
        EOMPC's objective (default ``PowerModel.table1()``); not used by the others.
    tables : PEOSTables or None
        PEOS's tables (default the shipped ones); not used by the others.
    jmax : float
        Ruckig's jerk limit [m/s³] on the rigid axis (``inf``: none).
    backend : str
        QP solver of TOMPC and EOMPC, one of :data:`BACKENDS`.
    library : str or None
        The export folder of a compiled generator: the name ``compiled:DIR`` sets it (to DIR,
        made absolute, so that worker processes find it) and stores the name ``compiled``.
        Its axis is the export's (an ``axis`` given must be that one or the default); power,
        tables, jmax and backend are fixed in the export and may not be given.
    """

    name: str
    axis: AxisModel = field(default_factory=AxisModel.rigid)
    power: PowerModel | None = None
    tables: PEOSTables | None = None
    jmax: float = math.inf
    backend: str = "daqp"
    library: str | None = None
    _record: dict[str, Any] | None = field(default=None, init=False, repr=False,
                                           compare=False)

    def __post_init__(self) -> None:
        if is_compiled(self.name):
            if self.library is not None:
                raise _checks.InputError("library", message=(
                    f"generator {self.name!r}: give the folder once, as "
                    f"compiled:DIR or as library, not both"))
            object.__setattr__(self, "library", self.name[len(COMPILED) + 1:])
            object.__setattr__(self, "name", COMPILED)
        if isinstance(self.name, str) and self.name.lower() == COMPILED:
            object.__setattr__(self, "name", COMPILED)
            self._check_compiled()
            return
        if not isinstance(self.name, str) or self.name.lower() not in NAMES:
            raise _checks.InputError("generator", (
                f"must be one of {', '.join(NAMES)} or "
                f"{COMPILED}:DIR, got {self.name!r}"))
        if self.library is not None:
            raise _checks.InputError("library", (
                f": only the generator {COMPILED} has one, got "
                f"{self.library!r} for {self.name!r}"))
        object.__setattr__(self, "name", self.name.lower())
        if self.axis is not None and not isinstance(self.axis, Axis | AxisModel):
            raise _checks.InputTypeError("axis", f"must be an Axis or an AxisModel, got "
                                                 f"{type(self.axis).__name__}")
        object.__setattr__(self, "axis", as_model(self.axis))
        _checks.instance("power", self.power, PowerModel, optional=True)
        _checks.instance("tables", self.tables, PEOSTables, optional=True)
        jmax = _checks._real("jmax", self.jmax)
        if not jmax > 0:
            raise _checks.InputError("jmax", f"must be > 0 (or inf) [m/s³], got {self.jmax!r}")
        if self.backend not in BACKENDS:
            raise _checks.InputError("backend", f"must be one of {', '.join(BACKENDS)}, "
                                                f"got {self.backend!r}")

    def _check_compiled(self) -> None:
        """A compiled generator: its folder holds an export; the rest is fixed in it."""
        import os

        from eomotion.export import read_record

        lib = self.library
        if not isinstance(lib, str) or lib.strip() == "":
            raise _checks.InputError("library", message=(
                f"generator {COMPILED} needs the export's folder: "
                f"{COMPILED}:DIR, got {lib!r}"))
        object.__setattr__(self, "library", os.path.abspath(os.path.expanduser(lib)))
        record = read_record(lib)
        axis = record["axis"]
        model = AxisModel.rigid(float(axis["amax"]), float(axis["vmax"]), float(axis["ymax"]))
        given = as_model(self.axis)
        if given != model and given != AxisModel.rigid():
            raise _checks.InputError("axis", (
                f": the compiled {record['generator']} of {lib!r} plans on "
                f"the axis of its export (amax {model.amax:g}, vmax "
                f"{model.vmax:g}, ymax {model.ymax:g}); export again for another"))
        object.__setattr__(self, "axis", model)
        fixed = [k for k, v in (("power", self.power), ("tables", self.tables))
                 if v is not None] + (["jmax"] if self.jmax != math.inf else []) + (
            ["backend"] if self.backend != "daqp" else [])
        if fixed:
            raise _checks.InputError(fixed[0], message=(
                f"{', '.join(fixed)}: the compiled {record['generator']} of "
                f"{lib!r} has them fixed in its export; export again to change "
                f"them"))
        object.__setattr__(self, "_record", record)

    @property
    def label(self) -> str:
        """The name as reports write it (upper case; ``EOMPC-C`` for a compiled EOMPC,
        ``EOMPC-C32`` in single precision)."""
        if self.name == COMPILED:
            record = self._record or {}
            bits = "32" if record.get("precision") == "single" else ""
            return f"{str(record.get('generator')).upper()}-C{bits}"
        return self.name.upper()

    def build(self) -> Generator:
        """A fresh generator."""
        from eomotion.generators.mpc.two_layer import EOMPC, TOMPC
        from eomotion.generators.peos.law import PEOS
        from eomotion.generators.ptos import PTOS
        from eomotion.generators.ruckig_gen import RuckigGenerator

        if self.name == COMPILED:
            from eomotion.export.compiled import Compiled

            assert self.library is not None
            return Compiled(self.library)
        axis: Axis | AxisModel = self.axis
        if self.axis.is_rigid:
            axis = self.axis.axis()  # the rigid generators' own value of the same limits
        elif self.name in ("ptos", "peos"):
            raise _checks.InputError("axis", (
                f": {self.label} plans on the rigid axis only, got a "
                f"{self.axis.kind} model (TOMPC and EOMPC plan on any model)"))
        if self.name == "ptos":
            return PTOS(self.axis.axis())
        if self.name == "peos":
            return PEOS(self.axis.axis(), tables=self.tables)
        if self.name == "tompc":
            return TOMPC(axis, backend=self.backend)
        if self.name == "eompc":
            return EOMPC(axis, power=self.power, backend=self.backend)
        return RuckigGenerator(axis, jmax=self.jmax, just_in_time=self.name == "ruckig-jit")

    def to_dict(self) -> dict[str, Any]:
        """The spec as a JSON-able dict (tables and power model inline; ``library`` only for a
        compiled generator)."""
        out = {"name": self.name, "axis": self.axis.to_dict(),
               "power": None if self.power is None else self.power.to_dict(),
               "tables": None if self.tables is None else self.tables.to_dict(),
               "jmax": None if math.isinf(self.jmax) else self.jmax,
               "backend": self.backend}
        if self.library is not None:
            out["library"] = self.library
        return out

    @classmethod
    def from_dict(cls, data: Any) -> GeneratorSpec:
        """The spec of :meth:`to_dict`."""
        if not isinstance(data, dict) or "name" not in data:
            raise _checks.InputError("data", message=(
                f"a generator spec must be a dict with a 'name', got {data!r}"))
        unknown = set(data) - {"name", "axis", "power", "tables", "jmax", "backend", "library"}
        if unknown:
            raise _checks.InputError("data", message=(
                f"generator spec: unknown keys {sorted(unknown)}"))
        power = data.get("power")
        tables = data.get("tables")
        return cls(data["name"],
                   AxisModel.from_dict(data["axis"]) if data.get("axis") else AxisModel.rigid(),
                   None if power is None else PowerModel(
                       **{k: power[k] for k in ("c0", "c1", "c2", "c3")}),
                   None if tables is None else PEOSTables.from_dict(tables),
                   math.inf if data.get("jmax") is None else data["jmax"],
                   data.get("backend", "daqp"), data.get("library"))


def is_compiled(name: object) -> bool:
    """Whether ``name`` is of the form ``compiled:DIR``."""
    return isinstance(name, str) and name[:len(COMPILED) + 1].lower() == COMPILED + ":"


def build(name: str, axis: Axis | AxisModel | None = None, *, power: PowerModel | None = None,
          tables: PEOSTables | None = None, jmax: float = math.inf,
          backend: str = "daqp") -> Generator:
    """A fresh generator: ``GeneratorSpec(name, axis, …).build()`` (see :class:`GeneratorSpec`).
    """
    return GeneratorSpec(name, as_model(axis), power, tables, jmax, backend).build()


def kinds(name: str) -> tuple[str, ...]:
    """The :class:`~eomotion.core.models.AxisModel` kinds the generator ``name`` (one of
    :data:`NAMES`, any case) plans on: its class's ``kinds``. A compiled generator plans on
    the rigid axis of its export."""
    from eomotion.generators.base import GeneratorBase
    from eomotion.generators.mpc.two_layer import EOMPC, TOMPC
    from eomotion.generators.peos.law import PEOS
    from eomotion.generators.ptos import PTOS
    from eomotion.generators.ruckig_gen import RuckigGenerator

    if is_compiled(name) or (isinstance(name, str) and name.lower() == COMPILED):
        return ("rigid",)
    classes: dict[str, type[GeneratorBase]] = {
        "ptos": PTOS, "peos": PEOS, "tompc": TOMPC, "eompc": EOMPC,
        "ruckig": RuckigGenerator, "ruckig-jit": RuckigGenerator}
    if not isinstance(name, str) or name.lower() not in classes:
        raise _checks.InputError("generator", (
            f"must be one of {', '.join(NAMES)} or {COMPILED}:DIR, "
            f"got {name!r}"))
    return tuple(classes[name.lower()].kinds)
