"""The two-layer MPCs: time blocking and plans (:mod:`.blocking`), the rigid axis's condensed QP
(:mod:`.condensed`), any model's QP (:mod:`.model_qp`) and the two layers (:mod:`.two_layer`)."""

from eomotion.generators.mpc.blocking import Blocking, Plan
from eomotion.generators.mpc.two_layer import EOMPC, TOMPC

__all__ = ["EOMPC", "TOMPC", "Blocking", "Plan"]
