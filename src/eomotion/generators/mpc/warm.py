"""Warm starts that follow the horizon.

From one step to the next the MPC solves another horizon's QP: EOMPC's horizon ends at the
deadline, one sample nearer each step; the time-optimal search moves by a sample or two.
Each QP's own workspace remembers only the active set of its own last solve — often of an
earlier move, a stale start (docs/export.md measures what it cost). The last QP solved to
its optimum is the better guess: the same motion, one step on. Its active set is mapped onto
the next QP constraint by constraint: an input bound onto the input bound of the block that
starts at the same time, a state row onto the row of the same kind (the state it bounds, at
a block end, a sample or between samples) at the same time, each time counted from the
present step (so shifted by the steps in between), the nearest within :data:`MATCH_SAMPLES`
samples; a constraint with no match starts inactive, an equality as its own (the old QP's
equalities map onto nothing). DAQP takes the result as its starting working set (its
``sense`` bits; unless it is the QP's own last one, which DAQP keeps factorised: setting a
working set up anew costs a factorisation per active constraint) and drops what is
dependent; every solve still ends at the QP's own optimum, so a warm start changes the
iterations, and the result only within the solver's tolerance.

The maps depend only on the two QPs and the steps between them: each is built once and kept.

Where there is no last solve to map — the first step of a move, a new target, or a step
after one that ran out of iterations — the rigid axis' time-optimal QPs start from the
analytic time-optimal motion instead (:func:`time_optimal_sense`): the input at its bound
where that motion accelerates or brakes at â, the velocity row where it cruises at v̂; any
other QP starts from no active bound (an energy plan has few; the QP's own last set is of
another move).
"""

from __future__ import annotations

from typing import Any

import numpy as np

MATCH_SAMPLES = 1.5
"""How far in time [samples] a constraint's match may be (a block's end moves by a sample
from one horizon to the next)."""
_KIND = 10 ** 9
"""A kind's span in a key [thousandths of a sample]: far beyond any horizon."""
_EQUALITY = 5
"""DAQP's sense of an equality (active and immutable)."""
_MAX_MAPS = 4096
"""Maps kept at most (a long run visits few pairs of horizons; beyond, they are rebuilt)."""
_FLAGS = np.array([0, 1, 3, 0], dtype=np.intc)
"""DAQP's sense bits by (multiplier > 0) + 2·(multiplier < 0): inactive 0, active at the
upper bound 1, at the lower 3 (a NaN is neither: inactive)."""


def _sense_of(lam: np.ndarray) -> np.ndarray:
    """The working set of multipliers ``lam`` as DAQP's sense bits (a table lookup: the
    step's fastest form, the warm start is on every solve's path)."""
    return _FLAGS.take(np.greater(lam, 0.0).view(np.int8)
                       | (np.less(lam, 0.0).view(np.int8) << 1))


def constraint_keys(qp: Any) -> np.ndarray:
    """One sortable integer key per constraint of ``qp`` (its input bounds, then its rows):
    the kind times 10⁹ plus the time after the plan's start in thousandths of a sample
    (inputs: kind -1, their block's start; rows: ``qp.row_keys``). Integers, so that the
    nearest match and its ties are exact (the C export maps in whole samples)."""
    b = np.asarray(qp.blocks, dtype=np.int64)
    starts = (np.cumsum(b) - b) * 1000
    kinds, times = qp.row_keys
    rows = np.asarray(kinds, dtype=np.int64) * _KIND + np.rint(
        np.asarray(times) / qp.ts * 1000.0).astype(np.int64)
    return np.concatenate([-_KIND + starts, rows])


def time_optimal_sense(qp: Any, y0: float, v0: float, target: float, amax: float,
                       vmax: float) -> np.ndarray:
    """DAQP's sense bits for ``qp`` (a rigid axis' time-optimal QP) from the analytic
    time-optimal motion from ``(y0, v0)`` to rest at ``target``: a block at least nine
    tenths inside a phase at ±â has that input bound active, a block end inside the cruise
    at ±v̂ its velocity row; the equalities their own."""
    d = target - y0
    s = 1.0 if d - v0 * abs(v0) / (2.0 * amax) >= 0.0 else -1.0  # the first phase's sign
    d, v = s * d, s * v0
    peak = np.sqrt(max(amax * d + 0.5 * v * v, 0.0))
    cruise = peak > vmax
    top = vmax if cruise else peak
    t1 = max(top - v, 0.0) / amax
    t2 = (d - (top * top - v * v) / (2.0 * amax) - top * top / (2.0 * amax)) / vmax \
        if cruise else 0.0
    t2 = max(t2, 0.0)
    t3 = t1 + t2 + top / amax
    tau = qp.blocks * qp.ts
    ends = np.cumsum(tau)
    starts = ends - tau
    n = qp.n
    sense = np.array(qp.sense, dtype=np.intc)  # [inputs; v rows; y rows]
    up, down = (1, 3) if s > 0 else (3, 1)
    accel = (np.minimum(ends, t1) - np.minimum(starts, t1)) >= 0.9 * tau
    brake = (np.clip(ends, t1 + t2, t3) - np.clip(starts, t1 + t2, t3)) >= 0.9 * tau
    sense[:n][accel] = up
    sense[:n][brake] = down
    if cruise:
        inside = (ends > t1 + 1e-9) & (ends < t1 + t2 - 1e-9)
        rows = n + np.flatnonzero(inside[:-1])  # the last block's end is the equality
        sense[rows] = up
    return sense


class HorizonWarmStart:
    """The last QP a generator solved and its multipliers; maps them onto the next QP."""

    def __init__(self) -> None:
        self._last: tuple[Any, np.ndarray, int] | None = None
        self._flags: np.ndarray | None = None  # the last solve's, as sense bits (lazily)
        self._target = 0.0
        self._maps: dict[tuple[int, int, int], np.ndarray] = {}
        self._keys: dict[int, tuple[Any, np.ndarray]] = {}
        self._eq: dict[int, tuple[Any, np.ndarray]] = {}

    def clear(self) -> None:
        """Forget the last solve (a reset, a cold start, a solve out of iterations)."""
        self._last = None
        self._flags = None

    @property
    def empty(self) -> bool:
        """Whether there is no last solve to map."""
        return self._last is None

    def toward(self, target: float) -> bool:
        """Whether there is a last solve to map, and it planned toward ``target``."""
        return self._last is not None and self._target == target

    def before(self, qp: Any, clock: int) -> None:
        """Give ``qp``'s next solve, at step ``clock``, the last solve's active set mapped
        onto it (nothing when there is none, or when it is ``qp``'s own at this step)."""
        last = self._last
        if last is None:
            return
        old, lam, old_clock = last
        if old is qp and old_clock == clock:
            return  # the same QP again in one step: its own working set is the best
        key = (id(old), id(qp), clock - old_clock)
        index = self._maps.get(key)
        if index is None:
            index = self._map(old, qp, clock - old_clock)
        flags = self._flags
        if flags is None:  # the last solve's set: active at the upper bound 1, the lower 3
            flags = np.empty(lam.size + 2, dtype=np.intc)
            flags[:-2] = _sense_of(lam)
            flags[:-2][self._equalities_of(old)] = 0  # (an end at rest is no row of the next)
            flags[-2], flags[-1] = 0, _EQUALITY
            self._flags = flags
        warm = flags.take(index)
        own = qp._solver.lam  # the QP's own last solve: if its working set is this one,
        if own.size == warm.size:  # DAQP keeps it, factorised (a new one is set up anew;
            # none after a solve that failed: its working set is unknown)
            mine = _sense_of(own)
            mine[self._equalities_of(qp)] = _EQUALITY
            if mine.tobytes() == warm.tobytes():
                return
        qp._solver.warm(warm)

    def after(self, qp: Any, clock: int, target: float) -> None:
        """Keep ``qp``'s last solve toward ``target``, at step ``clock`` (an optimal one: an
        infeasible solve's working set is no plan's), for the next one."""
        lam = qp._solver.lam
        if lam.size == 0:  # a solver without multipliers (qpOASES through CasADi)
            self._last = None
            self._flags = None
            return
        self._last = (qp, lam, clock)
        self._flags = None
        self._target = target

    def _map(self, old: Any, new: Any, steps: int) -> np.ndarray:
        """For each constraint of ``new``: the index of its match in ``old`` (``old``'s count:
        none; one more: an equality, its own sense)."""
        old_keys = self._keys_of(old)
        new_keys = self._keys_of(new) + steps * 1000  # the same instant, counted from old
        order = np.argsort(old_keys, kind="stable")
        sorted_keys = old_keys[order]
        pos = np.searchsorted(sorted_keys, new_keys)
        left = np.clip(pos - 1, 0, sorted_keys.size - 1)
        right = np.clip(pos, 0, sorted_keys.size - 1)
        nearer = np.where(np.abs(sorted_keys[left] - new_keys)
                          <= np.abs(sorted_keys[right] - new_keys), left, right)
        index = order[nearer]
        far = np.abs(sorted_keys[nearer] - new_keys) > MATCH_SAMPLES * 1000
        index[far] = old_keys.size
        index[np.asarray(new.sense) == _EQUALITY] = old_keys.size + 1
        if len(self._maps) >= _MAX_MAPS:
            self._maps.clear()
        self._maps[(id(old), id(new), steps)] = index
        return index

    def _equalities_of(self, qp: Any) -> np.ndarray:
        got = self._eq.get(id(qp))
        if got is None or got[0] is not qp:
            got = self._eq[id(qp)] = (qp, np.asarray(qp.sense) == _EQUALITY)
        return got[1]

    def _keys_of(self, qp: Any) -> np.ndarray:
        got = self._keys.get(id(qp))
        if got is None or got[0] is not qp:
            got = self._keys[id(qp)] = (qp, constraint_keys(qp))
        return got[1]
