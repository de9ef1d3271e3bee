"""Ruckig baselines and energy bounds."""

import dataclasses
import json
import math

import numpy as np
import pytest
from ruckig import InputParameter, Result, Ruckig, Trajectory

from eomotion import Axis, PowerModel, move_metrics, simulate
from eomotion.analysis.lower_bounds import cosh_bound, move_bound, window_bound
from eomotion.analysis.optimum import reference_optimum
from eomotion.badminton.rally import (
    RallySettings,
    bound_run,
    make_scenario,
    run_generator,
)
from eomotion.cli.app import main
from eomotion.generators import EOMPC, PEOS, PTOS, TOMPC, RuckigGenerator, Status

AX, P = Axis(), PowerModel.table1()


def ruckig_offline(y0, target, duration=None, jmax=math.inf):
    """Ruckig's own trajectory, computed once, for comparison."""
    otg = Ruckig(1)
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [y0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [target], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [AX.vmax], [AX.amax], [jmax]
    if duration is not None:
        inp.minimum_duration = duration
    traj = Trajectory(1)
    assert otg.calculate(inp, traj) == Result.Working
    return traj


@pytest.mark.parametrize("jit,deadline,jmax", [(False, None, math.inf), (True, 1.0, math.inf),
                                               (False, None, 2000.0), (True, 1.2, 2000.0)])
def test_loop_reproduces_ruckigs_own_trajectory(jit, deadline, jmax):
    gen = RuckigGenerator(AX, just_in_time=jit, jmax=jmax)
    trace = simulate(gen, 0.9, y0=-0.3, duration=1.5, deadline=deadline)
    traj = ruckig_offline(-0.3, 0.9, deadline, jmax)
    t = trace.t[trace.t <= traj.duration]
    ref = np.array([traj.at_time(float(ti))[0][0] for ti in t])
    # within 10 µm: the held mean acceleration differs from the profile where it switches
    # (or, with a jerk limit, ramps) inside a 1 ms step
    np.testing.assert_allclose(trace.y_ref[: t.size], ref, atol=1e-5)
    np.testing.assert_allclose(trace.y[: t.size], ref, atol=1e-5)  # the nominal plant follows
    m = move_metrics(trace, AX, 0.9, deadline)
    assert m.limits_ok and abs(trace.y[-1] - 0.9) < 1e-6


def test_just_in_time_keeps_full_acceleration_and_arrives_on_time():
    trace = simulate(RuckigGenerator(AX, just_in_time=True), 1.2, duration=1.5, deadline=1.0)
    m = move_metrics(trace, AX, 1.2, 1.0)
    assert m.peak_acceleration == pytest.approx(AX.amax)
    assert 0.95 <= m.arrival_s <= 1.0 and m.error_at_deadline_m < 1e-3
    optimum = cosh_bound(P, 1.2, 1.0)[0]
    assert 1.6 <= m.loss_kJ / optimum <= 2.4  # NOTES: 1.6-2.4x the optimum on such moves
    bound = move_bound(AX, P, 0.0, 0.0, 1.2, m.window_s, 1.0)
    assert bound <= optimum and m.loss_kJ >= bound


def test_a_ruckig_error_falls_back_within_limits(monkeypatch):
    gen = RuckigGenerator(AX)
    gen.reset(0.0)

    def broken(inp, out):
        raise gen._error("forced")

    monkeypatch.setattr(gen, "_otg", type("Broken", (), {"update": staticmethod(broken)})())
    sp = gen.step(1.0, None)
    assert sp.status is Status.FALLBACK and abs(sp.a) <= AX.amax


@pytest.mark.parametrize("d,t", [(1.0, 1.0), (1.2, 1.0), (0.4, 0.75), (2.0, 1.5), (1.0, 0.5)])
def test_bound_is_the_cosh_optimum_where_no_limit_binds(d, t):
    j, a_peak, v_peak = cosh_bound(P, d, t)
    assert a_peak <= AX.amax and v_peak <= AX.vmax
    rest = window_bound(AX, P, -d / 2, 0.0, t, end=(d / 2, d / 2, 0.0, 0.0))
    assert rest.loss_kJ == pytest.approx(j, rel=1e-10) and rest.loss_kJ <= j + 1e-9
    ref = reference_optimum(AX, P, -d / 2, 0.0, d / 2, t)  # independent: a fine-grid QP
    assert j == pytest.approx(ref.loss_kJ, rel=5e-4) and j <= ref.loss_kJ
    # move's bound: 1 mm tolerance at the deadline and a window beyond it can only lower it
    b = move_bound(AX, P, -d / 2, 0.0, d / 2, t + 0.5, t)
    assert 0.7 * j <= b <= j  # measured: 0.73 (1 m in 0.5 s) to 0.99
    if (d, t) == (1.0, 0.5):
        assert j == pytest.approx(0.6735, abs=1e-4) and a_peak == pytest.approx(25.6, abs=0.1)


def test_bound_with_active_limits_uses_the_constrained_optimum():
    j, _, v_peak = cosh_bound(P, 1.0, 0.45)
    assert v_peak > AX.vmax  # the cosh profile would break v̂
    b = window_bound(AX, P, 0.0, 0.0, 0.45, end=(1.0, 1.0, 0.0, 0.0)).loss_kJ
    assert b > j
    assert b <= reference_optimum(AX, P, 0.0, 0.0, 1.0, 0.45, dt=1e-3).loss_kJ + 1e-9
    assert not window_bound(AX, P, 0.0, 0.0, 0.40, end=(1.0, 1.0, 0.0, 0.0)).feasible
    assert move_bound(AX, P, 0.0, 0.0, 1.0, 0.8, 0.30) is None  # 0.75 m at most by 0.3 s


GENERATORS = {"PTOS": lambda: PTOS(AX), "PEOS": lambda: PEOS(AX), "TOMPC": lambda: TOMPC(AX),
              "EOMPC": lambda: EOMPC(AX), "RUCKIG": lambda: RuckigGenerator(AX),
              "RUCKIG-JIT": lambda: RuckigGenerator(AX, just_in_time=True)}


@pytest.mark.parametrize("y0,v0,target,deadline", [(0.0, 0.0, 1.0, 0.8), (-0.8, 0.0, 0.6, 1.2),
                                                   (0.5, 1.5, -1.0, 1.0), (0.0, 0.0, 0.3, 0.6)])
def test_bound_is_never_above_any_generators_loss_on_a_move(y0, v0, target, deadline):
    for name, make in GENERATORS.items():
        trace = simulate(make(), target, y0=y0, v0=v0, duration=deadline + 0.5,
                         deadline=deadline)
        m = move_metrics(trace, AX, target, deadline)
        bound = move_bound(AX, P, y0, v0, target, m.window_s, deadline)
        if m.error_at_deadline_m <= 1e-3 and m.arrival_s is not None:  # it made the move
            assert m.loss_kJ >= bound - 1e-9, name


def test_bound_is_never_above_any_generators_loss_on_a_clairvoyant_rally():
    settings = RallySettings(hits=4, seed=2)
    hits = [dataclasses.replace(h, est_y=np.full_like(h.est_y, h.y_true),
                                est_t_hit=np.full_like(h.est_t_hit, h.t_hit))
            for h in make_scenario(settings)]
    bound = bound_run(hits, settings)
    for name in GENERATORS:
        run = run_generator(name, hits, settings)
        for b, r in zip(bound.hits, run.hits):
            assert r.settled
            assert r.loss_kJ >= b.loss_kJ - 1e-9, (name, r.index)


def test_cli_move_reports_the_bound_and_the_gap(capsys):
    assert main(["move", "--generator", "ruckig-jit", "--to", "1.2", "--time", "1.0",
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    optimum = cosh_bound(P, 1.2, 1.0)[0]
    assert 0.8 * optimum <= data["bound_kJ"] <= optimum
    assert data["bound_kJ"] == pytest.approx(
        move_bound(AX, P, 0.0, 0.0, 1.2, data["window_s"], 1.0))
    assert data["gap"] == pytest.approx(data["loss_kJ"] / data["bound_kJ"] - 1)
    assert main(["move", "--generator", "ruckig", "--to", "1", "--jmax", "500", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["limits_ok"] and data["bound_kJ"] is not None


def test_cli_bad_jmax(capsys):
    assert main(["move", "--generator", "ruckig", "--to", "1", "--jmax", "-5"]) == 2
    assert "--jmax" in capsys.readouterr().err
