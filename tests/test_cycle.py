"""Cycles under a cycle time and the sizing of the link (issue 21, items 4 and 6).

Oracles: the analytic allocation of a copper-loss-only axis (least ∫c3·a² of a rest-to-rest
move is 12·c3·D²/T³, so the durations that share a budget are ∝ √D), an NLP of the whole
cycle solved by IPOPT (:mod:`eomotion.machines.reference`, no loss curves, no QP, no MPC), the
bus's energy balance, and hand-made step sequences whose least storage is known.
"""

from __future__ import annotations

import json
import types

import numpy as np
import pytest

from eomotion.cli import main
from eomotion.core.cycle import Cycle, Station
from eomotion.core.machine import Bus, Machine, MachineAxis
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel
from eomotion.machines.cycle import CYCLE_PLANNERS, allocate, compare_cycle, earliest_moves
from eomotion.machines.reference import cycle_reference
from eomotion.machines.sizing import size_bus

GANTRY = "examples/gantry.toml"
GANTRY_CYCLE = "examples/gantry_cycle.toml"


def _small_cycle() -> Cycle:
    return Cycle((Station("a", {"x": -1.0, "y": -0.3}, 0.1),
                  Station("b", {"x": 1.0, "y": 0.3}, 0.1),
                  Station("c", {"x": 0.8, "y": 0.4}, 0.1)), 3.5)


@pytest.fixture(scope="module")
def small_runs():
    return Machine.load(GANTRY), _small_cycle(), compare_cycle(Machine.load(GANTRY),
                                                               _small_cycle())


def _copper_only() -> tuple[Machine, Cycle, np.ndarray]:
    machine = Machine((MachineAxis("x", AxisModel.rigid(500.0, 10.0, 2.0),
                                   PowerModel(0.0, 0.0, 0.0, 1.0)),), Bus.ideal())
    xs = [0.0, 1.2, 1.1, 0.8]
    cycle = Cycle(tuple(Station(f"s{i}", {"x": x}, 0.05) for i, x in enumerate(xs)), 3.0)
    return machine, cycle, np.abs(np.diff(xs + [xs[0]]))


# -- the cycle as a value ----------------------------------------------------------------------


def test_the_shipped_cycle_loads_and_fits_the_gantry():
    cycle = Cycle.load(GANTRY_CYCLE)
    machine = Machine.load(GANTRY)
    assert len(cycle.stations) == 9 and cycle.cycle_time == 7.5
    assert cycle.dwell == pytest.approx(0.9) and cycle.move_time == pytest.approx(6.6)
    cycle.check(machine.names, {a.name: a.model.ymax for a in machine.axes})
    moves = cycle.moves()
    assert moves[-1][1] is cycle.stations[0]  # back to the first
    distances = [max(abs(b.at[k] - a.at[k]) for k in "xy") for a, b in moves]
    assert max(distances) / min(distances) > 20  # unequal, as the issue asks


@pytest.mark.parametrize("text, match", [
    ("cycle_time_s = 2.0\n", "needs \\[\\[stations\\]\\]"),
    ("[[stations]]\nat = {x = 0.0}\n[[stations]]\nat = {x = 1.0}\n", "lacks cycle_time_s"),
    ("cycle_time_s = 2.0\nspeed = 1\n", "unknown key speed"),
    ("cycle_time_s = 2.0\n[[stations]]\nat = {x = 0.0}\n", "2 to 64 Station"),
    ("cycle_time_s = 2.0\n[[stations]]\nat = {x = 0.0}\n[[stations]]\nat = {x = 0.0}\n",
     "same place"),
    ("cycle_time_s = 0.1\n[[stations]]\nat = {x = 0.0}\ndwell_s = 0.1\n[[stations]]\n"
     "at = {x = 1.0}\n", "longer than the dwells"),
    ("cycle_time_s = 2.0\n[[stations]]\nat = {x = 0.0}\nwait = 1\n[[stations]]\n"
     "at = {x = 1.0}\n", "unknown key stations\\[0\\].wait"),
    ("cycle_time_s = 2.0\n[[stations]]\ndwell_s = 0.1\n", "lacks 'at'"),
    ("cycle_time_s = = 2\n", "not valid TOML"),
])
def test_a_bad_cycle_file_is_refused_in_one_line(tmp_path, text, match):
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as err:
        Cycle.load(path)
    assert "\n" not in str(err.value) and "c.toml" in str(err.value)


def test_a_cycle_that_does_not_fit_the_machine_is_refused_by_station_and_axis():
    machine = Machine.load(GANTRY)
    ranges = {a.name: a.model.ymax for a in machine.axes}
    lacks = Cycle((Station("a", {"x": 0.0}), Station("b", {"x": 1.0})), 2.0)
    with pytest.raises(ValueError, match="station 'a' lacks axis y"):
        lacks.check(machine.names, ranges)
    extra = Cycle((Station("a", {"x": 0.0, "y": 0.0, "z": 1.0}),
                   Station("b", {"x": 1.0, "y": 0.0, "z": 1.0})), 2.0)
    with pytest.raises(ValueError, match="does not have: 'z'"):
        extra.check(machine.names, ranges)
    far = Cycle((Station("a", {"x": 0.0, "y": 0.0}), Station("b", {"x": 1.0, "y": 0.7})), 2.0)
    with pytest.raises(ValueError, match=r"'b' puts axis 'y' at 0\.7 m, outside its range"):
        far.check(machine.names, ranges)


# -- the allocation against the analytic one and the NLP -----------------------------------


def test_the_allocation_of_a_copper_loss_axis_is_proportional_to_the_root_of_the_distance():
    machine, cycle, distance = _copper_only()
    expected = cycle.move_time * np.sqrt(distance) / np.sqrt(distance).sum()
    alloc = allocate(machine, cycle)
    assert np.sum(alloc.durations) == pytest.approx(cycle.move_time, rel=1e-12)
    assert np.max(np.abs(np.array(alloc.durations) / expected - 1)) <= 1.5e-3  # 4.2e-4 here
    least = float(np.sum(12.0 * distance ** 2 / expected ** 3))
    assert alloc.loss_kJ == pytest.approx(least, rel=1e-3)  # 2.6e-4 here


def test_the_cycle_reference_finds_the_analytic_optimum():
    machine, cycle, distance = _copper_only()
    expected = cycle.move_time * np.sqrt(distance) / np.sqrt(distance).sum()
    ref = cycle_reference(machine, cycle, intervals=40, starts=2)
    assert ref.solved == 2
    np.testing.assert_allclose(ref.durations, expected, rtol=1e-9)  # 8e-14 here
    least = float(np.sum(12.0 * distance ** 2 / expected ** 3))
    # 40 held accelerations a move: 6.3e-4 above the continuous optimum here
    assert 0.0 <= ref.loss_kJ / least - 1.0 <= 2e-3


def test_optimal_is_within_one_percent_of_the_nlp_of_the_whole_cycle(small_runs):
    machine, cycle, runs = small_runs
    ref = cycle_reference(machine, cycle, intervals=40, starts=4)
    best = runs["optimal"]
    assert best.met and best.bus.burnt_kJ == 0.0
    # 0.24 % here: EOMPC on its 100 Hz blocks above the NLP's 40 intervals a move
    assert 0.0 <= best.bus.grid_kJ / ref.bus_kJ - 1.0 <= 0.01
    np.testing.assert_allclose(best.durations, ref.durations, atol=5e-3)


# -- the planners ---------------------------------------------------------------------------


def test_every_planner_meets_the_cycle_and_optimal_spends_least(small_runs):
    machine, cycle, runs = small_runs
    assert tuple(runs) == CYCLE_PLANNERS
    n = round(cycle.cycle_time / 1e-3)
    for name, run in runs.items():
        assert run.feasible and run.met, (name, run.warnings)
        assert run.step_energies.shape == (2, n) and run.y.shape == (2, n + 1)
        assert sum(run.slots) == n
        assert abs(run.bus.balance_residual) <= 1e-9
        assert run.bus.cap_start_kJ == pytest.approx(run.bus.cap_end_kJ, abs=1e-12)
        assert run.join_error_m <= 1e-4, name
        for arrival, t in zip(run.arrivals, run.durations, strict=True):
            assert all(a is not None and a <= t + 1e-9 for a in arrival.values()), name
    grid = {k: r.bus.grid_kJ for k, r in runs.items()}
    assert grid["optimal"] <= grid["equal"] <= min(grid["time-optimal"], grid["ruckig-sync"])
    # the standby of a cycle is the same for all: grid − loss
    for run in runs.values():
        assert run.bus.grid_kJ - run.loss_kJ == pytest.approx(machine.standby_kW * 3.5,
                                                               rel=1e-9)


def test_equal_shares_the_free_time_equally():
    machine, cycle = Machine.load(GANTRY), _small_cycle()
    earliest = np.array(earliest_moves(machine, cycle))
    alloc = allocate(machine, cycle, "equal")
    free = cycle.move_time - earliest.sum()
    np.testing.assert_allclose(np.array(alloc.durations) - earliest, free / 3, rtol=1e-12)
    # the x axis' 2 m move: vmax 3, amax 30 -> 2/3 + 3/30 s
    assert earliest[0] == pytest.approx(2.0 / 3.0 + 0.1, rel=1e-12)


def test_a_cycle_time_too_short_makes_every_planner_infeasible():
    machine = Machine.load(GANTRY)
    cycle = Cycle(_small_cycle().stations, 1.8)
    runs = compare_cycle(machine, cycle)
    assert all(not r.feasible and "less than their earliest" in r.reason
               for r in runs.values())
    assert json.dumps({k: r.to_dict() for k, r in runs.items()}, allow_nan=False)


def test_optimal_plans_against_the_bus_where_eompc_spills():
    machine = Machine.load("examples/heavy_gantry.toml")
    cycle = Cycle((Station("a", {"x": -1.2, "y": -0.4}, 0.05),
                   Station("b", {"x": 1.2, "y": 0.4}, 0.05)), 2.0)
    runs = compare_cycle(machine, cycle, ("equal", "optimal"))
    best = runs["optimal"]
    assert best.met and any("the bus binds" in w for w in best.warnings)
    assert best.bus.grid_kJ <= runs["equal"].bus.grid_kJ
    if any("eompc-bus's" in w for w in best.warnings):
        assert best.bus.burnt_kJ < runs["equal"].bus.burnt_kJ
    assert abs(best.bus.balance_residual) <= 1e-9


def test_a_cycle_that_names_other_axes_is_refused_before_any_work():
    machine = Machine.load(GANTRY)
    only_x = Cycle((Station("a", {"x": 0.0}), Station("b", {"x": 1.0})), 2.0)
    for call in (lambda: allocate(machine, only_x), lambda: compare_cycle(machine, only_x),
                 lambda: earliest_moves(machine, only_x)):
        with pytest.raises(ValueError, match="lacks axis y"):
            call()
    with pytest.raises(ValueError, match="cycle_time_s must be in"):
        Cycle.from_dict({"cycle_time_s": 100.0, "stations": [{"at": {"x": 0.0}},
                                                              {"at": {"x": 1.0}}]})


def test_a_bus_that_burns_is_in_steady_state_and_balanced():
    machine = Machine.load(GANTRY)
    machine = Machine(machine.axes, Bus("diode", 2e-6), machine.standby_kW)
    runs = compare_cycle(machine, _small_cycle(), ("time-optimal",))
    bus = runs["time-optimal"].bus
    assert bus.burnt_kJ > 0.0 and abs(bus.balance_residual) <= 1e-9
    assert bus.cap_start_kJ == pytest.approx(bus.cap_end_kJ, abs=1e-12)
    assert bus.grid_kJ == pytest.approx(bus.bus_kJ + bus.burnt_kJ, rel=1e-12)


# -- sizing ---------------------------------------------------------------------------------


def _hand_run(steps: list[float]) -> types.SimpleNamespace:
    return types.SimpleNamespace(planner="hand", feasible=True,
                                 step_energies=np.array([steps]))


def test_the_least_storage_that_burns_nothing_is_the_largest_braking_of_a_hand_made_cycle():
    # draw 1 kJ, brake 0.3 kJ in three steps, draw, brake 0.1: the capacitor must hold 0.3
    machine = Machine((MachineAxis("x", AxisModel.rigid(), PowerModel(0, 0, 0, 1e-3)),),
                      Bus("diode", 3e-3, 560.0, 780.0))
    steps = [1.0, -0.1, -0.1, -0.1, 0.5, -0.1, 0.2]
    s = size_bus(machine, _hand_run(steps))
    assert s.storage_no_spill_kJ == pytest.approx(0.3, abs=2e-9)
    assert s.capacitance_no_spill_F == pytest.approx(2 * 0.3e3 / (780.0 ** 2 - 560.0 ** 2),
                                                     rel=1e-7)
    assert s.burnt_no_cap_kJ == pytest.approx(0.4, rel=1e-12)
    assert s.peak_chopper_no_cap_kW == pytest.approx(100.0, rel=1e-12)  # 0.1 kJ in 1 ms
    assert machine.bus.storage_kJ > 0.3 and s.burnt_kJ == 0.0
    spill = np.array(s.curve_spill_kJ)
    assert spill[0] == pytest.approx(0.4) and np.all(np.diff(spill) <= 1e-15)
    assert spill[-1] == 0.0


def test_sizing_refuses_an_infeasible_run():
    machine = Machine.load(GANTRY)
    with pytest.raises(ValueError, match="feasible cycle run"):
        size_bus(machine, types.SimpleNamespace(feasible=False))


# -- the CLI --------------------------------------------------------------------------------


def _write_small(tmp_path) -> str:
    text = ("cycle_time_s = 3.5\n"
            "[[stations]]\nname = 'a'\nat = { x = -1.0, y = -0.3 }\ndwell_s = 0.1\n"
            "[[stations]]\nname = 'b'\nat = { x = 1.0, y = 0.3 }\ndwell_s = 0.1\n"
            "[[stations]]\nname = 'c'\nat = { x = 0.8, y = 0.4 }\ndwell_s = 0.1\n")
    path = tmp_path / "cycle.toml"
    path.write_text(text)
    return str(path)


def test_machine_cycle_and_size_cli(tmp_path, capsys):
    cycle = _write_small(tmp_path)
    plot = tmp_path / "cycle.png"
    # the two planners without EOMPC (the library's tests run the others on this cycle)
    assert main(["machine", "cycle", "--machine", GANTRY, "--cycle", cycle,
                 "--planners", "time-optimal,ruckig-sync", "--json", "--plot",
                 str(plot)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"time-optimal", "ruckig-sync"} and plot.stat().st_size > 10_000
    for key in ("grid_kJ", "burnt_kJ", "returned_kJ", "cap_start_kJ", "cap_end_kJ",
                "peak_grid_kW", "peak_chopper_kW", "balance_residual"):
        assert key in out["ruckig-sync"]["bus"]
    assert out["ruckig-sync"]["met"] and len(out["ruckig-sync"]["durations_s"]) == 3
    # the plot is not overwritten without --force: one line, exit 2
    assert main(["machine", "cycle", "--machine", GANTRY, "--cycle", cycle,
                 "--plot", str(plot)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists" in err
    assert main(["machine", "size", "--machine", GANTRY, "--cycle", cycle,
                 "--planners", "time-optimal"]) == 0
    out = capsys.readouterr().out
    assert "no spill C mF" in out and "time-optimal" in out


@pytest.mark.parametrize("argv, match", [
    (["--planners", "fastest"], "--planners"),
    (["--cycle", "nowhere.toml"], "nowhere.toml"),
])
def test_machine_cycle_cli_refuses_bad_input_in_one_line(tmp_path, capsys, argv, match):
    cycle = _write_small(tmp_path)
    base = {"--machine": GANTRY, "--cycle": cycle}
    base.update(dict(zip(argv[::2], argv[1::2], strict=True)))
    args = ["machine", "cycle"] + [x for kv in base.items() for x in kv]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err and "Traceback" not in err
