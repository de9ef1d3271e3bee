"""The values everything else is built on: an axis's limits (:class:`~eomotion.core.axis.Axis`),
its dynamics (:class:`~eomotion.core.models.AxisModel`), its power model
(:class:`~eomotion.core.power.PowerModel`) and a drift of that model over time, with the argument
checks and the file handling every layer shares. Imports nothing else of eomotion.
"""
