"""DAQP iterations per MPC step: the warm starts that follow the horizon against each QP's
own last working set, and what the per-step cap changes.

    python bench/bench_warm.py [--random N] [--seed S] [--models] [--out PATH [--force]] [--json]

Moves: the benchmark's standard moves (``eomotion.analysis.benchmark.standard_moves``, as
``bench/bench_export.py`` steps them) and ``--random`` random moves (start, velocity, target,
deadline; half of them with a second target from half-way on, often after the deadline).
Per generator and set of moves: the iterations per step (mean, p99, max, steps over 25)
with the warm starts (uncapped), with each QP's own last working set instead (the baseline,
in the same process: the warm start switched off), and with the default cap: the steps that
reached it, how many moves then differ from the uncapped ones and by how much (positions
along the way and at the end) and the motion loss of both. ``--models``: the jerk-limited
and two-mass MPCs too (no cap by default: their rows say what they spend).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np

from _common import add_out_options, begin, finish, print_json
from eomotion import Axis
from eomotion.analysis import benchmark
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel
from eomotion.generators import EOMPC, TOMPC
from eomotion.generators.mpc import warm

UNCAPPED = 10 ** 6


def random_moves(n: int, seed: int) -> list[tuple[float, float, float, float, float]]:
    rng = np.random.default_rng(seed)
    out: list[tuple[float, float, float, float, float]] = []
    while len(out) < n:
        y0, v0 = rng.uniform(-1.7, 1.7), rng.uniform(-2.5, 2.5)
        if abs(y0 + v0 * abs(v0) / 60.0) >= 1.85:
            continue
        target, deadline = rng.uniform(-1.8, 1.8), rng.uniform(0.2, 1.5)
        after = target if rng.random() < 0.5 else rng.uniform(-1.8, 1.8)
        out.append((float(y0), float(v0), float(target), float(deadline), float(after)))
    return out


def run(gen: Any, cases) -> list[list[Any]]:
    """Every move's setpoints, stepped as ``benchmark.time_generator`` steps them."""
    out = []
    for y0, v0, target, deadline, after in cases:
        gen.reset(y0, v0)
        steps = int(round(max(deadline, 0.5) / gen.dt))
        out.append([gen.step(target if k < steps // 2 else after,
                             max(deadline - k * gen.dt, 0.0)) for k in range(steps)])
    return out


@contextmanager
def own_working_sets():
    """Each QP starting from its own last working set (what DAQP keeps): the baseline."""
    saved = (warm.HorizonWarmStart.before, warm.HorizonWarmStart.empty,
             warm.HorizonWarmStart.toward)
    warm.HorizonWarmStart.before = lambda self, qp, clock: None  # type: ignore[method-assign]
    warm.HorizonWarmStart.empty = property(lambda self: False)  # type: ignore[method-assign, assignment]
    warm.HorizonWarmStart.toward = lambda self, target: True  # type: ignore[method-assign]
    try:
        yield
    finally:
        (warm.HorizonWarmStart.before, warm.HorizonWarmStart.empty,
         warm.HorizonWarmStart.toward) = saved  # type: ignore[method-assign, assignment]


def iteration_stats(moves: list[list[Any]]) -> dict[str, float]:
    its = np.array([sp.iterations for mv in moves for sp in mv])
    return {"steps": int(its.size), "mean": float(its.mean()),
            "p99": float(np.percentile(its, 99)), "max": int(its.max()),
            "over_25": int((its > 25).sum())}


def loss_kJ(moves: list[list[Any]], cases, dt: float) -> float:
    p = PowerModel.table1()
    return float(sum(p.loss(np.array([sp.a for sp in mv]), np.full(len(mv), dt), c[1])
                     for mv, c in zip(moves, cases, strict=True)))


def row(cls: type, model: AxisModel, cases) -> dict[str, Any]:
    warm_moves = run(cls(model, iteration_cap=UNCAPPED), cases)
    with own_working_sets():
        own_moves = run(cls(model, iteration_cap=UNCAPPED), cases)
    out: dict[str, Any] = {"warm": iteration_stats(warm_moves),
                           "own": iteration_stats(own_moves)}
    out["warm_over_own_mean"] = out["warm"]["mean"] / out["own"]["mean"]
    default = cls(model)
    out["cap"] = default.iteration_cap
    if default.iteration_cap is not None:
        capped = run(default, cases)
        cap = default.iteration_cap
        dy = [max(abs(a.y - b.y) for a, b in zip(m1, m2, strict=True))
              for m1, m2 in zip(warm_moves, capped, strict=True)]
        end = [abs(m1[-1].y - m2[-1].y) for m1, m2 in zip(warm_moves, capped, strict=True)]
        out["capped"] = {**iteration_stats(capped),
                         "steps_at_cap": int(sum(sp.iterations >= cap
                                                 for mv in capped for sp in mv)),
                         "moves_differing": int(sum(d > 1e-9 for d in dy)),
                         "max_dy_m": float(max(dy)), "max_dy_end_m": float(max(end)),
                         "loss_kJ": loss_kJ(capped, cases, default.dt),
                         "loss_uncapped_kJ": loss_kJ(warm_moves, cases, default.dt)}
    return out


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--random", type=int, default=300, help="random moves (default 300)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--models", action="store_true", help="the jerk-limited and two-mass "
                                                          "MPCs too (40 random moves)")
    ap.add_argument("--json", action="store_true")
    add_out_options(ap)
    r = begin(ap, argv)
    sets = {"standard": benchmark.standard_moves(Axis()),
            "random": random_moves(r.args.random, r.args.seed)}
    models = {"rigid": AxisModel.rigid()}
    if r.args.models:
        models |= {"jerk_limited": AxisModel.jerk_limited(), "two_mass": AxisModel.two_mass()}
    results: dict[str, Any] = {}
    for kind, model in models.items():
        for cls in (EOMPC, TOMPC):
            for name, cases in sets.items():
                if kind != "rigid" and name == "random":
                    cases = cases[:40]
                results[f"{cls.__name__} {kind} {name}"] = row(cls, model, cases)
    rec = finish(r, "bench_warm.py", {"random": r.args.random, "seed": r.args.seed,
                                      "models": list(models), "baseline": "own working sets",
                                      "standard_moves": len(sets["standard"])}, results)
    if r.args.json:
        print_json(rec)
        return
    for key, x in results.items():
        w, o = x["warm"], x["own"]
        line = (f"{key:<28} iterations/step mean {w['mean']:.2f} p99 {w['p99']:.0f} max "
                f"{w['max']} (>25: {w['over_25']}); own sets: mean {o['mean']:.2f} p99 "
                f"{o['p99']:.0f} max {o['max']} (>25: {o['over_25']})")
        print(line)
        if "capped" in x:
            c = x["capped"]
            print(f"{'':<28} cap {x['cap']}: {c['steps_at_cap']} of {c['steps']} steps at "
                  f"it, {c['moves_differing']} moves differ (by {c['max_dy_m']:.3g} m at "
                  f"most, {c['max_dy_end_m']:.3g} m at the end); loss {c['loss_kJ']:.4f} "
                  f"against {c['loss_uncapped_kJ']:.4f} kJ")


if __name__ == "__main__":
    main()
