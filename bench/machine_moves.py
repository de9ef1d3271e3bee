"""Synchronised machine moves: every axis at its target and at rest at the deadline?

    python bench/machine_moves.py [--moves 12] [--seed 0] [--planners eompc,ruckig-sync-jit]
                                  [--out PATH [--force]] [--json]

A machine of a rigid, a jerk-limited and a two-mass axis on a diode bus; random moves (start,
start velocity and target per axis, a deadline between 1.2 and 2 times the slowest axis'
time-optimal time) planned by each planner. Per planner: the worst position error and speed at
the deadline over all axes and moves, the mean grid and burnt energy per move, the worst
balance residual and whether the lower bound stayed below the grid energy.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np

from _common import add_out_options, begin, finish, print_json
from eomotion.core.machine import Bus, Machine, MachineAxis
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel
from eomotion.machines.move import machine_move

P_AXIS = PowerModel(0.0, 0.081, 0.062, 0.005)


def machine() -> Machine:
    return Machine((MachineAxis("x", AxisModel.rigid(), P_AXIS),
                    MachineAxis("y", AxisModel.jerk_limited(20.0, 2.0, 0.6, 2000.0), P_AXIS),
                    MachineAxis("z", AxisModel.two_mass(20.0, 2.0, 0.8, frequency_hz=12.0),
                                P_AXIS)),
                   Bus("diode", 1e-3), standby_kW=0.05)


def moves(n: int, seed: int, m: Machine) -> list[tuple[dict, dict, dict, float]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        starts, v0, targets = {}, {}, {}
        t_opt = 0.0
        for a in m.axes:
            ymax, vmax = a.model.ymax, a.model.vmax
            starts[a.name] = float(rng.uniform(-0.8, 0.8) * ymax)
            v0[a.name] = 0.0 if a.model.kind == "two_mass" else float(
                rng.uniform(-0.3, 0.3) * vmax)
            targets[a.name] = float(rng.uniform(-0.8, 0.8) * ymax)
            t_opt = max(t_opt, a.model.axis().min_time(starts[a.name], v0[a.name],
                                                       targets[a.name]))
        out.append((starts, v0, targets, float(rng.uniform(1.2, 2.0) * max(t_opt, 0.2))))
    return out


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--planners", default="eompc,ruckig-sync-jit")
    ap.add_argument("--json", action="store_true", help="print the JSON record")
    add_out_options(ap)
    run = begin(ap, argv)
    m = machine()
    cases = moves(run.args.moves, run.args.seed, m)
    results = {}
    for planner in run.args.planners.split(","):
        errs, vels, grid, burnt, resid, bound_ok, bounded = [], [], [], [], [], True, 0
        for starts, v0, targets, time in cases:
            if planner.startswith("ruckig") and any(a.model.kind == "two_mass"
                                                    for a in m.axes):
                mm = Machine(tuple(a for a in m.axes if a.model.kind != "two_mass"), m.bus,
                             m.standby_kW)
                keep = mm.names
                starts, v0, targets = ({k: d[k] for k in keep} for d in (starts, v0, targets))
            else:
                mm = m
            mv = machine_move(mm, targets, time=time, planner=planner, starts=starts, v0=v0)
            for name in mm.names:
                e, v = mv.at_deadline(name)
                errs.append(abs(e))
                vels.append(abs(v))
            grid.append(mv.bus.grid_kJ)
            burnt.append(mv.bus.burnt_kJ)
            resid.append(abs(mv.bus.balance_residual))
            if mv.bound_grid_kJ is not None:
                bounded += 1
                bound_ok &= mv.bound_grid_kJ <= mv.bus.grid_kJ
        results[planner] = {"moves": len(cases), "worst_error_at_deadline_m": max(errs),
                            "worst_speed_at_deadline_m_s": max(vels),
                            "mean_grid_kJ": float(np.mean(grid)),
                            "mean_burnt_kJ": float(np.mean(burnt)),
                            "worst_balance_residual": max(resid), "moves_with_bound": bounded,
                            "bound_below": bound_ok}
    record = finish(run, "machine_moves.py", {"axes": ["rigid", "jerk_limited", "two_mass"],
                                              "seed": run.args.seed}, results)
    if run.args.json:
        print_json(record)
        return
    print(f"{run.args.moves} random synchronised moves (rigid, jerk-limited, two-mass axes; "
          f"Ruckig without the two-mass one)")
    for planner, r in results.items():
        print(f"  {planner:<16} worst |error| at T {r['worst_error_at_deadline_m'] * 1e3:.3f} mm,"
              f" worst |v| at T {r['worst_speed_at_deadline_m_s']:.2e} m/s, grid "
              f"{r['mean_grid_kJ']:.3f} kJ/move, burnt {r['mean_burnt_kJ']:.4f} kJ/move, "
              f"balance {r['worst_balance_residual']:.1e}, bound below the grid energy: "
              f"{r['bound_below']} ({r['moves_with_bound']} of {r['moves']} moves with one)")


if __name__ == "__main__":
    main()
