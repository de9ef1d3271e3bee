"""Offline optima by another method, solved by IPOPT (through CasADi) from several starts:
a whole cycle (:func:`cycle_reference`: one NLP over every move and axis, the moves'
durations free) and a synchronised move on the bus (:func:`move_reference`: the link's state
in the NLP), the oracles of the cycle's planners and of ``eompc-bus``.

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
from dataclasses import dataclass, field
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
        for i, (a_st, b_st) in enumerate(moves):
            y0, y1 = a_st.at[ax.name], b_st.at[ax.name]
            per, made, _ = _axis_nlp(opti, ax, durations[i] / n_int, y0, 0.0, y1, n_int)
            energy += ca.sum1(per)
            guesses += [(var, (what, y0, y1, i)) for var, what in made]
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
            opti.set_initial(var, _move_guess(what, y0, y1, 0.0, float(t0[i]), n_int))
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


def _axis_nlp(opti: Any, ax: Any, h: Any, y0: float, v0: float, y1: float, n: int
              ) -> tuple[Any, list[tuple[Any, str]], list[Any]]:
    """One axis' move in the NLP: ``n`` intervals of ``h`` from ``(y0, v0)`` (at zero
    acceleration) to rest at ``y1``, its limits at every node (and the velocity of the
    jerk-limited axis at the quadrature points), exact dynamics of the held input (the
    acceleration; the jerk-limited axis' jerk). Returns each interval's energy by 3-point
    Gauss–Legendre quadrature (exact: the integrands are polynomials of degree <= 4), the
    variables with their kinds (``y``, ``v``, ``u``; ``a``, ``j``) for the starting guess, and
    each interval's power [kW] at its start, its quadrature points and its end."""
    m, p = ax.model, ax.power
    jerk = m.kind == "jerk_limited"
    y = opti.variable(n + 1)
    v = opti.variable(n + 1)
    opti.subject_to([y[0] == y0, v[0] == v0, y[n] == y1, v[n] == 0])
    opti.subject_to(opti.bounded(-m.ymax, y, m.ymax))
    opti.subject_to(opti.bounded(-m.vmax, v, m.vmax))
    made: list[tuple[Any, str]] = [(y, "y"), (v, "v")]
    a0: Any
    jj: Any
    if jerk:
        acc = opti.variable(n + 1)
        j = opti.variable(n)
        opti.subject_to([acc[0] == 0, acc[n] == 0])
        opti.subject_to(opti.bounded(-m.amax, acc, m.amax))
        opti.subject_to(opti.bounded(-m.jmax, j, m.jmax))
        a0, jj = acc[:n], j
        opti.subject_to(acc[1:] == a0 + jj * h)
        made += [(acc, "a"), (j, "j")]
    else:
        u = opti.variable(n)
        opti.subject_to(opti.bounded(-m.amax, u, m.amax))
        a0, jj = u, 0
        made.append((u, "u"))
    yk, vk = y[:n], v[:n]
    opti.subject_to(v[1:] == vk + a0 * h + jj * h ** 2 / 2)
    opti.subject_to(y[1:] == yk + vk * h + a0 * h ** 2 / 2 + jj * h ** 3 / 6)
    per: Any = 0
    powers = []
    for node, w in ((0.0, 0.0), *zip(_GL_NODES, _GL_WEIGHTS, strict=True), (1.0, 0.0)):
        s = node * h
        vs = vk + a0 * s + jj * s ** 2 / 2
        as_ = a0 + jj * s
        if jerk and w:
            opti.subject_to(opti.bounded(-m.vmax, vs, m.vmax))
        power = p.c1 * vs ** 2 + p.c2 * as_ * vs + p.c3 * as_ ** 2
        powers.append(power)
        if w:
            per = per + w * h * power
    return per, made, powers


@dataclass(frozen=True)
class MoveReference:
    """The NLP's best synchronised move on the bus.

    Attributes
    ----------
    grid_kJ : float
        Grid energy over the window (the move and the rest after the deadline) [kJ].
    burnt_kJ : float
        Burnt (diode) or returned before the front end's loss (active) [kJ].
    energy_kJ : float
        The axes' net energy over the move (braking counted negative) [kJ].
    starts, solved : int
        IPOPT's starts and how many converged.
    bus_kW : ndarray, shape (intervals,)
        The bus's mean power of each interval (axes and standby) [kW].
    cap_kJ : ndarray, shape (intervals + 1,)
        The capacitors' energy at the interval ends [kJ].
    """

    grid_kJ: float
    burnt_kJ: float
    energy_kJ: float
    starts: int
    solved: int
    bus_kW: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    cap_kJ: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)


def move_reference(machine: Machine, targets: dict[str, float], *, time: float,
                   window: float, starts_at: dict[str, float] | None = None,
                   v0: dict[str, float] | None = None, cap_start_kJ: float = 0.0,
                   peak_grid_kW: float | None = None, intervals: int = 200,
                   starts: int = 4, seed: int = 0) -> MoveReference:
    """The least grid energy of a synchronised move of every axis to ``targets`` [m] by
    ``time`` [s], metered on the machine's bus over ``window`` [s] (the axes at rest after
    the deadline, the standby drawing): an NLP with the link's state — per interval the
    capacitors' energy, the grid's and the burnt energy, the grid only giving and the
    capacitors within ``[0, E_max]`` — over ``intervals`` held inputs per axis (the
    jerk-limited axis: held jerks from a glide start), exact Gauss–Legendre energies, solved
    by IPOPT from ``starts`` starts (the first a smooth cubic, the others it perturbed at
    random); the best is returned. ``peak_grid_kW`` limits the bus's power at every
    interval's start, quadrature points and end, as ``eompc-bus`` keeps a peak limit (a bound
    on the grid's power: the capacitors can only lower its share; without it the NLP could
    charge the capacitors from the grid ahead of a peak, which a diode rectifier cannot)."""
    import casadi as ca

    _checks.instance("machine", machine, Machine)
    n_int = _checks.integer("intervals", intervals, 4, 2000)
    starts = _checks.integer("starts", starts, 1, 50)
    time = _checks.within("time", time, 1e-2, 60.0, "s")
    window = _checks.within("window", window, time, 600.0, "s")
    starts_at, v0 = starts_at or {}, v0 or {}
    bus = machine.bus
    h = time / n_int
    opti = ca.Opti()
    energy: Any = [0] * n_int
    power: Any = 0  # the bus's power at each interval's start, quadrature points, end
    guesses: list[tuple[Any, str, float, float, float]] = []
    for ax in machine.axes:
        if ax.model.kind not in ("rigid", "jerk_limited"):
            raise InputError("machine", f": the move reference plans rigid and jerk-limited "
                                        f"axes, got axis {ax.name!r} of kind {ax.model.kind}")
        y0, s0, y1 = starts_at.get(ax.name, 0.0), v0.get(ax.name, 0.0), targets[ax.name]
        per, made, powers = _axis_nlp(opti, ax, h, y0, s0, y1, n_int)
        energy = [energy[k] + per[k] for k in range(n_int)]
        power = power + ca.vertcat(*powers)
        guesses += [(var, what, y0, y1, s0) for var, what in made]
    p_fixed = machine.standby_kW + sum(a.power.c0 for a in machine.axes)
    e = opti.variable(n_int + 1)
    g = opti.variable(n_int)
    b = opti.variable(n_int)
    opti.subject_to([e[0] == cap_start_kJ, g >= 0, b >= 0])
    opti.subject_to(opti.bounded(0.0, e, bus.storage_kJ))
    for k in range(n_int):
        opti.subject_to(e[k + 1] == e[k] - energy[k] - p_fixed * h + g[k] - b[k])
    if peak_grid_kW is not None:  # as eompc-bus keeps it: the bus's power, which bounds
        opti.subject_to(g <= peak_grid_kW * h)  # the grid's (the capacitors only lower it)
        opti.subject_to(power + p_fixed <= peak_grid_kW)
    rest = p_fixed * (window - time)
    g_post = opti.variable()  # after the deadline: the standby, from the capacitors first
    opti.subject_to([g_post >= 0, g_post >= rest - e[n_int]])
    if bus.rectifier == "active":
        grid = ca.sum1(g) + g_post - bus.efficiency * ca.sum1(b)
    else:
        grid = ca.sum1(g) + g_post
    moved = sum(energy)
    opti.minimize(grid)
    opti.solver("ipopt", {"print_time": False},
                {"print_level": 0, "max_iter": 3000, "tol": 1e-10, "sb": "yes"})
    rng = np.random.default_rng(seed)
    best: tuple[float, float, float, np.ndarray, np.ndarray] | None = None
    solved = 0
    bus_energy = ca.vertcat(*energy) + p_fixed * h
    for k in range(starts):
        for var, what, y0, y1, s0 in guesses:
            guess = _move_guess(what, y0, y1, s0, time, n_int)
            if k:
                guess = guess * (1.0 + 0.3 * rng.standard_normal(guess.shape))
            opti.set_initial(var, guess)
        opti.set_initial(e, 0.0)
        opti.set_initial(g, 0.0)
        opti.set_initial(b, 0.0)
        try:
            sol = opti.solve()
        except RuntimeError:
            continue
        solved += 1
        value = float(sol.value(grid))
        if best is None or value < best[0]:
            best = (value, max(0.0, float(np.sum(sol.value(b)))), float(sol.value(moved)),
                    np.asarray(sol.value(bus_energy)).ravel() / h,
                    np.asarray(sol.value(e)).ravel())
    if best is None:
        raise RuntimeError(f"IPOPT converged from none of {starts} starts")
    return MoveReference(best[0], best[1], best[2], starts, solved, best[3], best[4])


def _move_guess(what: str, y0: float, y1: float, v0: float, duration: float, n: int
                ) -> np.ndarray:
    """A smooth start: the cubic from ``(y0, v0)`` to rest at ``y1``."""
    d, t = y1 - y0, duration
    c2 = (3 * d - 2 * v0 * t) / t ** 2  # y = y0 + v0 s + c2 s² + c3 s³, y'(t) = 0
    c3 = (v0 * t - 2 * d) / t ** 3
    s = ((np.arange(n) + 0.5) / n if what in ("u", "j") else np.linspace(0.0, 1.0, n + 1)) * t
    if what == "y":
        return y0 + v0 * s + c2 * s ** 2 + c3 * s ** 3
    if what == "v":
        return v0 + 2 * c2 * s + 3 * c3 * s ** 2
    if what == "j":
        return np.full(n, 6 * c3)
    return 2 * c2 + 6 * c3 * s
