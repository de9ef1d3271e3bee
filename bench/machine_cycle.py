"""The gantry's cycle by every planner, beside an offline optimum of the whole cycle.

    python bench/machine_cycle.py [--machine examples/gantry.toml]
                                  [--cycle examples/gantry_cycle.toml] [--intervals 80]
                                  [--starts 4] [--out PATH [--force]] [--json]

Per planner (time-optimal, ruckig-sync, equal, optimal): whether it meets the cycle time, the
grid, burnt and returned energy of a steady-state cycle, the motion loss, peak grid and
chopper power, the balance residual, the least capacitance that burns nothing. Beside them:
the IPOPT reference of the whole cycle (:mod:`eomotion.machines.reference`, ``--intervals`` per
move, ``--starts`` starts) and the ratios the issue names — optimal against ruckig-sync,
against equal and against the reference — each from this run.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence

from _common import add_out_options, begin, finish, print_json
from eomotion.core.cycle import Cycle
from eomotion.core.machine import Machine
from eomotion.machines.cycle import compare_cycle, earliest_moves
from eomotion.machines.reference import cycle_reference
from eomotion.machines.sizing import size_bus


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--machine", default="examples/gantry.toml")
    ap.add_argument("--cycle", default="examples/gantry_cycle.toml")
    ap.add_argument("--intervals", type=int, default=80, help="the reference's per move")
    ap.add_argument("--starts", type=int, default=4, help="the reference's IPOPT starts")
    ap.add_argument("--json", action="store_true", help="print the JSON record")
    add_out_options(ap)
    run = begin(ap, argv)
    machine, cycle = Machine.load(run.args.machine), Cycle.load(run.args.cycle)
    t0 = time.perf_counter()
    runs = compare_cycle(machine, cycle)
    t_planners = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = cycle_reference(machine, cycle, intervals=run.args.intervals,
                          starts=run.args.starts)
    t_ref = time.perf_counter() - t0
    results: dict[str, object] = {}
    for name, r in runs.items():
        row = r.to_dict()
        if r.feasible:
            row["no_burn_capacitance_F"] = size_bus(machine, r).capacitance_no_spill_F
        results[name] = row
    grid = {k: r.bus.grid_kJ for k, r in runs.items() if r.feasible and r.bus is not None}
    results["reference"] = {"bus_kJ": ref.bus_kJ, "loss_kJ": ref.loss_kJ,
                            "durations_s": list(ref.durations), "starts": ref.starts,
                            "solved": ref.solved, "wall_s": t_ref}
    ratios = {"optimal_over_ruckig_sync": grid["optimal"] / grid["ruckig-sync"],
              "optimal_over_equal": grid["optimal"] / grid["equal"],
              "optimal_over_reference": grid["optimal"] / ref.bus_kJ,
              "loss_optimal_over_equal": runs["optimal"].loss_kJ / runs["equal"].loss_kJ}
    results["ratios"] = ratios
    earliest = earliest_moves(machine, cycle)
    record = finish(run, "machine_cycle.py", {
        "stations": len(cycle.stations), "cycle_time_s": cycle.cycle_time,
        "move_time_s": cycle.move_time, "earliest_s": sum(earliest),
        "planners_wall_s": t_planners}, results)
    if run.args.json:
        print_json(record)
        return
    print(f"{len(cycle.stations)} stations in {cycle.cycle_time:g} s ({cycle.move_time:.4g} s "
          f"of moves, {cycle.move_time - sum(earliest):.4g} s free), "
          f"{machine.bus.rectifier} bus of {machine.bus.storage_kJ:.3g} kJ; planners "
          f"{t_planners:.1f} s, reference {t_ref:.1f} s")
    for name, r in runs.items():
        if not r.feasible or r.bus is None:
            print(f"  {name:<13} infeasible: {r.reason}")
            continue
        b = r.bus
        print(f"  {name:<13} met {r.met!s:<5} grid {b.grid_kJ:.4f} kJ, burnt {b.burnt_kJ:.4f}, "
              f"loss {r.loss_kJ:.4f}, peak grid {b.peak_grid_kW:.3f} kW, peak chopper "
              f"{b.peak_chopper_kW:.3f} kW, balance {b.balance_residual:.0e}")
    print(f"  reference     ∫P_bus {ref.bus_kJ:.4f} kJ (loss {ref.loss_kJ:.4f}; "
          f"{ref.solved} of {ref.starts} starts converged)")
    print("  optimal / ruckig-sync {optimal_over_ruckig_sync:.3f}, optimal / equal "
          "{optimal_over_equal:.3f} (motion loss {loss_optimal_over_equal:.3f}), optimal / "
          "reference {optimal_over_reference:.4f}".format(**ratios))


if __name__ == "__main__":
    main()
