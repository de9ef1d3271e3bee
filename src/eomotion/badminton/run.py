"""How one generator plays a rally (:class:`RunSettings`): the plant it drives, the plant's
meter, and what a generator given by its rally name is built with
(:func:`eomotion.badminton.rally.run_generator`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eomotion.core import _checks
from eomotion.core.axis import Axis
from eomotion.core.drift import Drift
from eomotion.core.power import PowerModel
from eomotion.loop.plant import Plant
from eomotion.metering import EnergyMeter


@dataclass(frozen=True)
class RunSettings:
    """How one generator plays the rally: the plant it drives, how that plant is metered, and
    — for a generator given by its rally name — what it is built with.

    Parameters
    ----------
    power : PowerModel
        The plant's true power model (the meter's; at the rally's start when it drifts).
        Default Table 1. Unless ``model_power`` is given (or a spec has its own), also
        EOMPC's objective.
    drift : Drift or None
        How the plant's power model drifts over the rally
        (:class:`~eomotion.core.drift.Drift`); every energy is then metered with the
        drifting model (:class:`~eomotion.metering.EnergyMeter`). Default none.
    plant : Plant or None
        The physical axis (default the ideal one). The idle stretches between windows count
        as standby whatever the plant.
    noise_seed : int
        The plant's encoder noise in hit window ``k`` is drawn from
        ``default_rng([noise_seed, k])``, the same for every generator. Default 0.
    zoom_hit : int or None
        The hit whose window is kept for figures (:attr:`GeneratorRun.zoom`).
    axis : Axis or None
        A rally name's limits (default ``Axis()``).
    tables : PEOSTables or None
        A rally name's PEOS tables (default the shipped ones).
    jmax : float
        A rally name's jerk limit [m/s³] (default none).
    model_power : PowerModel or None
        A rally name's own power model (a wrong one for robustness studies); default
        ``power``.
    oracle : bool
        The generator is told, from each hit's first estimate on, the final interception
        reference and the true hit time instead of the estimates
        (:meth:`~eomotion.badminton.schedule.Hit.oracle`): the rally's ``-ORACLE`` rows.
        Scored as every run, against the final reference. Default False.

    Notes
    -----
    A :class:`~eomotion.generators.GeneratorSpec` holds its axis, tables, jerk limit and power
    model itself: with one, ``axis``, ``tables``, ``jmax`` and ``model_power`` must stay at
    their defaults.
    """

    power: PowerModel = field(default_factory=PowerModel.table1)
    drift: Drift | None = None
    plant: Plant | None = None
    noise_seed: int = 0
    zoom_hit: int | None = None
    axis: Axis | None = None
    tables: Any = None
    jmax: float = math.inf
    model_power: PowerModel | None = None
    oracle: bool = False

    def __post_init__(self) -> None:
        _checks.instance("power", self.power, PowerModel)
        _checks.instance("drift", self.drift, Drift, optional=True)
        _checks.instance("plant", self.plant, Plant, optional=True)
        _checks.instance("axis", self.axis, Axis, optional=True)
        _checks.instance("model_power", self.model_power, PowerModel, optional=True)
        _checks.integer("noise_seed", self.noise_seed, lo=0)
        _checks.instance("oracle", self.oracle, bool)

    @property
    def meter(self) -> EnergyMeter:
        """The plant's meter: its power model, drifting or not."""
        return EnergyMeter(self.power, self.drift)

    def rng(self, hit: int) -> np.random.Generator | None:
        """The encoder noise's source in hit window ``hit`` (None: no noise)."""
        if self.plant is None or self.plant.noise == 0.0:
            return None
        return np.random.default_rng([self.noise_seed, hit])
