"""The bus-aware EOMPC (issue 21, item 5).

Oracles: DAQP on the QP as the MPC now exposes it against the MPC's own shifted solve; the
rigid axis' block energies against ``PowerModel.loss`` (the closed form of held steps); the
independent EOMPCs where the bus cannot bind (an ideal bus, a large capacitor); an NLP of the
move on the bus by IPOPT (:func:`eomotion.machines.reference.move_reference`) on a machine
built so that independent EOMPCs burn. The contract over random machines is
``tests/test_machine_contract.py`` (``eompc-bus`` is one of its planners).
"""

from __future__ import annotations

import os

import daqp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eomotion.core.machine import Bus, Machine, MachineAxis
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel
from eomotion.generators import EOMPC
from eomotion.machines.bus_mpc import BUS_BLOCKING, BusEOMPC, plan_machine
from eomotion.machines.move import machine_move
from eomotion.machines.reference import move_reference

P_TEST = PowerModel(0.0, 0.05, 0.03, 0.004)


def burning_machine() -> Machine:
    """``examples/heavy_gantry.toml``: a heavy axis moving at 1.5 m/s that must brake (its
    kinetic energy 0.34 kJ, the link's storage 0.15 kJ) beside one that must start:
    independent EOMPCs brake both at the end and burn."""
    return Machine.load("examples/heavy_gantry.toml")


TARGETS = {"x": 0.9, "y": 0.4}
STARTS = {"x": -0.2, "y": -0.4}
V0 = {"x": 1.5, "y": 0.0}


@pytest.fixture(scope="module")
def burning():
    m = burning_machine()
    ind = machine_move(m, TARGETS, time=1.0, planner="eompc", starts=STARTS, v0=V0,
                       with_bound=False)
    bus = machine_move(m, TARGETS, time=1.0, planner="eompc-bus", starts=STARTS, v0=V0,
                       with_bound=False, peak_grid_kW=ind.bus.peak_grid_kW)
    return m, ind, bus


@pytest.mark.parametrize("model", [AxisModel.rigid(), AxisModel.jerk_limited(20, 2, 0.6, 2000),
                                   AxisModel.two_mass(20, 2, 0.8, frequency_hz=12)],
                         ids=["rigid", "jerk_limited", "two_mass"])
def test_the_exposed_energy_qp_is_the_one_the_mpc_solves(model):
    g = EOMPC(model, power=P_TEST)
    g.reset(-0.2, 0.0)
    for k in range(3):
        g.step(0.4, 0.8 - 0.01 * k)
    plan = g.plan_step(0.4, 0.77)
    qp, pr = g.energy_qp(plan, 0.4)
    m = pr.h.shape[0]
    sc = pr.umax
    bu = np.concatenate([np.ones(m), pr.hi])
    bl = np.concatenate([-np.ones(m), pr.lo])
    sense = np.concatenate([np.zeros(m, dtype=np.intc), pr.sense]).astype(np.intc)
    x, _, flag, _ = daqp.solve(pr.h * np.outer(sc, sc), pr.f * sc, pr.a * sc[None, :], bu, bl,
                               sense, primal_tol=1e-9)
    assert flag == 1
    np.testing.assert_allclose(x * sc, plan.u, rtol=0, atol=2e-9 * np.max(np.abs(plan.u)))
    phi, gam = qp.block_maps()
    end = phi[-1] @ np.asarray(g.planning_state(), dtype=float) + gam[-1] @ plan.u
    assert end[model.position] == pytest.approx(0.4, abs=1e-9)
    # applying the plan is the step
    sp, _ = g.apply_plan(plan, 0.4)
    twin = EOMPC(model, power=P_TEST)
    twin.reset(-0.2, 0.0)
    for k in range(3):
        twin.step(0.4, 0.8 - 0.01 * k)
    assert twin.step(0.4, 0.77) == sp


def test_block_energies_of_the_rigid_axis_are_the_closed_form():
    m = Machine((MachineAxis("x", AxisModel.rigid(), P_TEST),), Bus("diode", 1e-4))
    planner = BusEOMPC(m)
    planner.reset({"x": -0.3}, {"x": 0.4})
    ax = planner.axes[0]
    plan = ax.gen.plan_step(0.5, 0.9)
    qp, _ = ax.gen.energy_qp(plan, 0.5)
    maps = planner._energy_maps(0, qp)
    x0 = np.asarray(ax.gen.planning_state(), dtype=float)
    blocks = planner._block_energies(maps, x0, plan.u)
    tau = plan.blocks * planner.ts
    v = np.concatenate(([0.4], 0.4 + np.cumsum(plan.u * tau)))
    closed = [P_TEST.loss(np.array([u]), np.array([t]), float(v0))
              for u, t, v0 in zip(plan.u, tau, v[:-1], strict=True)]
    np.testing.assert_allclose(blocks, closed, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize(("bus", "standby"), [(Bus.ideal(), 0.12), (Bus("diode", 1.0), 2.0)],
                         ids=["ideal", "1 F"])
def test_where_the_bus_cannot_bind_it_is_independent_eompcs(bus, standby):
    # an ideal bus wastes nothing; on 1 F (147 kJ) nothing spills, and a 2 kW standby uses
    # all the braking (< 0.7 kJ) within the 0.5 s after the move
    m = Machine(burning_machine().axes, bus, standby_kW=standby)
    v0 = V0
    command = lambda t: (TARGETS, max(1.0 - t, 0.0))  # noqa: E731
    got, infos, _ = plan_machine(m, command, 1.5, starts=STARTS, v0=v0)
    assert not any(i.joint for i in infos)
    for ax in m.axes:
        alone = EOMPC(ax.model, power=ax.power, blocking=BUS_BLOCKING)
        alone.reset(STARTS[ax.name], v0[ax.name])
        want = [alone.step(TARGETS[ax.name], max(1.0 - 0.01 * k, 0.0)) for k in range(150)]
        assert got[ax.name] == want


def test_it_burns_a_fraction_and_draws_less_at_no_higher_peak(burning):
    _, ind, bus = burning
    assert ind.bus.burnt_kJ > 0.15  # the case: independent EOMPCs burn
    assert bus.bus.burnt_kJ <= 1e-3 * ind.bus.burnt_kJ  # nothing here
    assert bus.bus.grid_kJ <= 0.35 * ind.bus.grid_kJ  # 0.066 against 0.227 kJ here
    assert bus.bus.peak_grid_kW <= ind.bus.peak_grid_kW * (1 + 1e-6)
    for name in ("x", "y"):
        err, vel = bus.at_deadline(name)
        assert abs(err) <= 1e-4 and abs(vel) <= 1e-3
    assert abs(bus.bus.balance_residual) <= 1e-9


def test_the_nlp_of_the_move_is_below_it_and_not_far(burning):
    m, ind, bus = burning
    window = float(bus.traces["x"].t[-1])
    ref = move_reference(m, TARGETS, time=1.0, window=window, starts_at=STARTS, v0=V0,
                         intervals=100, starts=2, peak_grid_kW=ind.bus.peak_grid_kW)
    assert ref.solved == 2
    # the NLP (a finer parametrisation, its own optimiser) is the better plan, and eompc-bus
    # closes 98 % of the independent EOMPCs' gap to it (0.0663 against 0.0637 and 0.227 kJ)
    assert ref.grid_kJ <= bus.bus.grid_kJ
    closed = (ind.bus.grid_kJ - bus.bus.grid_kJ) / (ind.bus.grid_kJ - ref.grid_kJ)
    assert closed >= 0.95


def test_for_grid_energy_alone_it_is_within_two_per_cent_of_the_nlp(burning):
    m, _, _ = burning
    free = machine_move(m, TARGETS, time=1.0, planner="eompc-bus", starts=STARTS, v0=V0,
                        with_bound=False, peak_grid_kW=1e3)  # a limit that cannot bind
    ref = move_reference(m, TARGETS, time=1.0, window=float(free.traces["x"].t[-1]),
                         starts_at=STARTS, v0=V0, intervals=100, starts=2)
    assert ref.grid_kJ <= free.bus.grid_kJ <= 1.02 * ref.grid_kJ  # 0.5 % above here
    assert free.bus.burnt_kJ <= 1e-6


@pytest.mark.xfail(strict=True, reason="issue 21's target at the independent EOMPCs' peak: "
                                       "within 2 % of the NLP with that limit; 6 % above it "
                                       "today (docs/machines.md)")
def test_the_issues_two_per_cent_of_the_nlp_at_their_peak(burning):
    m, ind, bus = burning
    ref = move_reference(m, TARGETS, time=1.0, window=float(bus.traces["x"].t[-1]),
                         starts_at=STARTS, v0=V0, intervals=100, starts=2,
                         peak_grid_kW=ind.bus.peak_grid_kW)
    assert bus.bus.grid_kJ <= 1.02 * ref.grid_kJ


def test_the_nlp_on_an_ideal_bus_is_the_fine_grid_optimum():
    from eomotion.analysis.optimum import reference_optimum

    m = Machine(burning_machine().axes, Bus.ideal(), standby_kW=0.12)
    ref = move_reference(m, TARGETS, time=1.0, window=1.5, starts_at=STARTS, v0=V0,
                         intervals=200, starts=1)
    optimum = sum(reference_optimum(a.model, a.power, STARTS[a.name], V0[a.name],
                                    TARGETS[a.name], 1.0).loss_kJ for a in m.axes)
    assert ref.energy_kJ == pytest.approx(optimum, abs=2e-4)  # 9e-5 here
    assert ref.grid_kJ == pytest.approx(optimum + 0.12 * 1.5, abs=2e-4)


def test_a_new_target_is_a_new_move():
    m = burning_machine()
    first, second = dict(TARGETS), {"x": -0.5, "y": -0.2}

    def command(t):
        return (first, max(1.0 - t, 0.0)) if t < 0.3 else (second, max(1.2 - t, 0.0))

    sps, infos, _ = plan_machine(m, command, 1.6, starts=STARTS, v0=V0)
    assert any(i.joint for i in infos)
    for ax in m.axes:
        traj = sps[ax.name]
        y = np.array([s.y for s in traj])
        v = np.array([s.v for s in traj])
        a = np.array([s.a for s in traj])
        assert np.max(np.abs(a)) <= ax.model.amax * (1 + 1e-9)
        assert np.max(np.abs(v)) <= ax.model.vmax * (1 + 1e-9)
        assert np.max(np.abs(y)) <= ax.model.ymax * (1 + 1e-9)
        k_deadline = round(1.2 / 0.01) - 1
        assert abs(y[k_deadline] - second[ax.name]) <= 1e-4, ax.name
        assert abs(v[k_deadline]) <= 1e-3
        # after the change it goes on toward the old target no further than one EOMPC of
        # the axis under the same command (both brake gently: 0.13 m for y) and never
        # reaches it
        gen = EOMPC(ax.model, power=ax.power)
        gen.reset(STARTS[ax.name], V0[ax.name])
        alone = []
        for k in range(len(traj)):
            tgts, ttg = command(k * 0.01)
            alone.append(gen.step(tgts[ax.name], ttg).y)
        k0 = round(0.3 / 0.01)
        side = np.sign(first[ax.name] - y[k0 - 1])
        excursion = float(np.max(side * (y[k0:] - y[k0 - 1])))
        excursion_alone = float(np.max(side * (np.array(alone[k0:]) - alone[k0 - 1])))
        assert excursion <= excursion_alone + 2e-3, (ax.name, excursion, excursion_alone)
        assert np.all(side * (first[ax.name] - y[k0:]) > 0.05), ax.name


def test_bad_bus_planner_input_is_refused_by_name():
    m = burning_machine()
    with pytest.raises(ValueError, match=r"peak_grid_kW must be above the standbys' 0\.12 kW"):
        machine_move(m, TARGETS, time=1.0, planner="eompc-bus", peak_grid_kW=0.1)
    with pytest.raises(ValueError, match=r"starts of axis 'x': must be in \[-1\.9, 1\.9\]"):
        machine_move(m, TARGETS, time=1.0, planner="eompc-bus", starts={"x": 2.5})
    with pytest.raises(ValueError, match="peak_grid_kW is a limit of eompc-bus's only"):
        machine_move(m, TARGETS, time=1.0, planner="eompc", peak_grid_kW=1.0)
    with pytest.raises(ValueError, match="peak_grid_kW must be in"):
        machine_move(m, TARGETS, time=1.0, planner="eompc-bus", peak_grid_kW=-1.0)
    with pytest.raises(ValueError, match="scp_iterations"):
        BusEOMPC(m, scp_iterations=0)


def test_a_peak_it_cannot_keep_is_said():
    m = burning_machine()
    mv = machine_move(m, TARGETS, time=1.0, planner="eompc-bus", starts=STARTS, v0=V0,
                      with_bound=False, peak_grid_kW=0.13)
    assert any("joint QP failed" in w or "above the limit" in w for w in mv.warnings)
    for name in m.names:  # the independent plans where it failed: still on time
        err, vel = mv.at_deadline(name)
        assert abs(err) <= 1e-3 and abs(vel) <= 1e-2


@settings(max_examples=40 if os.environ.get("HYPOTHESIS_PROFILE") == "long" else 4,
          deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(v0=st.floats(0.8, 2.0), c2=st.floats(0.15, 0.5), cap=st.floats(2e-4, 1.5e-3),
       c0=st.sampled_from([0.0, 0.03]))
def test_where_the_bus_binds_it_plans_jointly_within_every_limit(v0, c2, cap, c0):
    base = burning_machine()
    axes = tuple(MachineAxis(a.name, a.model, PowerModel(c0, a.power.c1, c2, a.power.c3))
                 for a in base.axes)
    m = Machine(axes, Bus("diode", cap), standby_kW=0.12)
    sps, infos, _ = plan_machine(m, lambda t: (TARGETS, max(1.0 - t, 0.0)), 1.5,
                                 starts=STARTS, v0={"x": v0, "y": 0.0})
    assert any(i.joint and not i.reason for i in infos)
    for ax in m.axes:
        y = np.array([s.y for s in sps[ax.name]])
        v = np.array([s.v for s in sps[ax.name]])
        a = np.array([s.a for s in sps[ax.name]])
        assert np.all(np.isfinite(y)) and np.all(np.isfinite(a))
        assert np.max(np.abs(a)) <= ax.model.amax * (1 + 1e-9)
        assert np.max(np.abs(v)) <= ax.model.vmax * (1 + 1e-9)
        assert np.max(np.abs(y)) <= ax.model.ymax * (1 + 1e-9)
        assert abs(y[99] - TARGETS[ax.name]) <= 1e-4 and abs(v[99]) <= 1e-3


def test_the_peak_option_of_another_planner_is_refused_in_one_line(capsys):
    from eomotion.cli import main

    argv = ["machine", "move", "--machine", "examples/heavy_gantry.toml", "--to",
            "x=0.9,y=0.4", "--time", "1.0", "--generator", "eompc", "--peak-grid-kW", "0.5"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--peak-grid-kW" in err and "Traceback" not in err
    assert main(argv[:-3] + ["eompc-bus", "--peak-grid-kW", "0.05"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "above the standbys" in err
