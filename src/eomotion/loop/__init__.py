"""The closed loop: a plant (:class:`Plant`: its dynamics, mass error, friction, encoder), a
generator's held setpoint and a tracking controller stepped at the loop rate by one loop
(:func:`simulate`), giving a :class:`Trace` metered by :mod:`eomotion.metering`."""

from eomotion.loop.plant import Plant
from eomotion.loop.sim import Loop, Trace, simulate

__all__ = ["Loop", "Plant", "Trace", "simulate"]
