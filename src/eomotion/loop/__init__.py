"""The closed loop: a plant (:class:`Plant`: mass error, friction, encoder), a generator and a
tracking controller stepped at the loop rate (:func:`simulate`), giving a :class:`Trace`."""

from eomotion.loop.sim import Loop, Plant, Trace, simulate

__all__ = ["Loop", "Plant", "Trace", "simulate"]
