"""Per-step latency of the MPC generators over a standard set of moves.

Both QP backends run side by side in one process on the same moves, so their ratio is
meaningful on a noisy machine. Used by ``eomotion bench`` and ``bench/bench_mpc.py``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from eomotion.core.axis import Axis
from eomotion.core.models import AxisModel
from eomotion.generators.mpc.blocking import Blocking
from eomotion.generators.registry import GeneratorSpec

MPCS = ("eompc", "tompc")
"""The generators timed, in the table's order (built through the registry)."""


@dataclass(frozen=True)
class Latency:
    """Latency of one generator configuration over the standard moves.

    Attributes
    ----------
    generator, backend : str
    n_max : int
        Most blocks per horizon.
    ts : float
        Update period [s].
    steps : int
        Steps timed: those that solved at least one QP (a settled generator solves none).
    median_us, p99_us, max_us : float
        Per-step latency [µs].
    qps_mean : float
        QPs solved per step, mean.
    qps_max : int
        QPs solved in one step, most.
    budget_fraction : float
        Median step over the update period.
    """

    generator: str
    backend: str
    n_max: int
    ts: float
    steps: int
    median_us: float
    p99_us: float
    max_us: float
    qps_mean: float
    qps_max: int
    budget_fraction: float


def standard_moves(axis: Axis) -> list[tuple[float, float, float, float, float]]:
    """``(y0, v0, target, deadline, target_after)`` cases: the target jumps halfway."""
    cases = []
    for d in (0.4, 1.0, 1.8):
        for t in (0.6, 1.0, 1.4):
            for v0 in (0.0, 1.5, -1.5):
                y0, yt = -d / 2, d / 2
                cases.append((y0, v0, yt, t, yt))
    cases += [(0.0, 0.0, 1.0, 0.3, 1.0), (0.5, 2.0, -1.0, 0.4, -1.0)]  # infeasible deadlines
    cases += [(-1.0, 0.0, 0.8, 1.0, 0.2), (0.0, 0.0, -1.2, 0.9, 1.0)]  # target moves mid-way
    cases += [(0.0, 0.0, 1.0, 0.2, -0.6), (-1.2, -1.0, 1.5, 0.3, -1.5)]  # ... after the deadline
    return [c for c in cases if abs(c[0] + c[1] * abs(c[1]) / (2 * axis.amax)) < axis.ymax]


def time_generator(gen: Any, moves: list[tuple[float, float, float, float, float]]
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Per-step wall times [s] and QP counts of ``gen`` (an MPC: its ``step_plan``) over
    ``moves``, up to each deadline."""
    lat, qps = [], []
    for y0, v0, target, deadline, after in moves:
        gen.reset(y0, v0)
        steps = int(round(max(deadline, 0.5) / gen.dt))
        for k in range(steps):
            tgt = target if k < steps // 2 else after
            ttg = max(deadline - k * gen.dt, 0.0)
            t0 = time.perf_counter()
            _, plan = gen.step_plan(tgt, ttg)
            lat.append(time.perf_counter() - t0)
            qps.append(plan.qps)
    return np.array(lat), np.array(qps)


def _summary(name: str, gen: Any, backend: str, n_max: int, lat: np.ndarray,
             qps: np.ndarray) -> Latency:
    # Steps that solve no QP (at rest at the target) would flatter the median: left out.
    lat, qps = lat[qps > 0], qps[qps > 0]
    us = lat * 1e6
    med = float(np.median(us))
    return Latency(name, backend, n_max, gen.dt, int(us.size), med, float(np.percentile(us, 99)),
                   float(us.max()), float(qps.mean()), int(qps.max()),
                   med * 1e-6 / gen.dt)


def available_backends() -> tuple[str, ...]:
    """The QP backends this installation can time: DAQP always, qpOASES when CasADi imports
    (the ``[qpoases]`` extra)."""
    try:
        import casadi  # noqa: F401
    except ImportError:
        return ("daqp",)
    return ("daqp", "qpoases")


def run(*, n_max_list: tuple[int, ...] = (35, 70, 140), with_1khz: bool = True,
        backends: tuple[str, ...] | None = None, with_models: bool = True) -> list[Latency]:
    """Time EOMPC and TOMPC for each backend (default :func:`available_backends`) and Nmax;
    optionally EOMPC at Ts = 1 ms and both on the jerk-limited axis (Nmax 35)."""
    axis = Axis()
    moves = standard_moves(axis)
    if backends is None:
        backends = available_backends()
    rows = []
    for n_max in n_max_list:
        blocking = Blocking(n_max=n_max)
        for name in MPCS:
            for backend in backends:
                spec = GeneratorSpec(name, axis, blocking=blocking, backend=backend)
                gen = spec.build()
                lat, qps = time_generator(gen, moves)
                rows.append(_summary(spec.label, gen, backend, n_max, lat, qps))
    if with_models:  # Nmax 35 on the jerk-limited axis (ĵ = 2000 m/s³), DAQP
        model = AxisModel.jerk_limited(axis.amax, axis.vmax, axis.ymax, 2000.0)
        for name in MPCS:
            spec = GeneratorSpec(name, model)
            gen = spec.build()
            lat, qps = time_generator(gen, moves)
            rows.append(_summary(f"{spec.label} jerk-limited", gen, "daqp", 35, lat, qps))
    if with_1khz:
        spec = GeneratorSpec(MPCS[0], axis, ts=1e-3, blocking=Blocking(k_max=1500))
        gen = spec.build()
        lat, qps = time_generator(gen, moves)
        rows.append(_summary(spec.label, gen, "daqp", 35, lat, qps))
    return rows


def ratios(rows: list[Latency]) -> dict[str, float]:
    """Median qpOASES step over median DAQP step, per generator and Nmax (same run)."""
    out = {}
    for r in rows:
        if r.backend != "daqp" or r.ts != 0.01:
            continue
        for q in rows:
            if (q.backend, q.generator, q.n_max, q.ts) == ("qpoases", r.generator, r.n_max, r.ts):
                out[f"{r.generator} Nmax={r.n_max}"] = q.median_us / r.median_us
    return out


def to_dict(rows: list[Latency]) -> dict:
    """JSON-ready result."""
    return {"rows": [asdict(r) for r in rows], "qpoases_over_daqp": ratios(rows)}


def format_table(rows: list[Latency]) -> str:
    """A markdown table, then the backend ratios."""
    lines = ["| generator | backend | Nmax | Ts | steps | median | p99 | max "
             "| QPs/step (mean, max) | share of Ts |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.generator} | {r.backend} | {r.n_max} | {r.ts * 1e3:g} ms | {r.steps} "
                     f"| {r.median_us:.1f} µs | {r.p99_us:.1f} µs | {r.max_us:.0f} µs "
                     f"| {r.qps_mean:.2f}, {r.qps_max} | {r.budget_fraction * 100:.2f} % |")
    for name, ratio in ratios(rows).items():
        lines.append(f"\nqpOASES / DAQP, {name}: {ratio:.1f}x (median step)")
    return "\n".join(lines)
