"""Every generator eomotion ships, by name: the one list the tests, the CLI and the rally read.

:func:`build` constructs a fresh generator from its name and the values that shape it. A
generator added to eomotion is added here, and the contract test
(``tests/test_contract.py``) then holds it to the protocol's promises.
"""

from __future__ import annotations

import math

from eomotion.axis import Axis
from eomotion.energy import PowerModel
from eomotion.generators.base import ReferenceModel
from eomotion.tables import PEOSTables

NAMES = ("ptos", "peos", "tompc", "eompc", "ruckig", "ruckig-jit")
"""The generators, by their CLI names (the rally writes them in upper case)."""


def build(name: str, axis: Axis | None = None, *, power: PowerModel | None = None,
          tables: PEOSTables | None = None, jmax: float = math.inf,
          backend: str = "daqp") -> ReferenceModel:
    """A fresh generator.

    Parameters
    ----------
    name : str
        One of :data:`NAMES` (case-insensitive).
    axis : Axis
        Limits. Default ``Axis()``.
    power : PowerModel
        EOMPC's objective. Default ``PowerModel.table1()``.
    tables : PEOSTables
        PEOS's tables. Default the shipped ones.
    jmax : float
        Jerk limit of the Ruckig generators [m/s³]. Default none.
    backend : str
        QP solver of TOMPC/EOMPC: ``"daqp"`` or ``"qpoases"``.
    """
    from eomotion.generators.mpc import EOMPC, TOMPC
    from eomotion.generators.peos import PEOS
    from eomotion.generators.ptos import PTOS
    from eomotion.generators.ruckig_gen import RuckigGenerator

    if not isinstance(name, str) or name.lower() not in NAMES:
        raise ValueError(f"generator must be one of {', '.join(NAMES)}, got {name!r}")
    if axis is not None and not isinstance(axis, Axis):
        raise TypeError(f"axis must be an Axis, got {type(axis).__name__}")
    key = name.lower()
    if key == "ptos":
        return PTOS(axis)
    if key == "peos":
        return PEOS(axis, tables=tables)
    if key == "tompc":
        return TOMPC(axis, backend=backend)
    if key == "eompc":
        return EOMPC(axis, power=power, backend=backend)
    return RuckigGenerator(axis, jmax=jmax, just_in_time=key == "ruckig-jit")
