"""What ``eomotion move`` reports: the optimum of the move asked for beside the relaxed bound,
a deadline that cannot be met, and no figure of a deadline that was not given.

Oracles: the cosh optimum of NOTES.md where no limit binds, an independent fine-grid QP (held
accelerations, solved by qpOASES) where limits bind, and the bang-coast-bang time.
"""

import json
import math

import numpy as np
import pytest

from eomotion import AxisModel, GeneratorSpec, PowerModel, run_move
from eomotion.analysis.optimum import reference_optimum
from eomotion.cli.app import main

P = PowerModel.table1()
AMAX, VMAX, YMAX = 30.0, 3.0, 1.9


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def strict(text):
    """The JSON object, refusing NaN and Infinity."""
    def refuse(name):
        raise AssertionError(f"{name} in the JSON")

    return json.loads(text, parse_constant=refuse)


def cosh_optimum(d, t):
    """NOTES.md: J* = c1 D² / (T − (2/ω) tanh(ωT/2)), with its peaks."""
    w = math.sqrt(P.c1 / P.c3)
    k = d / (t - 2.0 / w * math.tanh(w * t / 2.0))
    return P.c1 * d * d / (t - 2.0 / w * math.tanh(w * t / 2.0)), \
        k * w * math.tanh(w * t / 2.0), k * (1.0 - 1.0 / math.cosh(w * t / 2.0))


def qp_oracle(y0, v0, target, t, n):
    """Least loss over ``n`` held accelerations of ``t/n`` [s] within â, v̂, ŷ, at rest at
    ``target`` at ``t``: the acceleration as the decision (reference.py takes the velocities),
    qpOASES (reference.py uses DAQP). Returns the loss [kJ] and the accelerations."""
    casadi = pytest.importorskip("casadi")
    dt = t / n
    vel = np.vstack([np.zeros(n), np.tril(np.ones((n, n))) * dt])  # v_0 … v_n = v0 + vel a
    pos = np.vstack([np.zeros(n), np.cumsum((vel[:-1] + vel[1:]) * dt / 2, axis=0)])
    free = y0 + v0 * dt * np.arange(n + 1)
    w = np.zeros((n + 1, n + 1))
    k = np.arange(n)
    w[k, k] += 1.0
    w[k + 1, k + 1] += 1.0
    w[k, k + 1] += 0.5
    w[k + 1, k] += 0.5
    w *= P.c1 * dt / 3.0  # ∫ c1 v² of a linear velocity, step by step
    h = 2.0 * (vel.T @ w @ vel + P.c3 * dt * np.eye(n))
    g = 2.0 * vel.T @ w @ np.full(n + 1, v0)
    const = v0 * v0 * w.sum() - P.c2 * v0 * v0 / 2.0  # ∫ c2 a v = c2 (0 − v0²)/2
    rows = np.vstack([vel[1:], pos[1:]])
    lo = np.concatenate([np.full(n - 1, -VMAX) - v0, [-v0], -YMAX - free[1:n],
                         [target - free[n]]])
    hi = np.concatenate([np.full(n - 1, VMAX) - v0, [-v0], YMAX - free[1:n],
                         [target - free[n]]])
    solver = casadi.conic("S", "qpoases", {"h": casadi.Sparsity.dense(n, n),
                                           "a": casadi.Sparsity.dense(*rows.shape)},
                          {"printLevel": "none", "error_on_fail": False})
    sol = solver(h=h, g=g, a=rows, lbx=-AMAX, ubx=AMAX, lba=lo, uba=hi)
    assert solver.stats()["success"]
    a = np.asarray(sol["x"]).ravel()
    return 0.5 * a @ h @ a + g @ a + const, a


@pytest.mark.parametrize("d,t", [(0.3, 0.8), (1.0, 0.8)])
def test_optimum_is_the_cosh_optimum_where_no_limit_binds(capsys, d, t):
    optimum, a_peak, v_peak = cosh_optimum(d, t)
    assert a_peak < AMAX and v_peak < VMAX  # the oracle holds: no limit binds
    code, out, _ = run(capsys, "move", "--generator", "eompc", "--to", str(d), "--time", str(t),
                       "--json")
    data = strict(out)
    assert code == 0
    assert data["optimum_kJ"] == pytest.approx(optimum, rel=1e-3)  # achieved 2e-6
    assert data["gap_to_optimum"] == pytest.approx(data["loss_kJ"] / data["optimum_kJ"] - 1)
    assert abs(data["gap_to_optimum"]) < 2e-3  # EOMPC: +0.01 % at D = 1 m
    # the relaxed bound is another figure, below the optimum (0.2248 against 0.2373 kJ)
    assert data["bound_kJ"] < data["optimum_kJ"] and data["gap"] > data["gap_to_optimum"]


@pytest.mark.parametrize("y0,v0,target,t", [(0.0, 0.0, 1.0, 0.45), (0.5, -2.5, 1.2, 0.6)])
def test_optimum_is_an_independent_fine_grid_qp_where_limits_bind(capsys, y0, v0, target, t):
    oracle, a = qp_oracle(y0, v0, target, t, round(t / 2e-3))
    assert np.max(np.abs(a)) >= AMAX * (1 - 1e-6)  # the acceleration limit binds
    capsys.readouterr()  # qpOASES' banner
    code, out, _ = run(capsys, "move", "--generator", "tompc", "--from", str(y0), "--v0",
                       str(v0), "--to", str(target), "--time", str(t), "--json")
    data = strict(out)
    assert code == 0 and data["optimum_kJ"] == pytest.approx(oracle, rel=1e-3)
    assert data["gap_to_optimum"] >= -1e-3  # no generator beats the optimum


def test_text_names_the_optimum_and_the_relaxed_bound(capsys):
    code, out, _ = run(capsys, "move", "--generator", "eompc", "--to", "1", "--time", "0.8")
    assert code == 0
    assert "optimum              0.2373 kJ (loss is +0.01 % above)" in out
    assert "relaxed lower bound  0.2248 kJ" in out and "least possible" not in out


def test_no_optimum_and_no_error_at_a_deadline_without_one(capsys):
    code, out, err = run(capsys, "move", "--generator", "eompc", "--to", "1", "--json")
    data = strict(out)
    assert code == 0 and err == ""
    assert data["optimum_kJ"] is None and data["gap_to_optimum"] is None
    assert data["deadline_met"] is None and data["error_at_deadline_m"] is None
    assert data["final_error_m"] <= 1e-3
    code, out, _ = run(capsys, "move", "--generator", "eompc", "--to", "1")
    assert "error at deadline" not in out and "none without a deadline" in out


def test_an_impossible_deadline_is_said_and_vibration_is_from_arrival(capsys):
    code, out, err = run(capsys, "move", "--generator", "eompc", "--to", "1", "--time", "0.1",
                         "--json")
    data = strict(out)
    t_a = VMAX / AMAX  # bang-coast-bang: 2 t_a + (D − â t_a²)/v̂
    earliest = 2 * t_a + (1.0 - AMAX * t_a * t_a) / VMAX
    assert code == 0 and len(err.splitlines()) == 1 and "cannot be met" in err
    assert f"{earliest:.4g} s" in err
    assert data["deadline_met"] is False
    assert data["earliest_arrival_s"] == pytest.approx(earliest, rel=1e-12)
    assert data["optimum_kJ"] is None and data["gap_to_optimum"] is None
    # measured from the arrival: the last millimetre of the approach, not 850 mm of travel
    assert data["residual_vibration_m"] <= 2e-3
    assert data["error_at_deadline_m"] == pytest.approx(0.85, abs=0.01)
    code, out, _ = run(capsys, "move", "--generator", "eompc", "--to", "1", "--time", "0.1")
    assert "0.100 s — cannot be met" in out


def test_a_met_deadline_is_met(capsys):
    code, out, err = run(capsys, "move", "--generator", "ptos", "--to", "1", "--time", "0.8",
                         "--json")
    data = strict(out)
    assert code == 0 and err == "" and data["deadline_met"] is True
    assert data["earliest_arrival_s"] <= data["arrival_s"] <= 0.8


def test_jerk_limited_earliest_arrival_is_the_edge_of_the_feasible_grid():
    model = AxisModel.jerk_limited(AMAX, VMAX, YMAX, 2000.0)
    rep, _ = run_move(GeneratorSpec("tompc", model), 1.0, deadline=0.2)
    t = rep.earliest_arrival_s
    assert rep.deadline_met is False and rep.warnings and "cannot be met" in rep.warnings[0]
    assert t > model.axis().min_time(0.0, 0.0, 1.0)  # a jerk limit only slows
    assert not reference_optimum(model, P, 0.0, 0.0, 1.0, t * 0.99, dt=1e-3).feasible
    assert reference_optimum(model, P, 0.0, 0.0, 1.0, t * 1.02, dt=1e-3).feasible


def test_two_mass_earliest_arrival_from_the_fine_grid():
    model = AxisModel.two_mass(AMAX, VMAX, YMAX, 8.0, 0.02, 0.3)
    rep, _ = run_move(GeneratorSpec("tompc", model), 0.5, y0=-0.5, deadline=0.1,
                      with_bound=False)
    t = rep.earliest_arrival_s
    assert rep.deadline_met is False and rep.warnings and rep.optimum_kJ is None
    assert t >= model.min_time_bound(model.state(-0.5, 0.0), 0.5)
    step = max(2e-3, t / 400)
    assert reference_optimum(model, P, -0.5, 0.0, 0.5, t, dt=step).feasible
    assert not reference_optimum(model, P, -0.5, 0.0, 0.5, t - 2e-3, dt=step).feasible


def test_no_gap_to_an_optimum_the_plant_does_not_meter(capsys, tmp_path):
    belt = tmp_path / "belt.json"
    belt.write_text(json.dumps({"kind": "two_mass", "amax": AMAX, "vmax": VMAX, "ymax": YMAX,
                                "frequency_hz": 8, "damping": 0.02, "load_share": 0.3}))
    code, out, _ = run(capsys, "move", "--generator", "ptos", "--from", "-0.5", "--to", "0.5",
                       "--time", "0.8", "--plant", str(belt), "--json")
    data = strict(out)
    assert code == 0 and data["optimum_kJ"] == pytest.approx(cosh_optimum(1.0, 0.8)[0],
                                                              rel=1e-3)
    assert data["gap_to_optimum"] is None  # planned rigid, metered on the belt
