"""A machine as a value and the metering of its DC bus (issue 21, items 1-2).

Oracles: the storage formula ½C(U_ch² − U_n²) by hand, energy flows of hand-made step
sequences, an independent recurrence on the link's voltage (U² moves by 2e/C, clamped to
[U_n, U_ch]) over random sequences, and a single axis on an ideal bus against the loop's own
energy of the same move.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from eomotion.core.machine import Bus, Machine, MachineAxis
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel
from eomotion.generators import EOMPC
from eomotion.loop.sim import simulate
from eomotion.metering.bus import meter_bus

GANTRY = "examples/gantry.toml"


def test_the_usable_storage_is_half_c_times_the_difference_of_the_squares():
    bus = Bus("diode", 2.2e-3, 560.0, 780.0)
    assert bus.storage_kJ == pytest.approx(0.5 * 2.2e-3 * (780.0 ** 2 - 560.0 ** 2) / 1e3,
                                           rel=1e-15)
    assert bus.storage_kJ == pytest.approx(0.32428, rel=1e-12)
    assert bus.voltage(0.0) == 560.0 and bus.voltage(bus.storage_kJ) == pytest.approx(780.0)
    assert Bus.ideal().storage_kJ == 0.0


@pytest.mark.parametrize("kwargs,match", [
    ({"rectifier": "thyristor"}, r"^rectifier must be one of diode, active"),
    ({"capacitance": -1e-3}, r"^capacitance must be"),
    ({"capacitance": math.inf}, r"^capacitance must be a finite number"),
    ({"u_nominal": 800.0}, r"^u_chopper must be above u_nominal = 800 V"),
    ({"efficiency": 0.9}, r"^efficiency is an active front end's"),
    ({"rectifier": "active", "efficiency": 0.0}, r"^efficiency must be in \(0, 1\]"),
    ({"rectifier": "active", "efficiency": 1.2}, r"^efficiency must be in \(0, 1\]"),
])
def test_a_bad_bus_is_refused_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Bus(**kwargs)


def test_the_shipped_gantry_loads():
    m = Machine.load(GANTRY)
    assert m.names == ("x", "y")
    assert m.axis("x").model == AxisModel.rigid(30.0, 3.0, 1.9)
    assert m.axis("y").model.kind == "jerk_limited"
    assert m.axis("x").power == PowerModel(0.0, 0.081, 0.062, 0.005)
    assert m.bus.rectifier == "diode" and m.bus.storage_kJ == pytest.approx(0.32428)
    assert m.standby_kW == 0.12
    with pytest.raises(ValueError, match=r"^axis must be one of x, y, got 'z'"):
        m.axis("z")


@pytest.mark.parametrize("text,match", [
    ("standby_kW = 0.1\n", r"needs \[axes.NAME\] tables"),
    ("[axes.x]\npower = {c1 = 0.1}\n", r"'axes.x' lacks its model"),
    ("[axes.x]\nmodel = {kind = 'rigid'}\nspeed = 3\n", r"unknown key axes.x.speed"),
    ("[bus]\ncapacity_F = 1e-3\n[axes.x]\nmodel = {kind = 'rigid'}\n",
     r"unknown key bus.capacity_F"),
    ("[bus]\nchopper_V = 500.0\n[axes.x]\nmodel = {kind = 'rigid'}\n",
     r"bus.chopper_V must be above nominal_V = 560 V"),
    ("[axes.x]\nmodel = {kind = 'warp'}\n", r"axes.x.model: 'kind' must be one of"),
    ("[axes.x]\nmodel = {kind = 'rigid'}\npower = {c1 = -1.0}\n", r"axes.x: c1"),
    ("standby_kW = -1\n[axes.x]\nmodel = {kind = 'rigid'}\n", r"standby_kW"),
    ("[axes.x\n", r"not valid TOML"),
])
def test_a_bad_machine_file_is_refused_in_one_line(tmp_path, text, match):
    path = tmp_path / "m.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match=match) as info:
        Machine.load(path)
    assert str(info.value).startswith(f"machine file {str(path)!r}")
    assert "\n" not in str(info.value)


def test_energy_flows_of_a_hand_made_sequence():
    # 1 kJ of storage; draw 0.5, brake 0.8 (stored), brake 0.5 (0.2 stored, 0.3 spilt),
    # draw 0.4 (from the capacitors), draw 0.8 (0.6 from them, 0.2 from the grid)
    c = 2e3 * 1.0 / (780.0 ** 2 - 560.0 ** 2)
    seq = [0.5, -0.8, -0.5, 0.4, 0.8]
    diode = meter_bus(np.array(seq), 1.0, Bus("diode", c))
    assert diode.grid_kJ == pytest.approx(0.7)
    assert diode.burnt_kJ == pytest.approx(0.3) and diode.returned_kJ == 0.0
    assert diode.cap_kJ.tolist() == pytest.approx([0.0, 0.0, 0.8, 1.0, 0.6, 0.0])
    assert diode.peak_grid_kW == pytest.approx(0.5) and diode.peak_chopper_kW == pytest.approx(0.3)
    active = meter_bus(np.array(seq), 1.0, Bus("active", c, efficiency=0.9))
    assert active.grid_kJ == pytest.approx(0.7) and active.burnt_kJ == 0.0
    assert active.returned_kJ == pytest.approx(0.27) and active.peak_chopper_kW == 0.0
    for e in (diode, active):
        assert abs(e.balance_residual) < 1e-12
        assert e.bus_kJ == pytest.approx(sum(seq))


def test_axes_share_a_step_and_the_standby_is_drawn():
    # one axis brakes what the other draws in the same step: nothing reaches the capacitors
    e = meter_bus(np.array([[0.3, 0.3], [-0.3, -0.1]]), 0.5, Bus("diode", 0.0),
                  standby_kW=0.2)
    # step 0: 0.3 − 0.3 + 0.2·0.5 = 0.1 kJ; step 1: 0.3 − 0.1 + 0.1 = 0.3 kJ
    assert e.grid_kJ == pytest.approx(0.4)
    assert e.grid_kW.tolist() == pytest.approx([0.2, 0.6])
    assert e.burnt_kJ == 0.0


@settings(max_examples=200, deadline=None)
@given(seq=st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=60),
       c=st.one_of(st.just(0.0), st.floats(1e-6, 0.02)), eta=st.floats(0.5, 1.0),
       active=st.booleans(),
       start=st.floats(0.0, 1.0), standby=st.floats(0.0, 0.5))
def test_the_balance_closes_and_the_link_voltage_agrees(seq, c, eta, active, start, standby):
    bus = Bus("active", c, efficiency=eta) if active else Bus("diode", c)
    dt = 0.01
    cap0 = start * bus.storage_kJ
    e = meter_bus(np.array(seq), dt, bus, standby_kW=standby, cap_start_kJ=cap0)
    assert abs(e.balance_residual) < 1e-9
    assert np.all(e.cap_kJ >= 0.0) and np.all(e.cap_kJ <= bus.storage_kJ * (1 + 1e-12))
    assert e.grid_kJ >= 0.0 and e.burnt_kJ >= 0.0 and e.returned_kJ >= 0.0
    # the oracle: the link's voltage, U² moving by 2e/C within [U_n², U_ch²]
    un2, uc2 = bus.u_nominal ** 2, bus.u_chopper ** 2
    u2, grid, spill = un2 + 2e3 * cap0 / c if c > 0 else un2, 0.0, 0.0
    for x in np.array(seq) + standby * dt:
        if c == 0.0:
            grid, spill = grid + max(x, 0.0), spill + max(-x, 0.0)
            continue
        want = u2 - 2e3 * x / c
        if want < un2:
            grid += (un2 - want) * c / 2e3
        elif want > uc2:
            spill += (want - uc2) * c / 2e3
        u2 = min(max(want, un2), uc2)
    assert e.grid_kJ == pytest.approx(grid, abs=1e-9)
    assert (e.returned_kJ / eta if active else e.burnt_kJ) == pytest.approx(spill, abs=1e-9)
    assert bus.voltage(e.cap_end_kJ) == pytest.approx(math.sqrt(u2), rel=1e-9)


def test_one_axis_on_an_ideal_bus_is_metered_as_todays_move():
    axis_power = PowerModel(0.0, 0.081, 0.062, 0.005)  # the machine's standby apart
    trace = simulate(EOMPC(power=axis_power), 1.0, duration=1.5, y0=0.0, v0=3.0, deadline=1.2,
                     power=axis_power)
    steps = np.diff(trace.energy)
    assert steps.min() < 0.0  # the move brakes: some steps give energy back
    ideal = meter_bus(steps, trace.dt, Bus.ideal())
    assert ideal.grid_kJ - ideal.returned_kJ == pytest.approx(trace.energy[-1], rel=1e-12)
    # on a diode bus without storage every braking step is burnt
    bare = meter_bus(steps, trace.dt, Bus("diode", 0.0))
    assert bare.grid_kJ == pytest.approx(steps[steps > 0].sum(), rel=1e-12)
    assert bare.burnt_kJ == pytest.approx(-steps[steps < 0].sum(), rel=1e-12)
    # a machine of that one axis is a value of its own
    m = Machine((MachineAxis("x", AxisModel.rigid(), PowerModel.table1()),), Bus.ideal())
    assert m.names == ("x",)


def test_bad_metering_inputs_are_refused_by_name():
    with pytest.raises(ValueError, match=r"^step_energies must be finite"):
        meter_bus(np.array([0.1, math.nan]), 0.01, Bus())
    with pytest.raises(ValueError, match=r"^cap_start_kJ must be in \[0, 0\]"):
        meter_bus(np.array([0.1]), 0.01, Bus(), cap_start_kJ=1.0)
    with pytest.raises(TypeError, match=r"^bus"):
        meter_bus(np.array([0.1]), 0.01, "diode")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^axes must have unique names"):
        ax = MachineAxis("x", AxisModel.rigid(), PowerModel.table1())
        Machine((ax, ax))


# -- synchronised moves (issue 21, item 3) -------------------------------------------------

from eomotion.analysis.moves import run_move  # noqa: E402
from eomotion.cli import main  # noqa: E402
from eomotion.generators import GeneratorSpec  # noqa: E402
from eomotion.machines.move import machine_move, planners  # noqa: E402

P_AXIS = PowerModel(0.0, 0.081, 0.062, 0.005)


def _three_kinds() -> Machine:
    return Machine((MachineAxis("x", AxisModel.rigid(), P_AXIS),
                    MachineAxis("y", AxisModel.jerk_limited(20.0, 2.0, 0.6, 2000.0), P_AXIS),
                    MachineAxis("z", AxisModel.two_mass(20.0, 2.0, 0.8, frequency_hz=12.0),
                                P_AXIS)),
                   Bus("diode", 1e-3), standby_kW=0.05)


@pytest.fixture(scope="module")
def eompc_move():
    return machine_move(_three_kinds(), {"x": 0.8, "y": -0.3, "z": 0.4}, time=0.9,
                        planner="eompc", starts={"x": -0.2})


def test_every_axis_is_at_its_target_and_at_rest_at_the_deadline(eompc_move):
    for name in ("x", "y", "z"):
        err, vel = eompc_move.at_deadline(name)
        assert abs(err) <= 1e-4 and abs(vel) <= 1e-3, (name, err, vel)
        assert eompc_move.reports[name].metrics.limits_ok, name
    assert abs(eompc_move.bus.balance_residual) < 1e-9
    assert eompc_move.bound_grid_kJ is not None
    assert eompc_move.bound_grid_kJ <= eompc_move.bus.grid_kJ  # a bound is below


def test_the_bus_adds_the_axes_energies_and_the_standby(eompc_move):
    traces = eompc_move.traces.values()
    n = min(tr.t.size for tr in traces)
    window = (n - 1) * 1e-3
    axes = sum(float(tr.energy[n - 1]) for tr in traces)
    assert eompc_move.bus.bus_kJ == pytest.approx(axes + 0.05 * window, rel=1e-12)


def test_ruckig_sync_arrives_together_after_rucks_own_multi_dof_duration():
    from ruckig import InputParameter, Ruckig, Trajectory

    m = Machine((MachineAxis("x", AxisModel.rigid(), P_AXIS),
                 MachineAxis("y", AxisModel.jerk_limited(20.0, 2.0, 0.6, 2000.0), P_AXIS)))
    targets, starts = {"x": 1.2, "y": -0.5}, {"x": -0.4, "y": 0.1}
    sync = machine_move(m, targets, time=1.2, planner="ruckig-sync", starts=starts)
    # the oracle: Ruckig's own time synchronisation of the two DoFs
    inp = InputParameter(2)
    inp.current_position, inp.current_velocity = [-0.4, 0.1], [0.0, 0.0]
    inp.current_acceleration = [0.0, 0.0]
    inp.target_position, inp.target_velocity = [1.2, -0.5], [0.0, 0.0]
    inp.target_acceleration = [0.0, 0.0]
    inp.max_velocity, inp.max_acceleration = [3.0, 2.0], [30.0, 20.0]
    inp.max_jerk = [math.inf, 2000.0]
    traj = Trajectory(2)
    Ruckig(2).calculate(inp, traj)
    assert sync.sync_duration == pytest.approx(traj.duration, abs=1e-9)
    k = math.ceil(traj.duration / 1e-3)
    for name in ("x", "y"):  # both reach their targets at that common duration
        trace = sync.traces[name]
        assert abs(trace.y[k] - targets[name]) <= 1e-5, name
        assert abs(trace.y[k - 50] - targets[name]) > 1e-3, name  # not long before
        assert sync.reports[name].metrics.arrival_s <= traj.duration
    jit = machine_move(m, targets, time=1.2, planner="ruckig-sync-jit", starts=starts)
    for name in ("x", "y"):
        err, vel = jit.at_deadline(name)
        assert abs(err) <= 1e-3 and abs(vel) <= 1e-2, (name, err, vel)
        assert jit.reports[name].metrics.arrival_s >= 1.1  # stretched to the deadline
    assert jit.bus.grid_kJ < sync.bus.grid_kJ  # later is cheaper
    for move in (sync, jit):
        assert move.bound_grid_kJ is not None and move.bound_grid_kJ <= move.bus.grid_kJ


def test_one_axis_on_an_ideal_bus_is_todays_move():
    m = Machine((MachineAxis("x", AxisModel.rigid(), PowerModel.table1()),), Bus.ideal())
    one = machine_move(m, {"x": 1.0}, time=0.8, planner="eompc", starts={"x": -0.5},
                       v0={"x": 1.0})
    report, trace = run_move(GeneratorSpec("eompc"), 1.0, y0=-0.5, v0=1.0, deadline=0.8,
                             window=one.traces["x"].t[-1], with_optimum=False)
    assert one.bus.grid_kJ - one.bus.returned_kJ == pytest.approx(float(trace.energy[-1]),
                                                                 rel=1e-12)
    assert one.reports["x"].metrics.energy_kJ == report.metrics.energy_kJ


def test_bad_machine_moves_are_refused_by_name():
    m = _three_kinds()
    with pytest.raises(ValueError, match=r"^targets must give every axis, missing z"):
        machine_move(m, {"x": 0.1, "y": 0.1}, time=1.0)
    with pytest.raises(ValueError, match=r"^starts names an axis the machine does not have"):
        machine_move(m, {"x": 0.1, "y": 0.1, "z": 0.1}, time=1.0, starts={"w": 0.0})
    with pytest.raises(ValueError, match=r"^planner must be one of"):
        machine_move(m, {"x": 0.1, "y": 0.1, "z": 0.1}, time=1.0, planner="warp")
    with pytest.raises(ValueError, match=r"^planner 'ptos' cannot plan axis 'y'"):
        machine_move(m, {"x": 0.1, "y": 0.1, "z": 0.1}, time=1.0, planner="ptos")
    with pytest.raises(ValueError, match=r"^planner ruckig-sync plans rigid and jerk-limited"):
        machine_move(m, {"x": 0.1, "y": 0.1, "z": 0.1}, time=1.0, planner="ruckig-sync")
    assert "eompc" in planners() and "ruckig-sync-jit" in planners()


def test_machine_move_cli(tmp_path, capsys):
    import json

    assert main(["machine", "move", "--machine", GANTRY, "--to", "x=0.6,y=-0.2", "--time",
                 "0.8", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["axes"]) == {"x", "y"} and d["planner"] == "eompc"
    for key in ("grid_kJ", "burnt_kJ", "returned_kJ", "cap_start_kJ", "cap_end_kJ",
                "peak_grid_kW", "peak_chopper_kW", "balance_residual"):
        assert key in d["bus"]
    plot = tmp_path / "m.png"
    assert main(["machine", "move", "--machine", GANTRY, "--to", "x=0.6,y=-0.2", "--time",
                 "0.8", "--generator", "ruckig-sync", "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    assert "Ruckig's common duration" in out and plot.stat().st_size > 0
    for argv, said in ((["--to", "x=0.6"], "--to must give every axis, missing y"),
                       (["--to", "x=0.6,y=q"], "--to must be NAME=NUMBER pairs"),
                       (["--to", "x=0.6,y=0", "--generator", "ptos"],
                        "cannot plan axis 'y'")):
        assert main(["machine", "move", "--machine", GANTRY, "--time", "0.8", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and said in err[0], err
    bad = tmp_path / "bad.toml"
    bad.write_text("[axes.x]\nmodel = {kind = 'rigid'}\nspeed = 1\n", encoding="utf-8")
    assert main(["machine", "move", "--machine", str(bad), "--to", "x=0.1", "--time",
                 "0.8"]) == 2
    assert "unknown key axes.x.speed" in capsys.readouterr().err


def test_the_lower_bound_is_the_tasks_whatever_the_planner():
    m = Machine((MachineAxis("x", AxisModel.rigid(), P_AXIS),
                 MachineAxis("y", AxisModel.jerk_limited(20.0, 2.0, 0.6, 2000.0), P_AXIS)))
    task = dict(starts={"x": -0.3}, v0={"x": 0.5}, time=0.9)
    moves = {p: machine_move(m, {"x": 1.0, "y": -0.4}, planner=p, **task)
             for p in ("eompc", "tompc", "ruckig-sync", "ruckig-sync-jit")}
    bounds = [mv.bound_grid_kJ for mv in moves.values()]
    assert all(b is not None for b in bounds)
    assert max(bounds) - min(bounds) <= 1e-9 * max(bounds)  # one task, one bound
    for name, mv in moves.items():
        assert mv.bound_grid_kJ <= mv.bus.grid_kJ, name  # below every planner that does it
        assert mv.warnings == (), name


def test_a_move_that_misses_the_task_has_no_bound_and_says_why():
    m = Machine((MachineAxis("x", AxisModel.rigid(), P_AXIS),), Bus("diode", 0.0))
    late = machine_move(m, {"x": 1.5}, starts={"x": -0.3}, time=0.7, planner="peos-paper")
    assert late.reports["x"].metrics.arrival_s > 0.7  # the published PEOS is late here
    assert late.bound_grid_kJ is None
    assert late.warnings == ("axis x is not within 1 mm of its target from the deadline on "
                             "and at rest at the end: no lower bound",)
    with pytest.raises(ValueError, match=r"^targets of axis 'x': target must be in"):
        machine_move(m, {"x": 5.0}, time=0.7)
