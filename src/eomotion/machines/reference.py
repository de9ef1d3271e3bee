"""An offline optimum of a whole cycle by another method: one NLP over every move and axis,
the moves' durations free, solved by IPOPT (through CasADi) from several starts.

This is the oracle of :func:`eomotion.machines.cycle.allocate` and of the planners run on it,
written apart from them: no loss curves, no per-move QPs, no MPC. Each move ``i`` is ``N``
intervals of ``h_i = T_i / N``; the rigid axis holds its acceleration over an interval, the
jerk-limited axis its jerk (its acceleration a state), and states follow exactly. The power
``c1 v² + c2 a v + c3 a²`` of every interval is integrated by 3-point Gauss–Legendre
quadrature, exact for these polynomials (degree ≤ 4). Limits hold at every node (and the
velocity at the quadrature points too); every axis rests at each station; the durations sum
to the cycle's move time. The objective is the cycle's bus energy ``∫ P_bus`` (each axis'
energy, its ``c0``, the machine's standby): in a steady-state cycle the capacitors end where
they start, so the grid supplies at least that, and exactly that when nothing is burnt.

CasADi (with IPOPT) is in the ``test`` and ``qpoases`` extras; the CLI does not need it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from eomotion.core import _checks
from eomotion.core.cycle import Cycle
from eomotion.core.errors import InputError
from eomotion.core.machine import Machine

_GL_NODES = (0.5 - math.sqrt(15.0) / 10.0, 0.5, 0.5 + math.sqrt(15.0) / 10.0)
_GL_WEIGHTS = (5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0)


@dataclass(frozen=True)
class CycleReference:
    """The NLP's best cycle.

    Attributes
    ----------
    bus_kJ : float
        ``∫ P_bus`` over the cycle: the axes' energy and every standby [kJ].
    loss_kJ : float
        The axes' motion loss (without standby) [kJ].
    durations : tuple of float
        The moves' durations [s].
    starts : int
        Starts IPOPT was run from; ``solved``: how many of them converged.
    solved : int
    """

    bus_kJ: float
    loss_kJ: float
    durations: tuple[float, ...]
    starts: int
    solved: int


def cycle_reference(machine: Machine, cycle: Cycle, *, intervals: int = 40, starts: int = 4,
                    seed: int = 0) -> CycleReference:
    """The least ``∫ P_bus`` of ``cycle`` on ``machine`` (see the module's docstring), over
    ``starts`` IPOPT runs: the first from equal durations, the others from random ones."""
    import casadi as ca

    _checks.instance("machine", machine, Machine)
    _checks.instance("cycle", cycle, Cycle)
    n_int = _checks.integer("intervals", intervals, 4, 400)
    starts = _checks.integer("starts", starts, 1, 50)
    cycle.check(machine.names, {a.name: a.model.ymax for a in machine.axes})
    for a in machine.axes:
        if a.model.kind not in ("rigid", "jerk_limited"):
            raise InputError("machine", f": the cycle reference plans rigid and jerk-limited "
                                        f"axes, got axis {a.name!r} of kind {a.model.kind}")
    moves = cycle.moves()
    n_mv = len(moves)
    opti = ca.Opti()
    durations = opti.variable(n_mv)
    opti.subject_to(durations >= 1e-2)
    opti.subject_to(ca.sum1(durations) == cycle.move_time)
    energy: Any = 0
    guesses: list[tuple[Any, Any]] = []  # (variable, function of the durations)
    for ax in machine.axes:
        m, p = ax.model, ax.power
        jerk = m.kind == "jerk_limited"
        for i, (a_st, b_st) in enumerate(moves):
            y0, y1 = a_st.at[ax.name], b_st.at[ax.name]
            h = durations[i] / n_int
            y = opti.variable(n_int + 1)
            v = opti.variable(n_int + 1)
            opti.subject_to([y[0] == y0, v[0] == 0, y[n_int] == y1, v[n_int] == 0])
            opti.subject_to(opti.bounded(-m.ymax, y, m.ymax))
            opti.subject_to(opti.bounded(-m.vmax, v, m.vmax))
            a0: Any
            jj: Any
            if jerk:
                acc = opti.variable(n_int + 1)
                j = opti.variable(n_int)
                opti.subject_to([acc[0] == 0, acc[n_int] == 0])
                opti.subject_to(opti.bounded(-m.amax, acc, m.amax))
                opti.subject_to(opti.bounded(-m.jmax, j, m.jmax))
                a0, jj = acc[:n_int], j
                guesses.append((acc, ("a", y0, y1, i)))
            else:
                u = opti.variable(n_int)
                opti.subject_to(opti.bounded(-m.amax, u, m.amax))
                a0, jj = u, 0
                guesses.append((u, ("u", y0, y1, i)))
            guesses += [(y, ("y", y0, y1, i)), (v, ("v", y0, y1, i))]
            yk, vk = y[:n_int], v[:n_int]
            opti.subject_to(v[1:] == vk + a0 * h + jj * h ** 2 / 2)
            opti.subject_to(y[1:] == yk + vk * h + a0 * h ** 2 / 2 + jj * h ** 3 / 6)
            if jerk:
                opti.subject_to(acc[1:] == a0 + jj * h)
            for node, w in zip(_GL_NODES, _GL_WEIGHTS, strict=True):
                s = node * h
                vs = vk + a0 * s + jj * s ** 2 / 2
                as_ = a0 + jj * s
                if jerk:
                    opti.subject_to(opti.bounded(-m.vmax, vs, m.vmax))
                energy += w * h * ca.sum1(p.c1 * vs ** 2 + p.c2 * as_ * vs + p.c3 * as_ ** 2)
    standby_kW = machine.standby_kW + sum(a.power.c0 for a in machine.axes)
    opti.minimize(energy)
    opti.solver("ipopt", {"print_time": False},
                {"print_level": 0, "max_iter": 3000, "tol": 1e-10, "sb": "yes"})
    earliest = np.array([max(a.model.axis().min_time(x.at[a.name], 0.0, b.at[a.name])
                             for a in machine.axes) for x, b in moves])
    free = cycle.move_time - earliest.sum()
    if free <= 0:
        raise InputError("cycle_time", f"of {cycle.cycle_time:g} s leaves the moves less than "
                                       f"their earliest {earliest.sum():.4g} s")
    rng = np.random.default_rng(seed)
    best: tuple[float, np.ndarray] | None = None
    solved = 0
    for k in range(starts):
        shares = np.full(n_mv, 1.0 / n_mv) if k == 0 else rng.dirichlet(np.ones(n_mv))
        t0 = earliest + (0.05 + 0.9 * shares) * free
        t0 *= cycle.move_time / t0.sum()
        opti.set_initial(durations, t0)
        for var, (what, y0, y1, i) in guesses:
            opti.set_initial(var, _guess(what, y0, y1, float(t0[i]), n_int))
        try:
            sol = opti.solve()
        except RuntimeError:  # IPOPT did not converge from this start
            continue
        solved += 1
        value = float(sol.value(energy))
        if best is None or value < best[0]:
            best = (value, np.array(sol.value(durations), dtype=float).ravel())
    if best is None:
        raise RuntimeError(f"IPOPT converged from none of {starts} starts")
    loss, t_best = best
    return CycleReference(loss + standby_kW * cycle.cycle_time, loss,
                          tuple(float(t) for t in t_best), starts, solved)


def _guess(what: str, y0: float, y1: float, duration: float, n: int) -> np.ndarray:
    """A smooth rest-to-rest start for IPOPT: the cubic ``y0 + (y1 − y0)(3s² − 2s³)``."""
    d = y1 - y0
    if what == "u":
        s = (np.arange(n) + 0.5) / n
    else:
        s = np.linspace(0.0, 1.0, n + 1)
    if what == "y":
        return y0 + d * (3 * s ** 2 - 2 * s ** 3)
    if what == "v":
        return d * (6 * s - 6 * s ** 2) / duration
    return d * (6 - 12 * s) / duration ** 2
