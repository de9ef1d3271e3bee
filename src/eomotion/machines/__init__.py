"""Machines: several axes on one DC bus, moved together (:mod:`.move`).

Above the analysis layer: a machine move is each axis' move
(:func:`eomotion.analysis.moves.run_move`) on one 1 kHz time base, its bus metered
(:func:`eomotion.metering.bus.meter_bus`).
"""
