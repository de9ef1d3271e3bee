"""Reference/feed-forward generators behind one protocol (see :mod:`eomotion.generators.base`)."""

from eomotion.generators.base import Generator, Setpoint, Status
from eomotion.generators.mpc.two_layer import EOMPC, TOMPC, Blocking, Plan
from eomotion.generators.peos.law import PEOS
from eomotion.generators.ptos import PTOS, PTOSLaw
from eomotion.generators.registry import GeneratorSpec, build, register
from eomotion.generators.ruckig_gen import RuckigGenerator

__all__ = [
    "EOMPC",
    "NAMES",
    "PEOS",
    "PTOS",
    "TOMPC",
    "Blocking",
    "Generator",
    "GeneratorSpec",
    "PTOSLaw",
    "Plan",
    "RuckigGenerator",
    "Setpoint",
    "Status",
    "build",
    "register",
]


def __getattr__(name: str) -> object:
    if name == "NAMES":  # the registry's names of the moment
        from eomotion.generators.registry import plain_names

        return plain_names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
