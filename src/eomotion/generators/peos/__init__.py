"""PEOS: the PTOS law with limits read from lookup tables (:mod:`.law`), the tables as a value
(:mod:`.tables`) and their NSGA-II tuning (:mod:`.tuning`)."""

from eomotion.generators.peos.law import PEOS
from eomotion.generators.peos.tables import PEOSTables

__all__ = ["PEOS", "PEOSTables"]
