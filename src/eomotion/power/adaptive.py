"""Online power models for EOMPC: what the meter says, or the truth, between the steps.

EOMPC with ``adapt=`` reads a *model source* before every step (anything with a
``model() -> PowerModel`` method). The sources here are also *observers* of the closed loop
(:func:`eomotion.loop.sim.simulate`'s ``observer=``): the loop hands them the samples of the axis
(plant velocity, drive acceleration) since the last generator step, and the rally the
stretches at rest in between, so that they keep their own clock.

- :class:`MeteredEstimate` — the drive's meter (:class:`~eomotion.power.meter.LiveMeter`: noise,
  quantisation, lag, Coulomb friction, a drift) read at the loop rate into an
  :class:`~eomotion.power.identify.OnlineEstimator`; ``model()`` is its current estimate. This is
  adaptive EOMPC.
- :class:`TrueModel` — the true drifting model at the current time (an oracle that knows
  the drift), for comparison.

Both may log the model they give at every step (``history``): time [s] and c0 … c3.
"""

from __future__ import annotations

import numpy as np

from eomotion.core import _checks
from eomotion.core.drift import Drift
from eomotion.core.power import PowerModel
from eomotion.power.identify import OnlineEstimator, OnlineSettings
from eomotion.power.meter import LiveMeter, Meter


class _Observer:
    """Clock and history shared by the sources."""

    def __init__(self, dt: float, record_every: float) -> None:
        self.dt = dt
        self.clock = 0.0
        self.record_every = _checks.nonnegative("record_every", record_every)
        self._next_record = 0.0
        self.history: list[tuple[float, float, float, float, float]] = []
        """(time [s], c0, c1, c2, c3) of ``model()`` every ``record_every`` seconds."""

    def _record(self) -> None:
        if self.record_every and self.clock >= self._next_record:
            m = self.model()
            self.history.append((self.clock, m.c0, m.c1, m.c2, m.c3))
            self._next_record = self.clock + self.record_every

    def model(self) -> PowerModel:  # pragma: no cover - overridden
        raise NotImplementedError


class MeteredEstimate(_Observer):
    """The meter read into the online estimator: the model source of adaptive EOMPC.

    Parameters
    ----------
    prior : PowerModel
        The estimator's start (what EOMPC was given). Default ``PowerModel.table1()``.
    meter : Meter
        The drive's meter. Default ``Meter()``.
    drift : Drift or None
        How the plant's losses drift (the meter reads them). Default none.
    settings : OnlineSettings
        The estimator's tuning; its ``lag`` should be the meter's (default: taken from the
        meter).
    dt : float
        Loop period [s]. Default 1e-3.
    rng : numpy Generator, int or None
        The meter's noise.
    record_every : float
        Interval of ``history`` [s]; 0: none. Default 1.
    """

    def __init__(self, prior: PowerModel | None = None, *, meter: Meter | None = None,
                 drift: Drift | None = None, settings: OnlineSettings | None = None,
                 dt: float = 1e-3, rng: np.random.Generator | int | None = None,
                 record_every: float = 1.0) -> None:
        super().__init__(dt, record_every)
        self.meter = LiveMeter(meter, drift=drift, dt=dt, rng=rng)
        if settings is None:
            settings = OnlineSettings(lag=self.meter.meter.lag)
        self.estimator = OnlineEstimator(prior, settings, dt=dt)

    def observe(self, v: np.ndarray, u: np.ndarray) -> None:
        """Loop samples since the last call: plant velocity [m/s], drive acceleration [m/s²]."""
        p = self.meter.read(v, u)
        self.estimator.update(v, u, p)
        self.clock = self.meter.clock
        self._record()

    def rest(self, duration: float) -> None:
        """The axis at rest for ``duration`` seconds (whole loop samples)."""
        p = self.meter.read_rest(duration)
        self.estimator.rest(p)
        self.clock = self.meter.clock
        self._record()

    def model(self) -> PowerModel:
        """The current estimate."""
        return self.estimator.model()

    def true_model(self) -> PowerModel:
        """What the meter amounts to now (Coulomb aside), for comparison."""
        return self.meter.true_model()


class TrueModel(_Observer):
    """The plant's true, drifting model at the current time (an oracle).

    Parameters
    ----------
    base : PowerModel
        The model at time 0. Default ``PowerModel.table1()``.
    drift : Drift or None
        Default none (then it is ``base`` throughout).
    dt, record_every : float
        As for :class:`MeteredEstimate`.
    """

    def __init__(self, base: PowerModel | None = None, *, drift: Drift | None = None,
                 dt: float = 1e-3, record_every: float = 1.0) -> None:
        super().__init__(dt, record_every)
        self.base = _checks.instance("base", base, PowerModel, optional=True) \
            or PowerModel.table1()
        self.drift = _checks.instance("drift", drift, Drift, optional=True)
        self._samples = 0

    def observe(self, v: np.ndarray, u: np.ndarray) -> None:
        """Loop samples since the last call (only their count matters)."""
        self._samples += np.size(v)
        self.clock = self._samples * self.dt
        self._record()

    def rest(self, duration: float) -> None:
        """The axis at rest for ``duration`` seconds (whole loop samples)."""
        self._samples += max(0, round(_checks.nonnegative("duration", duration) / self.dt))
        self.clock = self._samples * self.dt
        self._record()

    def model(self) -> PowerModel:
        """The true model now."""
        return self.base if self.drift is None else self.drift.model(self.base, self.clock)
