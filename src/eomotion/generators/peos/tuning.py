"""Off-line tuning of PEOS (Sect. 3.1): NSGA-II over PTOS limits, then spatial averaging.

1. **Multi-objective tuning** (Sect. 3.1.1). A chromosome is ``(â, v̂, y_des)``; its cost is
   ``(E, T, 1/y_des)`` (Eq. 7) where ``E`` and ``T`` come from simulating a rest-to-rest PTOS
   move of ``y_des`` with limits ``(â, v̂)`` in the closed loop on the nominal plant (Eq. 8).
   ``T`` is the arrival time: the first time after which the axis stays within 1 mm of the
   target (PTOS does not overshoot, so it is the first entry). ``E`` is the energy of Eq. 4
   over ``[0, T]`` *without* the standby term ``c0·T``: the axis pays standby whether it moves
   or waits for the shuttle, so standby does not tell profiles apart — and with it, every move
   slower than the one of least total energy is dominated (more time and more energy), which
   empties the slow half of the grid (T = 1.5 s, short distances) of Pareto points. A move
   that has not arrived within ``t_max`` violates the one constraint. The whole population
   is simulated as one numpy batch (:func:`simulate_ptos_batch`); pymoo's NSGA-II does the
   rest. The Pareto set is the
   non-dominated set of *every* individual evaluated during the run (an archive), not just of
   the last population: it holds many more points for the averaging.
2. **Spatial averaging** (Sect. 3.1.2, :func:`spatial_average`). For each point of the grid
   ``T × y_des`` the 50 nearest Pareto points, with ``T`` and ``y_des`` each scaled by its
   grid range, get one least-squares plane per map; the planes are evaluated at the grid
   point and clipped to the tuning bounds.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from eomotion import metering
from eomotion.core import _checks
from eomotion.core.axis import ARRIVAL_TOL, Axis
from eomotion.core.errors import InputError
from eomotion.core.power import PowerModel
from eomotion.generators.base import band_input
from eomotion.generators.peos.checkpoint import (
    load_checkpoint,
    restore,
    save_checkpoint,
    settings_dict,
)
from eomotion.generators.peos.tables import PEOSTables
from eomotion.generators.ptos import ptos_accel, ptos_constants

T_GRID = (0.15, 0.3, 0.45, 0.6, 0.75, 1.0, 1.25, 1.5)
"""Interception times [s]: the paper's 0.75–1.5 s and, below them, 0.15–0.6 s (in the rally
half the lookups with a deadline ahead have less than 0.75 s to go; ``docs/peos.md``)."""
Y_GRID = (0.2, 0.4, 0.6, 0.8, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.75, 3.25)
"""Distances [m]: the paper's 0.4–2.25 m, 0.2 m below (re-plans close to the target) and
2.75, 3.25 m above (across the stroke, as a revised interception can ask)."""
V_GRID = (-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0)
"""Start velocities of the tables' third axis [m/s], positive toward the target: ±v̂ of the
default axis in steps of 1 m/s (``docs/peos.md`` has why)."""

PAPER_T_GRID = (0.75, 1.0, 1.25, 1.5)
"""The paper's interception times [s] (Sect. 3.1.2, step 1)."""
PAPER_Y_GRID = (0.4, 0.6, 0.8, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25)
"""The paper's distances [m] (Sect. 3.1.2, step 1)."""


@dataclass(frozen=True)
class TuneSettings:
    """Settings of a PEOS tuning run.

    Parameters
    ----------
    generations, population : int
        NSGA-II budget. Default 50 × 200 (the paper's).
    amax_bounds : (float, float)
        Range of â [m/s²]; the upper end may not exceed the axis limit. Default (0.3, 30):
        a 0.2 m move in 1.5 s needs only 0.36 m/s² (with the paper's grid's 0.4 m the earlier
        lower end of 1 m/s² did not bind; at 0.2–0.4 m and 1.25–1.5 s it did, and the
        clipped tables were late).
    vmax_bounds : (float, float)
        Range of v̂ [m/s]; likewise. Default (0.1, 3).
    ydes_bounds : (float, float)
        Range of the distance [m]. Default (0.1, 3.5): a little beyond the grid, so the
        averaging near its edges has points on both sides.
    t_max : float
        Longest simulated move [s]; slower ones are infeasible. Default 2.5.
    neighbours : int
        Pareto points per grid point in the averaging. Default 50 (the paper's).
    t_grid, y_grid : tuple of float
        The lookup grid [s], [m]. Defaults: :data:`T_GRID` × :data:`Y_GRID`, the paper's
        grid extended (the paper's alone: :data:`PAPER_T_GRID` × :data:`PAPER_Y_GRID`,
        :meth:`paper`).
    v_grid : tuple of float or None
        Start velocities toward the target [m/s], the third lookup axis: one NSGA-II per
        value, all evaluated in one batch. Default :data:`V_GRID` (−3 … 3 m/s in steps of 1).
        None: from rest only (the paper's two-axis tables, format version 1).
    y_l, xi, alpha : float
        PTOS design parameters (as in :class:`eomotion.generators.PTOS`).
    """

    generations: int = 50
    population: int = 200
    amax_bounds: tuple[float, float] = (0.3, 30.0)
    vmax_bounds: tuple[float, float] = (0.1, 3.0)
    ydes_bounds: tuple[float, float] = (0.1, 3.5)
    t_max: float = 2.5
    neighbours: int = 50
    t_grid: tuple[float, ...] = T_GRID
    y_grid: tuple[float, ...] = Y_GRID
    v_grid: tuple[float, ...] | None = V_GRID
    y_l: float = 0.002
    xi: float = 1.0
    alpha: float = 0.95

    def __post_init__(self) -> None:
        for name, least in (("generations", 1), ("population", 4), ("neighbours", 3)):
            object.__setattr__(self, name, _checks.integer(name, getattr(self, name),
                                                           lo=least))
        if self.generations * self.population < self.neighbours:
            raise InputError("generations",
                f"× population must be >= neighbours = {self.neighbours} (the "
                f"averaging needs that many Pareto points), got {self.generations} × "
                f"{self.population}")
        for name in ("amax_bounds", "vmax_bounds", "ydes_bounds"):
            lo, hi = (_checks.positive(name, x) for x in getattr(self, name))
            if lo >= hi:
                raise InputError(name, f"must be (low, high) with 0 < low < high, "
                                       f"got {getattr(self, name)!r}")
        _checks.positive("t_max", self.t_max)
        for name in ("t_grid", "y_grid"):
            g = getattr(self, name)
            if len(g) < 2 or any(b <= a for a, b in itertools.pairwise(g)):
                raise InputError(name, f"must be at least two increasing values, got {g!r}")
        if self.v_grid is not None:
            g = tuple(_checks.finite("v_grid", x) for x in self.v_grid)
            if len(g) < 2 or any(b <= a for a, b in itertools.pairwise(g)):
                raise InputError("v_grid", f"must be None or at least two increasing values "
                                           f"[m/s], got {self.v_grid!r}")
            object.__setattr__(self, "v_grid", g)

    def check_axis(self, axis: Axis) -> None:
        """Raise if the bounds or the start velocities exceed the axis limits."""
        if self.amax_bounds[1] > axis.amax or self.vmax_bounds[1] > axis.vmax:
            raise InputError("amax_bounds",
                f"and vmax_bounds must stay within the axis limits "
                f"({axis.amax:g} m/s², {axis.vmax:g} m/s), got {self.amax_bounds!r}, "
                f"{self.vmax_bounds!r}")
        if self.v_grid is not None and max(abs(v) for v in self.v_grid) > axis.vmax:
            raise InputError("v_grid", f"must stay within ±{axis.vmax:g} m/s (the axis' v̂), "
                                       f"got {self.v_grid!r}")

    @classmethod
    def paper(cls, **changes: Any) -> TuneSettings:
        """The paper's tuning: its grid (:data:`PAPER_T_GRID` × :data:`PAPER_Y_GRID`), moves
        from rest only (``v_grid=None``), NSGA-II 50 × 200 and 50 neighbours; ``changes``
        replace fields (a smaller budget for a test). The shipped ``peos_tables_paper.json``
        (:meth:`PEOSTables.paper`) is ``tune(TuneSettings.paper(), rng=0)``."""
        fields: dict[str, Any] = {"t_grid": PAPER_T_GRID, "y_grid": PAPER_Y_GRID, "v_grid": None}
        fields.update(changes)
        return cls(**fields)

    @property
    def slices(self) -> tuple[float, ...]:
        """The start velocities tuned [m/s]: ``v_grid``, or ``(0.0,)`` from rest."""
        return self.v_grid if self.v_grid is not None else (0.0,)


# -- the vectorised closed loop ------------------------------------------------------------


@dataclass(frozen=True)
class BatchResult:
    """Rest-to-rest PTOS moves of a batch, on the nominal plant.

    Attributes
    ----------
    arrival_s : ndarray
        Arrival time T [s] (within 1 mm for good); ``inf`` if not within ``t_max``.
    energy_kJ : ndarray
        Energy over ``[0, T]`` [kJ], standby included; ``inf`` if not arrived.
    loss_kJ : ndarray
        Energy without standby over ``[0, T]`` [kJ].
    dissipative_kJ : ndarray
        ``loss_kJ + c2·v0²/2`` [kJ]: the loss without the kinetic energy the start brought
        (``∫c2·a·v dt`` telescopes to ``c2·(v_T² − v0²)/2``, negative on braking moves). Equal
        to ``loss_kJ`` from rest. What the tuning minimises.
    """

    arrival_s: np.ndarray
    energy_kJ: np.ndarray
    loss_kJ: np.ndarray
    dissipative_kJ: np.ndarray


def simulate_ptos_batch(amax: npt.ArrayLike, vmax: npt.ArrayLike, ydes: npt.ArrayLike,
                        v0: npt.ArrayLike = 0.0, *, power: PowerModel, y_l: float = 0.002,
                        xi: float = 1.0, alpha: float = 0.95, dt: float = 1e-3,
                        t_max: float = 2.5) -> BatchResult:
    """Simulate many PTOS moves ``0 → ydes`` with limits ``(amax, vmax)`` at once.

    The law is :func:`~eomotion.generators.ptos.ptos_accel` (the generator's own, over
    arrays), with the velocity limit made exact over each step as the generators' limits rule
    does; sampling and the exact step energy are those of ``simulate(PTOS(Axis(amax, vmax)),
    ...)`` on the nominal plant (which then follows the reference exactly).

    Parameters
    ----------
    amax, vmax, ydes : array_like
        Limits of the law [m/s²], [m/s] and distances [m] (broadcast together).
    v0 : array_like
        Start velocity [m/s], positive toward the target (the tables' third axis). Default 0:
        from rest. A start faster than ``vmax`` is brought down to it at ``amax`` (the
        limits rule).
    power : PowerModel
    y_l, xi, alpha : float
        PTOS design parameters.
    dt, t_max : float
        Step [s] and longest move [s].
    """
    a = np.asarray(amax, dtype=float)
    vm = np.asarray(vmax, dtype=float)
    yd = np.asarray(ydes, dtype=float)
    a, vm, yd, v = (np.array(x, dtype=float) for x in np.broadcast_arrays(
        a, vm, yd, np.asarray(v0, dtype=float)))
    v_start = v.copy()
    k2, jj, slope, root = ptos_constants(a, y_l, xi, alpha)
    y = np.zeros(a.shape)
    loss = metering.Running(power, a.shape)
    loss_at_t = np.zeros(a.shape)
    first_in = np.zeros(a.shape, dtype=int)  # sample after the last one outside the tolerance
    was_out = np.abs(yd) > ARRIVAL_TOL
    c2 = power.c2
    steps = int(round(t_max / dt))
    for k in range(steps):
        u = ptos_accel(yd - y, v, a, vm, k2, jj, slope, root, y_l)
        # the limits rule of the generators (admissible_input, without the stroke)
        u = band_input(u, v, a, vm, dt)
        so_far = loss.add(v, u, dt)
        y = y + (v + 0.5 * u * dt) * dt
        v = v + u * dt
        # sample k was outside: arrival is sample k + 1 at the earliest, with this step's loss
        first_in = np.where(was_out, k + 1, first_in)
        loss_at_t = np.where(was_out, so_far, loss_at_t)
        was_out = np.abs(yd - y) > ARRIVAL_TOL
        # everyone inside the tolerance and (nearly) at rest: what is left is settling only
        if k % 50 == 49 and not was_out.any() and np.all(np.abs(v) < 1e-3):
            break
    arrived = ~was_out
    t_arr = np.where(arrived, first_in * dt, np.inf)
    energy = np.where(arrived, loss_at_t + metering.standby(power, t_arr), np.inf)
    loss_out = np.where(arrived, loss_at_t, np.inf)
    return BatchResult(arrival_s=t_arr, energy_kJ=energy, loss_kJ=loss_out,
                       dissipative_kJ=loss_out + c2 * v_start * v_start / 2.0)


# -- NSGA-II -------------------------------------------------------------------------------


@dataclass
class Archive:
    """Every feasible individual evaluated: ``X`` (â, v̂, y_des, v0), cost ``F``
    (E = dissipative loss [kJ], T [s], 1/y_des [1/m])."""

    X: list[np.ndarray] = field(default_factory=list)
    F: list[np.ndarray] = field(default_factory=list)

    def add(self, x: np.ndarray, f: np.ndarray, feasible: np.ndarray) -> None:
        self.X.append(x[feasible])
        self.F.append(f[feasible])

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.X:
            return np.zeros((0, 4)), np.zeros((0, 3))
        return np.concatenate(self.X), np.concatenate(self.F)


def _problem(settings: TuneSettings) -> Any:
    """The search space (â, v̂, y_des) with three objectives and one constraint, for pymoo;
    evaluated outside it, all slices in one batch (:func:`evaluate`)."""
    from pymoo.core.problem import Problem

    lo = [settings.amax_bounds[0], settings.vmax_bounds[0], settings.ydes_bounds[0]]
    hi = [settings.amax_bounds[1], settings.vmax_bounds[1], settings.ydes_bounds[1]]
    return Problem(n_var=3, n_obj=3, n_ieq_constr=1, xl=np.array(lo), xu=np.array(hi))


def evaluate(x: np.ndarray, v0: np.ndarray, settings: TuneSettings, power: PowerModel
             ) -> tuple[np.ndarray, np.ndarray]:
    """Costs ``F = (E, T, 1/y_des)`` and constraint ``G`` (≤ 0: arrived) of chromosomes ``x``
    (rows ``(â, v̂, y_des)``) from start velocities ``v0`` [m/s], one batch."""
    r = simulate_ptos_batch(x[:, 0], x[:, 1], x[:, 2], v0, power=power, y_l=settings.y_l,
                            xi=settings.xi, alpha=settings.alpha, t_max=settings.t_max)
    arrived = np.isfinite(r.arrival_s)
    t = np.where(arrived, r.arrival_s, settings.t_max)
    e = np.where(arrived, r.dissipative_kJ, 1e6)
    return np.column_stack([e, t, 1.0 / x[:, 2]]), np.where(arrived, -1.0, 1.0)[:, None]


def pareto_set(x: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Non-dominated rows of ``f`` (all objectives minimised), with their chromosomes."""
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    if f.shape[0] == 0:
        return x, f
    front = NonDominatedSorting().do(f, only_non_dominated_front=True)
    return x[front], f[front]


def _seed(rng: np.random.Generator | int | None) -> int:
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        return int(rng)
    return int(np.random.default_rng(rng).integers(0, 2**31 - 1))


def tune(settings: TuneSettings | None = None, *, axis: Axis | None = None,
         power: PowerModel | None = None, rng: np.random.Generator | int | None = None,
         checkpoint: str | os.PathLike | None = None,
         progress: Callable[[int, int], None] | None = None) -> PEOSTables:
    """Run NSGA-II and the spatial averaging; return the lookup tables.

    Parameters
    ----------
    settings : TuneSettings
        Budget, bounds, grid. Default ``TuneSettings()``.
    axis, power : Axis, PowerModel
        Defaults ``Axis()`` and ``PowerModel.table1()``.
    rng : numpy Generator, int or None
        Seed; an int is used as is (and recorded in the tables), so the same seed gives the
        same tables.
    checkpoint : path or None
        If given, the state of the evolution — archive, population with its costs and
        NSGA-II ranks, and the state of the random generator — is written there
        (atomically) after every generation; a run started with an existing checkpoint of
        the same settings and seed resumes from it and gives the same tables as a run never
        interrupted. It is left in place: delete it once the tables are safely saved
        (``eomotion tune-peos`` does). If the finished evolution fails the averaging's own
        check (too few Pareto points), the checkpoint is removed, since resuming it could
        only fail again, and the ``ValueError`` says so.
    progress : callable or None
        Called as ``progress(generation, generations)`` after each generation.
    """
    settings = _checks.instance("settings", settings if settings is not None
                                else TuneSettings(), TuneSettings)
    axis = _checks.instance("axis", axis if axis is not None else Axis(), Axis)
    power = _checks.instance("power", power if power is not None else PowerModel.table1(),
                             PowerModel)
    power.check_spends("power")
    settings.check_axis(axis)
    seed = _seed(rng)
    archive = Archive()
    ck = Path(checkpoint) if checkpoint is not None else None
    state = None
    if ck is not None and ck.exists():
        state = load_checkpoint(ck, settings, seed, archive)
    _evolve(settings, power, archive, seed, state, ck, progress)
    xa, fa = archive.arrays()
    fronts = [pareto_set(xa[xa[:, 3] == v0], fa[xa[:, 3] == v0]) for v0 in settings.slices]
    x = np.concatenate([p[0] for p in fronts])
    f = np.concatenate([p[1] for p in fronts])
    if settings.v_grid is None:
        x = x[:, :3]
    try:
        return spatial_average(x, f, settings, axis=axis, seed=seed, power=power)
    except ValueError as exc:
        if ck is None or not ck.exists():
            raise
        ck.unlink()
        raise InputError("settings", message=(
            f"{exc}; the checkpoint {str(ck)!r} of this finished run was removed "
            f"(resuming it would fail the same way): run again with more "
            f"generations or a larger population")) from None


def _slice_seed(seed: int, i: int, v0: float) -> int:
    """The seed of the NSGA-II of slice ``i`` (start velocity ``v0``): ``seed`` itself from
    rest, so that the rest slice is the very run of the two-axis tuning; the others drawn
    from ``SeedSequence([seed, i])``."""
    if v0 == 0.0:
        return seed
    return int(np.random.SeedSequence([seed, i]).generate_state(1)[0] & 0x7FFFFFFF)


def _evolve(settings: TuneSettings, power: PowerModel, archive: Archive, seed: int,
            state: dict | None, ck: Path | None,
            progress: Callable[[int, int], None] | None) -> None:
    """One NSGA-II per start velocity, driven together by pymoo's ask → evaluate → tell.

    Every generation asks each slice's algorithm for its offspring, simulates all of them as
    one numpy batch (:func:`evaluate`), hands each slice its costs through pymoo's
    ``StaticProblem`` and tells it. ``generations`` counts evaluated populations, the
    initial one included. A resumed run restores every slice's population (with the costs,
    constraint values, ranks and crowding distances that NSGA-II's selection reads) and its
    random generator's exact state, so it continues the very same sequence of offspring.
    """
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.evaluator import Evaluator
    from pymoo.problems.static import StaticProblem

    problem = _problem(settings)
    velocities = settings.slices
    algos = []
    for i, start in enumerate(velocities):
        algo = NSGA2(pop_size=settings.population)
        algo.setup(problem, termination=("n_gen", settings.generations),
                   seed=_slice_seed(seed, i, start))
        algos.append(algo)
    gen = 0
    if state is not None:
        gen = int(state["generation"])
        for algo, part in zip(algos, state["slices"]):
            restore(algo, part)
    while gen < settings.generations and all(a.has_next() for a in algos):
        infills = [a.ask() for a in algos]
        if any(p is None or len(p) == 0 for p in infills):
            break
        xs = [p.get("X") for p in infills]
        x = np.concatenate(xs)
        v0 = np.concatenate([np.full(len(xi), v) for xi, v in zip(xs, velocities)])
        f, g = evaluate(x, v0, settings, power)
        archive.add(np.column_stack([x, v0]), f, g[:, 0] <= 0.0)
        start = 0
        for algo, pop in zip(algos, infills):
            end = start + len(pop)
            Evaluator().eval(StaticProblem(problem, F=f[start:end], G=g[start:end]), pop)
            algo.evaluator.n_eval += len(pop)
            algo.tell(infills=pop)
            start = end
        gen += 1
        if ck is not None:
            save_checkpoint(ck, settings, seed, gen, algos, archive)
        if progress is not None:
            progress(gen, settings.generations)

# -- spatial averaging ---------------------------------------------------------------------


def spatial_average(x: np.ndarray, f: np.ndarray, settings: TuneSettings, *,
                    axis: Axis | None = None, seed: int | None = None,
                    power: PowerModel | None = None) -> PEOSTables:
    """Lookup tables from a Pareto set (Sect. 3.1.2), over two or three axes.

    Parameters
    ----------
    x : ndarray, shape (m, 3) or (m, 4)
        Chromosomes ``(â, v̂, y_des)`` of the Pareto points and, for tables with a
        start-velocity axis, their start velocity ``v0`` [m/s] (then the grid's third axis is
        ``settings.v_grid``).
    f : ndarray, shape (m, 3)
        Their costs ``(E, T, 1/y_des)``.
    settings : TuneSettings
        Grid, neighbour count, bounds (the clip range of the tables).

    Notes
    -----
    For each grid point ``(T_g, y_g[, v_g])`` the ``neighbours`` nearest points, every axis
    scaled by its grid range (so that seconds, metres and metres per second weigh alike), get
    one least-squares plane per map — ``p0 + p1 T + p2 y (+ p3 v0)`` — evaluated at the grid
    point and clipped to the tuning bounds. (Where all neighbours share one ``v0`` the plane's
    ``v0`` slope is undetermined; the minimum-norm solution leaves the value at the grid point
    that of the two-axis plane.)
    """
    axis = axis if axis is not None else Axis()
    x = np.asarray(x, dtype=float)
    f = np.asarray(f, dtype=float)
    if x.ndim != 2 or x.shape[1] not in (3, 4) or f.ndim != 2 or f.shape != (x.shape[0], 3):
        raise InputError("x", message=
            f"x and f must have shapes (m, 3) or (m, 4) and (m, 3), got {x.shape} "
            f"and {f.shape}")
    three = x.shape[1] == 4
    if three and settings.v_grid is None:
        raise InputError("x", "has a start-velocity column but settings.v_grid is None")
    k = settings.neighbours
    if x.shape[0] < k:
        raise InputError("settings", message=f"the Pareto set must have at least neighbours = "
                                              f"{k} points, got {x.shape[0]}")
    tg, yg = np.array(settings.t_grid), np.array(settings.y_grid)
    vg = np.array(settings.v_grid if three else (0.0,))
    t_pts, y_pts = f[:, 1], x[:, 2]
    v_pts = x[:, 3] if three else np.zeros_like(t_pts)
    ts, ys = tg[-1] - tg[0], yg[-1] - yg[0]
    vs = vg[-1] - vg[0] if three else 1.0
    design = np.column_stack([np.ones_like(t_pts), t_pts, y_pts] + ([v_pts] if three else []))
    amax = np.empty((tg.size, yg.size, vg.size))
    vmax = np.empty((tg.size, yg.size, vg.size))
    for i, t0 in enumerate(tg):
        for j, y0 in enumerate(yg):
            for m, w0 in enumerate(vg):
                d2 = ((t_pts - t0) / ts) ** 2 + ((y_pts - y0) / ys) ** 2 \
                    + ((v_pts - w0) / vs) ** 2
                near = np.argsort(d2, kind="stable")[:k]
                coef, *_ = np.linalg.lstsq(design[near], x[near][:, :2], rcond=None)
                at = np.array([1.0, t0, y0] + ([w0] if three else []))
                a_hat, v_hat = at @ coef
                amax[i, j, m] = min(max(a_hat, settings.amax_bounds[0]),
                                    settings.amax_bounds[1])
                vmax[i, j, m] = min(max(v_hat, settings.vmax_bounds[0]),
                                    settings.vmax_bounds[1])
    from eomotion.core._version import __version__

    meta = {"settings": settings_dict(settings), "seed": seed, "pareto_points": int(len(x)),
            "eomotion": __version__,
            "axis": {"amax": axis.amax, "vmax": axis.vmax, "ymax": axis.ymax},
            "power_model": None if power is None else {
                k2: getattr(power, k2) for k2 in ("c0", "c1", "c2", "c3")}}
    pareto = np.column_stack([x[:, :3], f] + ([x[:, 3]] if three else []))
    if not three:
        return PEOSTables(t_grid=tg, y_grid=yg, amax=amax[:, :, 0], vmax=vmax[:, :, 0],
                          meta=meta, pareto=pareto)
    return PEOSTables(t_grid=tg, y_grid=yg, amax=amax, vmax=vmax, meta=meta, pareto=pareto,
                      v_grid=vg)
