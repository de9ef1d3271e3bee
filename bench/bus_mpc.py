"""eompc-bus on a machine whose link cannot hold its braking, beside independent EOMPCs and
an NLP of the move on the bus; the step's time.

    python bench/bus_mpc.py [--machine examples/heavy_gantry.toml] [--intervals 200]
                            [--starts 4] [--repeats 3] [--out PATH [--force]] [--json]

The move: x from -0.2 m at 1.5 m/s to 0.9 m, y from rest at -0.4 m to 0.4 m, deadline 1 s,
metered over 1.5 s. Per planner the grid, burnt energy, peak grid power and stored energy at
the end; eompc-bus with its default limit (the independent plans' peak as planned at the
move's start), with the independent EOMPCs' measured peak as its limit, and with a limit
that cannot bind (1 MW: grid energy alone). The reference:
:func:`eomotion.machines.reference.move_reference` (IPOPT from ``--starts`` starts,
``--intervals`` held inputs), with and without that peak limit. The
step: :class:`eomotion.machines.bus_mpc.BusEOMPC` stepped over the move ``--repeats`` times
(median, p90, max; the steps that solved the joint QP apart), and over a move of
``examples/gantry.toml`` on which the bus does not bind.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence

import numpy as np

from _common import add_out_options, begin, finish, print_json
from eomotion.core.machine import Machine
from eomotion.machines.bus_mpc import BusEOMPC
from eomotion.machines.move import machine_move
from eomotion.machines.reference import move_reference

TARGETS = {"x": 0.9, "y": 0.4}
STARTS = {"x": -0.2, "y": -0.4}
V0 = {"x": 1.5, "y": 0.0}
T = 1.0
UNLIMITED_KW = 1e3
"""A peak limit that cannot bind: eompc-bus for grid energy alone."""


def _row(mv) -> dict[str, float]:
    b = mv.bus
    worst = max(max(abs(mv.at_deadline(n)[0]) for n in mv.traces), 0.0)
    return {"grid_kJ": b.grid_kJ, "burnt_kJ": b.burnt_kJ, "peak_grid_kW": b.peak_grid_kW,
            "cap_end_kJ": b.cap_end_kJ, "balance_residual": b.balance_residual,
            "worst_error_at_deadline_m": worst}


def _step_times(machine: Machine, targets, starts, v0, repeats: int) -> dict[str, float]:
    planner = BusEOMPC(machine)
    times, joint = [], []
    for _ in range(repeats):
        planner.reset(starts, v0)
        for k in range(round((T + 0.5) / planner.ts)):
            t0 = time.perf_counter()
            planner.step(targets, max(T - k * planner.ts, 0.0))
            times.append(time.perf_counter() - t0)
            joint.append(planner.info.joint)
    t = np.array(times) * 1e3
    j = np.array(joint)
    return {"steps": int(t.size), "median_ms": float(np.median(t)),
            "p90_ms": float(np.percentile(t, 90)), "max_ms": float(t.max()),
            "joint_steps": int(j.sum()),
            "joint_median_ms": float(np.median(t[j])) if j.any() else None,
            "other_median_ms": float(np.median(t[~j])) if (~j).any() else None}


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--machine", default="examples/heavy_gantry.toml")
    ap.add_argument("--intervals", type=int, default=200)
    ap.add_argument("--starts", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true", help="print the JSON record")
    add_out_options(ap)
    run = begin(ap, argv)
    m = Machine.load(run.args.machine)
    kw = {"time": T, "starts": STARTS, "v0": V0, "with_bound": False}
    ind = machine_move(m, TARGETS, planner="eompc", **kw)
    bus = machine_move(m, TARGETS, planner="eompc-bus", **kw)
    capped = machine_move(m, TARGETS, planner="eompc-bus", peak_grid_kW=ind.bus.peak_grid_kW,
                          **kw)
    unlimited = machine_move(m, TARGETS, planner="eompc-bus", peak_grid_kW=UNLIMITED_KW, **kw)
    window = float(bus.traces["x"].t[-1])
    refs = {}
    for label, peak in (("free", None), ("capped", ind.bus.peak_grid_kW)):
        t0 = time.perf_counter()
        r = move_reference(m, TARGETS, time=T, window=window, starts_at=STARTS, v0=V0,
                           intervals=run.args.intervals, starts=run.args.starts,
                           peak_grid_kW=peak)
        refs[label] = {"grid_kJ": r.grid_kJ, "burnt_kJ": r.burnt_kJ, "energy_kJ": r.energy_kJ,
                       "solved": r.solved, "starts": r.starts,
                       "wall_s": time.perf_counter() - t0}
    rows = {"eompc": _row(ind), "eompc-bus": _row(bus), "eompc-bus-capped": _row(capped),
            "eompc-bus-unlimited": _row(unlimited)}
    ratios = {
        "burnt_capped_over_independent": capped.bus.burnt_kJ / ind.bus.burnt_kJ,
        "grid_capped_over_independent": capped.bus.grid_kJ / ind.bus.grid_kJ,
        "peak_capped_over_independent": capped.bus.peak_grid_kW / ind.bus.peak_grid_kW,
        "grid_capped_over_reference": capped.bus.grid_kJ / refs["capped"]["grid_kJ"],
        "grid_unlimited_over_reference": unlimited.bus.grid_kJ / refs["free"]["grid_kJ"],
        "grid_default_over_reference": bus.bus.grid_kJ / refs["capped"]["grid_kJ"],
        "gap_closed": (ind.bus.grid_kJ - capped.bus.grid_kJ)
        / (ind.bus.grid_kJ - refs["capped"]["grid_kJ"])}
    binding = _step_times(m, TARGETS, STARTS, V0, run.args.repeats)
    gantry = Machine.load("examples/gantry.toml")
    free = _step_times(gantry, {"x": 1.0, "y": -0.4}, {"x": -0.3, "y": 0.0}, None,
                       run.args.repeats)
    results = {"moves": rows, "reference": refs, "ratios": ratios,
               "step_binding": binding, "step_not_binding": free}
    record = finish(run, "bus_mpc.py", {"machine": run.args.machine, "targets": TARGETS,
                                        "starts": STARTS, "v0": V0, "time_s": T,
                                        "window_s": window}, results)
    if run.args.json:
        print_json(record)
        return
    print(f"{run.args.machine}: x {STARTS['x']} -> {TARGETS['x']} m at {V0['x']} m/s, "
          f"y {STARTS['y']} -> {TARGETS['y']} m, deadline {T} s; link "
          f"{m.bus.storage_kJ:.3g} kJ")
    for name, r in rows.items():
        print(f"  {name:<19} grid {r['grid_kJ']:.4f} kJ, burnt {r['burnt_kJ']:.4f}, peak grid "
              f"{r['peak_grid_kW']:.3f} kW, stored at the end {r['cap_end_kJ']:.4f}")
    for label, r in refs.items():
        print(f"  NLP ({label:<6})     grid {r['grid_kJ']:.4f} kJ, burnt {r['burnt_kJ']:.4f} "
              f"({r['solved']} of {r['starts']} starts, {r['wall_s']:.1f} s)")
    print("  capped eompc-bus / independent: burnt {burnt_capped_over_independent:.3f}, grid "
          "{grid_capped_over_independent:.3f}, peak {peak_capped_over_independent:.4f}; / "
          "capped NLP {grid_capped_over_reference:.3f}; unlimited / free NLP "
          "{grid_unlimited_over_reference:.4f}; "
          "share of the gap closed {gap_closed:.3f}".format(**ratios))
    for label, s in (("binding", binding), ("not binding", free)):
        print(f"  step ({label}): median {s['median_ms']:.3f} ms, p90 {s['p90_ms']:.3f}, max "
              f"{s['max_ms']:.3f} over {s['steps']} steps; joint {s['joint_steps']}"
              + ("" if s["joint_median_ms"] is None else
                 f" (median {s['joint_median_ms']:.3f} ms)"))


if __name__ == "__main__":
    main()
