"""The horizons TOMPC and EOMPC plan over: the blocking, its family of condensed QPs, a plan.

:class:`Blocking` yields the family of horizons (non-uniform time blocking, Eq. 11, aligned to
the settling time by default; see :mod:`eomotion.generators.mpc.two_layer` and
``docs/blocking.md``); ``_Family`` holds one condensed Problem-A QP per horizon (the rigid axis'
closed form, :class:`~eomotion.generators.mpc.condensed.CondensedQP`, or any model's,
:class:`~eomotion.generators.mpc.model_qp.ModelQP`); :class:`Plan` is Problem B's outcome.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from eomotion.core import _checks
from eomotion.core.axis import Axis
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel
from eomotion.generators.base import Status
from eomotion.generators.mpc.condensed import CondensedQP
from eomotion.generators.mpc.model_qp import ModelQP


@dataclass(frozen=True)
class Blocking:
    """Non-uniform time blocking (Eq. 11) and the family of horizons it yields.

    Parameters
    ----------
    n_max : int
        Most blocks (decision variables) in a horizon, ``Nmax``. Default 35 (the paper's).
    fine : int
        Aligned blocking: leading one-sample blocks. Default 5, with ``growth`` 1.05: the
        best first-plan gap of the sweep in ``docs/blocking.md`` (closed-loop gaps of all
        aligned candidates tie).
    growth : float
        Aligned blocking: ratio of successive block lengths after the fine ones (1 = equal).
    fine_end : int
        Aligned blocking: trailing one-sample blocks, the last ones before the horizon's end
        (where a move brakes). Default 0; ``fine + fine_end < n_max``.
    k_max : int
        Aligned blocking: longest settling time [samples]. Default 200 (2 s at 10 ms).
    fixed : tuple of int or None
        The paper's fixed blocking ``(b_0 … b_{Nmax-1})``; when given, ``n_max``, ``fine``,
        ``growth`` and ``k_max`` are not used.
    n_min : int
        Shortest horizon [blocks], ``Nmin`` >= n/n_u = 2.
    """

    n_max: int = 35
    fine: int = 5
    growth: float = 1.05
    k_max: int = 200
    fixed: tuple[int, ...] | None = None
    n_min: int = 2
    fine_end: int = 0

    def __post_init__(self) -> None:
        if self.fixed is not None:
            b = tuple(int(x) for x in self.fixed)
            if len(b) < self.n_min or any(x < 1 for x in b) or b != tuple(self.fixed):
                raise _checks.InputError("fixed", (
                    f"must hold at least n_min = {self.n_min} integers >= 1, "
                    f"got {self.fixed!r}"))
        for name, lo in (("n_max", 2), ("n_min", 2), ("k_max", 2)):
            value = getattr(self, name)
            if not isinstance(value, int) or value < lo:
                raise _checks.InputError(name, f"must be an integer >= {lo}, got {value!r}")
        if not isinstance(self.fine, int) or not 1 <= self.fine < self.n_max:
            raise _checks.InputError("fine", (
                f"must be an integer in [1, n_max - 1 = {self.n_max - 1}], "
                f"got {self.fine!r}"))
        if not isinstance(self.fine_end, int) or not 0 <= self.fine_end < self.n_max - self.fine:
            raise _checks.InputError("fine_end", (
                f"must be an integer in [0, n_max - fine - 1 = {self.n_max - self.fine - 1}], "
                f"got {self.fine_end!r}"))
        if not 0.5 <= _checks.finite("growth", self.growth) <= 2.0:
            raise _checks.InputError("growth", f"must be in [0.5, 2], got {self.growth!r}")
        if self.k_max < self.n_min:
            raise _checks.InputError("k_max", (
                f"must be >= n_min = {self.n_min}, got {self.k_max!r}"))

    def horizons(self) -> list[np.ndarray]:
        """The blockings of the family, by increasing settling time."""
        if self.fixed is not None:
            b = np.array(self.fixed, dtype=int)
            return [b[:n] for n in range(self.n_min, b.size + 1)]
        return [self.aligned(k) for k in range(self.n_min, self.k_max + 1)]

    def aligned(self, k: int) -> np.ndarray:
        """A blocking of at most ``n_max`` blocks summing to exactly ``k`` samples."""
        if k <= self.n_max:
            return np.ones(k, dtype=int)
        rest_blocks = self.n_max - self.fine - self.fine_end
        rest = k - self.fine - self.fine_end
        w = self.growth ** np.arange(rest_blocks)
        ideal = 1.0 + (rest - rest_blocks) * w / w.sum()  # every block >= 1 sample
        b = np.floor(ideal).astype(int)
        short = rest - int(b.sum())  # hand the remainder to the largest fractional parts
        if short:
            b[np.argsort(b - ideal)[:short]] += 1
        return np.concatenate([np.ones(self.fine, dtype=int), b,
                               np.ones(self.fine_end, dtype=int)])


@dataclass(frozen=True)
class Plan:
    """The outcome of Problem B from one state.

    Attributes
    ----------
    status : Status
        MOVING (deadline met or none given), LATE (deadline infeasible, arriving as soon as
        possible), SETTLED (at the target at rest: nothing to plan) or FALLBACK.
    samples : int
        Settling time of the chosen horizon [samples of Ts]; 0 if none.
    u : ndarray
        Planned block inputs [m/s²] (empty without a feasible horizon).
    blocks : ndarray of int
        The chosen blocking [samples].
    qps : int
        QPs solved for this plan.
    """

    status: Status
    samples: int
    u: np.ndarray
    blocks: np.ndarray
    qps: int


_EMPTY = np.zeros(0)
_EMPTY_INT = np.zeros(0, dtype=int)


class _Family:
    """Condensed Problem-A QPs for every horizon of a blocking, by settling time."""

    def __init__(self, model: AxisModel, axis: Axis, ts: float, blocking: Blocking,
                 objective: PowerModel | str, backend: str) -> None:
        self.qps: list[CondensedQP] | list[ModelQP]
        if model.is_rigid:  # the closed-form condensing of the double integrator
            self.qps = [CondensedQP(axis, ts, b, objective, backend) for b in blocking.horizons()]
        else:
            # fewer blocks than states cannot bring every state to rest: left out
            self.qps = [ModelQP(model, ts, b, objective, backend) for b in blocking.horizons()
                        if b.size >= model.n]
        if not self.qps:
            raise _checks.InputError("blocking", (
                f": no horizon of {blocking} has the {model.n} blocks "
                f"that bring every state of the {model.kind} model to rest"))
        self.samples = [qp.samples for qp in self.qps]  # ascending; bisect on a list is cheap
        self.power = objective if isinstance(objective, PowerModel) else None

    def set_power(self, power: PowerModel) -> None:
        """Re-weight the energy objective of every horizon, lazily: each QP takes the new
        model when it is next used (:meth:`fresh`), so a change costs one re-weighting per
        horizon actually solved, not one per horizon of the family."""
        self.power = power

    def fresh(self, j: int) -> CondensedQP | ModelQP:
        """Horizon ``j``'s QP, with the family's current power model."""
        qp = self.qps[j]
        if self.power is not None and qp.power is not self.power:
            qp.set_power(self.power)
        return qp

    def first_at_least(self, k: int) -> int:
        """Index of the shortest horizon settling after >= k samples (len if none)."""
        return bisect.bisect_left(self.samples, k)

    def last_at_most(self, k: int) -> int:
        """Index of the longest horizon settling after <= k samples (-1 if none)."""
        return bisect.bisect_right(self.samples, k) - 1
