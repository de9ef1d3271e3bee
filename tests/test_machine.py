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
     r"bus.chopper_V must be above u_nominal"),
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
