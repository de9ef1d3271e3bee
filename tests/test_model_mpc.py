"""TOMPC/EOMPC, ModelQP and the reference optimum on non-rigid models, against oracles of
their own.

- ModelQP on the rigid model against the closed-form :class:`CondensedQP` (derived apart);
- an independent fine-grid optimum of the jerk-limited axis (:func:`jerk_grid_optimum`: node
  accelerations as the decision, piecewise-linear acceleration, velocity and position by exact
  polynomial integration, the loss by 3-node Gauss-Legendre, exact for the degree-4
  integrand), solved by DAQP, against ``reference_optimum`` and EOMPC's closed loop;
- the two-mass axis: residual vibration of the load on a two-mass plant, the loss against the
  model's optimum, and the generator's states against ``solve_ivp`` of the continuous model;
- a random contract (Hypothesis) for TOMPC and EOMPC on both models.

Generators on a model take seconds to build (every horizon's QP is condensed at
construction); they are built once per module (:func:`generator`).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import daqp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from eomotion.analysis.optimum import reference_optimum
from eomotion.core.axis import Axis
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel
from eomotion.generators.base import Setpoint, Status
from eomotion.generators.mpc.condensed import CondensedQP, QPStatus
from eomotion.generators.mpc.model_qp import BOX_MARGIN, ModelQP
from eomotion.generators.mpc.two_layer import EOMPC, TOMPC, Blocking
from eomotion.loop.sim import Plant, simulate

TS = 0.01
POWER = PowerModel.table1()
JERK = AxisModel.jerk_limited(30.0, 3.0, 1.9, 2000.0)
TWO_MASS = AxisModel.two_mass(30.0, 3.0, 1.9, 8.0, 0.02, 0.3)
MODELS = {"jerk_limited": JERK, "two_mass": TWO_MASS}


@functools.cache
def generator(kind: str, cls: str) -> EOMPC | TOMPC:
    """One generator per (model, class) for the whole module (reset before every use)."""
    model = MODELS[kind]
    m: Any = model  # the MPCs take an AxisModel (their annotation says Axis only)
    return EOMPC(m) if cls == "EOMPC" else TOMPC(m)


class Recorder:
    """A generator that records every Setpoint of the one it wraps (for ``simulate``)."""

    def __init__(self, gen: EOMPC | TOMPC) -> None:
        self.gen, self.setpoints = gen, []  # type: ignore[var-annotated]
        self.dt, self.axis, self.model = gen.dt, gen.axis, gen.model
        self.setpoint_model = gen.setpoint_model

    def reset(self, y: float, v: float = 0.0) -> None:
        self.gen.reset(y, v)
        self.setpoints = []

    def step(self, target: float, time_to_go: float | None) -> Setpoint:
        sp = self.gen.step(target, time_to_go)
        self.setpoints.append(sp)
        return sp


# -- (a) ModelQP on the rigid model is CondensedQP ----------------------------------------------


@settings(max_examples=60)
@given(seed=st.integers(0, 2**32 - 1), y0=st.floats(-1.8, 1.8), v0=st.floats(-3.0, 3.0),
       target=st.floats(-1.9, 1.9), fast=st.booleans())
def test_model_qp_on_the_rigid_model_is_the_condensed_qp(seed, y0, v0, target, fast):
    rng = np.random.default_rng(seed)
    blocks = rng.integers(1, 10, size=int(rng.integers(2, 25)))
    model = AxisModel.rigid()
    objective = "fast" if fast else POWER
    # ModelQP narrows the state boxes by BOX_MARGIN; the closed form gets the same narrowing
    ax = Axis(30.0, 3.0 - BOX_MARGIN, 1.9 - BOX_MARGIN)
    mq = ModelQP(model, TS, blocks, objective)
    cq = CondensedQP(ax, TS, blocks, objective)
    s_m, u_m = mq.solve_state(model.state(y0, v0), target)
    s_c, u_c = cq.solve(y0, v0, target)
    if s_c is QPStatus.OPTIMAL:
        # the closed form checks the stroke at block ends only, ModelQP at every sample: they
        # agree when the closed form's motion keeps the stroke between block ends too
        phi, gam = model.sample_maps(TS, blocks)
        ys = (phi @ model.state(y0, v0) + gam @ u_c)[:, 0]
        if np.abs(ys).max() > ax.ymax:
            return
    assert s_m is s_c
    if s_m is QPStatus.OPTIMAL:
        # achieved: fast 3e-11·â; energy 6e-9·â (ModelQP's tie-breaker 1e-9·tr(H)/m·I)
        tol = 1e-9 if fast else 1e-7
        np.testing.assert_allclose(u_m, u_c, rtol=0, atol=tol * 30.0)
        np.testing.assert_allclose(mq.states(u_m, model.state(y0, v0))[-1],
                                   [target, 0.0], rtol=0, atol=1e-7)


# regression (found by this test, now fixed): a negative c2 (allowed by PowerModel) makes the
#  jerk-limited energy QP non-convex in DAQP's eyes: RuntimeError 'DAQP setup failed with exit
#  flag -5', though ∫a·v dt = Δ(v²/2) is a constant of a rest-to-rest move (CondensedQP drops it;
#  the rigid EOMPC works)
def test_negative_c2_on_the_jerk_limited_model():
    p = PowerModel(0.12, 0.081, -0.062, 0.005)
    ModelQP(JERK, TS, np.ones(40, dtype=int), p)
    ref = reference_optimum(JERK, p, 0.0, 0.0, 1.0, 0.8)
    assert ref.feasible


# -- (b) the jerk-limited axis against a fine-grid optimum of our own ---------------------------


def jerk_grid_optimum(model: AxisModel, power: PowerModel, y0: float, v0: float,
                      target: float, duration: float, dt: float = 2e-3
                      ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Least loss of a jerk-limited move from ``(y0, v0, a=0)`` to rest at ``target``.

    Decision: the accelerations at the grid nodes ``a_1 … a_{N-1}`` (``a_0 = a_N = 0``),
    linear in between (so the jerk ``(a_{k+1} − a_k)/h`` is held over each step). Velocity and
    position at the nodes by exact integration of the linear acceleration; the loss
    ``∫ c1 v² + c2 a v + c3 a²`` per step by 3-node Gauss-Legendre (v quadratic, a linear: the
    integrand has degree 4, the rule is exact to degree 5). Boxes at every node. Returns the
    loss [kJ] and the node positions, velocities and accelerations.
    """
    n = max(2, math.ceil(duration / dt * (1.0 - 1e-12)))
    h = duration / n
    m = n - 1
    # every quantity as (row, constant): value = row @ w + constant
    ea = np.zeros((n + 1, m))
    ea[1:n] = np.eye(m)
    ev, cv = np.zeros((n + 1, m)), np.zeros(n + 1)
    ey, cy = np.zeros((n + 1, m)), np.zeros(n + 1)
    cv[0], cy[0] = v0, y0
    for k in range(n):
        ev[k + 1] = ev[k] + h * (ea[k] + ea[k + 1]) / 2.0
        cv[k + 1] = cv[k]
        ey[k + 1] = ey[k] + h * ev[k] + h * h * (ea[k] / 3.0 + ea[k + 1] / 6.0)
        cy[k + 1] = cy[k] + h * cv[k]
    nodes, weights = np.polynomial.legendre.leggauss(3)
    hess, lin, const = np.zeros((m, m)), np.zeros(m), 0.0
    for tq, wq in zip((nodes + 1.0) * h / 2.0, weights * h / 2.0):
        ra = ea[:-1] * (1.0 - tq / h) + ea[1:] * (tq / h)  # (n, m): a at the node of each step
        rv = ev[:-1] + ea[:-1] * tq + (ea[1:] - ea[:-1]) * tq * tq / (2.0 * h)
        cvq = cv[:-1]  # a has no constant (a_0 = 0), v's is the start's
        hess += wq * (2.0 * power.c1 * rv.T @ rv + power.c2 * (ra.T @ rv + rv.T @ ra)
                      + 2.0 * power.c3 * ra.T @ ra)
        lin += wq * (2.0 * power.c1 * rv.T @ cvq + power.c2 * ra.T @ cvq)
        const += wq * power.c1 * float(cvq @ cvq)
    hess = 0.5 * (hess + hess.T)
    jmax, amax, vmax, ymax = model.jmax, model.amax, model.vmax, model.ymax
    rows = np.vstack([ea[1:] - ea[:-1], ev[1:n], ey[1:n], ev[n:], ey[n:]])
    hi = np.concatenate([np.full(n, jmax * h), vmax - cv[1:n], ymax - cy[1:n],
                         -cv[n:], target - cy[n:]])
    lo = np.concatenate([np.full(n, -jmax * h), -vmax - cv[1:n], -ymax - cy[1:n],
                         -cv[n:], target - cy[n:]])
    bu = np.concatenate([np.full(m, amax), hi])
    bl = np.concatenate([np.full(m, -amax), lo])
    sense = np.zeros(bu.size, dtype=np.intc)
    sense[-2:] = 5
    w, fval, exitflag, _ = daqp.solve(hess, lin, rows, bu, bl, sense, primal_tol=1e-10,
                                      iter_limit=50000)
    assert exitflag == 1, exitflag
    return float(fval + const), ey @ w + cy, ev @ w + cv, ea @ w


MOVES = [(1.0, 0.8), (1.2, 1.0), (1.0, 0.55)]
"""Rest to rest at ĵ = 2000: the issue's two moves (the jerk limit inactive: peak jerk 1396
and 1146 m/s³) and one where it binds (its optimum holds ĵ)."""


@pytest.fixture(scope="module")
def jerk_optima() -> dict[tuple[float, float], tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
    return {mv: jerk_grid_optimum(JERK, POWER, 0.0, 0.0, *mv) for mv in MOVES}


@pytest.mark.parametrize("move", MOVES)
def test_reference_optimum_on_the_jerk_model_is_our_grid_optimum(move, jerk_optima):
    loss, y, v, a = jerk_optima[move]
    ref = reference_optimum(JERK, POWER, 0.0, 0.0, *move)
    assert ref.feasible
    # achieved: loss 2e-14 relative, trajectory 5e-14 m, 1.1e-13 m/s, 5e-11 m/s² (both are
    # exact active-set solutions of the same convex problem, parametrised differently)
    assert ref.loss_kJ == pytest.approx(loss, rel=1e-12)
    np.testing.assert_allclose(ref.y, y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref.v, v, rtol=0, atol=3e-12)
    np.testing.assert_allclose(ref.a, a, rtol=0, atol=1e-9)
    assert ref.u is not None and np.abs(ref.u).max() <= JERK.jmax * (1 + 1e-9)


def test_our_grid_optimum_partial_motion_matches_the_reference():
    # a start in motion: the c2 term no longer vanishes (−c2 v0²/2)
    loss, y, _, _ = jerk_grid_optimum(JERK, POWER, -0.3, 1.2, 0.9, 0.9)
    ref = reference_optimum(JERK, POWER, -0.3, 1.2, 0.9, 0.9)
    assert ref.loss_kJ == pytest.approx(loss, rel=1e-12)  # achieved 1.2e-14
    np.testing.assert_allclose(ref.y, y, rtol=0, atol=1e-12)  # achieved 2.5e-14 m


@pytest.mark.parametrize("move", MOVES)
def test_eompc_on_the_jerk_model_is_near_the_optimum(move, jerk_optima):
    distance, deadline = move
    rec = Recorder(generator("jerk_limited", "EOMPC"))
    trace = simulate(rec, distance, duration=deadline + 0.3, deadline=deadline)
    optimum = jerk_optima[move][0]
    ratio = trace.loss_kJ / optimum
    # achieved 1.0058 (1 m / 0.8 s), 1.0055 (1.2 m / 1.0 s), 1.00017 (1 m / 0.55 s); the
    # issue asks <= 1.01 (the 10 ms blocks cannot shape the jerk as finely as the 2 ms grid)
    assert 1.0 - 1e-3 <= ratio <= 1.01, ratio
    u = np.array([sp.u for sp in rec.setpoints])
    assert np.abs(u).max() <= JERK.jmax * (1 + 1e-9)
    if move == (1.0, 0.55):
        assert np.abs(u).max() >= JERK.jmax * (1 - 1e-9)  # the limit binds (achieved: = ĵ)
    k = round(deadline / TS)  # the generator's state after its k-th step is at t = deadline
    assert abs(rec.setpoints[k - 1].y - distance) <= 1e-9  # achieved ≤ 2e-16 m
    assert rec.setpoints[k - 1].status is Status.SETTLED
    i = round(deadline / trace.dt)
    # the rigid plant under the loop: achieved ≤ 4.4e-7 m from the deadline on (issue: 0.1 mm)
    assert np.abs(trace.y[i:] - distance).max() <= 1e-5
    # every planned state inside the boxes
    states = np.array([sp.state for sp in rec.setpoints])
    assert np.all(np.abs(states) <= np.array(JERK.state_max) * (1 + 1e-9))


# -- (c) the two-mass axis ----------------------------------------------------------------------


def _held_ivp(model: AxisModel, x0: np.ndarray, u: float, dt: float) -> np.ndarray:
    a, b = model.A, model.B
    sol = solve_ivp(lambda t, x: a @ x + b * u, (0.0, dt), x0, method="DOP853", rtol=1e-12,
                    atol=1e-13)
    return sol.y[:, -1]


@pytest.fixture(scope="module")
def two_mass_run():
    rec = Recorder(generator("two_mass", "EOMPC"))
    trace = simulate(rec, 1.0, duration=0.8 + 0.5, deadline=0.8,
                     plant=Plant(model=TWO_MASS))
    return rec, trace


def test_two_mass_eompc_leaves_no_residual_vibration(two_mass_run):
    _, trace = two_mass_run
    after = trace.t >= 0.8 - 1e-9
    load = trace.y[after]
    # the issue asks <= 0.1 mm; achieved 4e-15 m (the plant is the planning model, so the
    # loop's feedback stays at rounding level)
    assert np.ptp(load) <= 1e-4
    assert np.ptp(load) <= 1e-12
    assert np.abs(load - 1.0).max() <= 1e-12  # achieved 3e-15 m


def test_two_mass_rigid_planned_eompc_does_vibrate():
    # the contrast that shows the check above can fail: EOMPC on the rigid model drives the
    # same plant and leaves ≈ 9.9 mm peak to peak
    rigid: Any = AxisModel.rigid()
    trace = simulate(EOMPC(rigid), 1.0, duration=1.3, deadline=0.8,
                     plant=Plant(model=TWO_MASS))
    assert np.ptp(trace.y[trace.t >= 0.8 - 1e-9]) >= 3e-3


def test_two_mass_eompc_loss_is_near_the_model_optimum(two_mass_run):
    _, trace = two_mass_run
    ref = reference_optimum(TWO_MASS, POWER, 0.0, 0.0, 1.0, 0.8)
    ratio = trace.loss_kJ / ref.loss_kJ
    assert 1.0 - 1e-3 <= ratio <= 1.01, ratio  # achieved 1.00018
    # the optimum's own states are the continuous model's under its held inputs
    assert ref.states is not None and ref.u is not None
    for k in range(0, ref.u.size, 37):  # achieved 3e-15
        np.testing.assert_allclose(_held_ivp(TWO_MASS, ref.states[k], float(ref.u[k]),
                                             float(ref.t[k + 1] - ref.t[k])),
                                   ref.states[k + 1], rtol=0, atol=1e-13)
    np.testing.assert_allclose(ref.states[-1], TWO_MASS.rest_state(1.0), rtol=0, atol=3e-14)


def test_two_mass_plant_energy_and_load_follow_the_continuous_model(two_mass_run):
    # the loop's plant and its exact (Van Loan) energy against solve_ivp of the continuous
    # model with the energy as an extra state, dE/dt = c1 v_m² + c2 u v_m + c3 u², u held
    _, trace = two_mass_run
    a, b, p = TWO_MASS.A, TWO_MASS.B, POWER
    z = np.concatenate([TWO_MASS.state(0.0, 0.0), [0.0]])
    worst = 0.0
    for k in range(len(trace.t) - 1):
        u = float(trace.u[k])

        def rhs(t, z, u=u):
            x = z[:4]
            return np.concatenate([a @ x + b * u,
                                   [p.c1 * x[1] ** 2 + p.c2 * u * x[1] + p.c3 * u * u]])

        z = solve_ivp(rhs, (0.0, trace.dt), z, method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
        worst = max(worst, abs(z[2] - trace.y[k + 1]), abs(z[1] - trace.v[k + 1]))
    assert worst <= 3e-12  # load position and motor velocity: achieved 1e-13
    assert trace.loss_kJ == pytest.approx(z[4], rel=1e-12)  # achieved 3e-14


def test_plant_models():
    with pytest.raises(ValueError, match=r"^model: a plant is driven by force"):
        Plant(model=JERK)
    with pytest.raises(ValueError, match=r"^model: a two_mass plant takes no viscous"):
        Plant(model=TWO_MASS, viscous=1.0)
    with pytest.raises(ValueError, match=r"^model: a two_mass plant takes no viscous"):
        Plant(model=TWO_MASS, mass_ratio=1.2)


def test_two_mass_generator_states_follow_the_continuous_model(two_mass_run):
    rec, _ = two_mass_run
    sps = rec.setpoints
    x = TWO_MASS.state(0.0, 0.0)
    x_long = x.copy()
    worst_step = worst_run = 0.0
    for sp in sps:
        if sp.status is Status.SETTLED and sp.u == 0.0:
            break  # a settling step snaps to rest (within settle_tol)
        nxt = np.array(sp.state)
        worst_step = max(worst_step, float(np.abs(_held_ivp(TWO_MASS, x, sp.u, TS) - nxt).max()))
        x_long = _held_ivp(TWO_MASS, x_long, sp.u, TS)
        worst_run = max(worst_run, float(np.abs(x_long - nxt).max()))
        x = nxt
        assert abs(sp.u) <= TWO_MASS.input_max
    # achieved 7e-12 per step and 1.8e-11 over the 80 moving steps (DOP853 at rtol 1e-12)
    assert worst_step <= 2e-10
    assert worst_run <= 5e-10


# -- (d) the random contract on both models -------------------------------------------------------


def _viable(model: AxisModel, y: float, v: float) -> bool:
    """A conservative set of starts ``reset(y, v)`` from which the axis can stop in its boxes.

    Stopping distance from a glide at ``v`` with no acceleration: the jerk-limited braking
    profile (ramp to −â at ĵ, hold, ramp back) travels ``v²/(2â) + |v|·â/(2ĵ)``; we allow twice
    the jerk term, two samples of reaction ``2·Ts·|v|``, and 5 cm for the two-mass deflection
    (its static value under â is ``â/(m_m ω²)`` = 1.7 cm for 8 Hz, at most twice that
    dynamically).
    """
    amax, jmax, ymax = model.amax, model.jmax, model.ymax
    stop = v * v / (2 * amax) + abs(v) * (amax / jmax + 2 * TS)
    room = ymax - 0.05 + 1e-12  # (1e-12: 1.9 − 0.05 rounds below 1.85)
    return abs(y) <= room and abs(y + math.copysign(stop, v)) <= room


@st.composite
def scenarios(draw):
    model_v = draw(st.floats(-0.95, 0.95))
    v0 = model_v * 3.0
    stop = v0 * v0 / 60.0 + abs(v0) * (30.0 / 2000.0 + 2 * TS)
    lo, hi = -1.85, 1.85  # |y| <= ŷ − 0.05, and so must the stop be
    if v0 > 0:
        hi = hi - stop
    elif v0 < 0:
        lo = lo + stop
    y0 = draw(st.floats(lo, hi)) if lo < hi else 0.0
    # targets anywhere in the stroke, its ends included (once never reached: the regression
    # test_target_at_the_stroke_end_settles)
    segments = draw(st.lists(st.tuples(st.floats(-1.9, 1.9),
                                       st.none() | st.floats(0.05, 1.5),
                                       st.integers(1, 120)), min_size=1, max_size=4))
    return y0, v0, segments


def _run_contract(kind: str, cls: str, y0: float, v0: float, segments) -> None:
    # (a last move of a few mm from rest once never started: the regression
    # test_small_move_from_rest_settles; such moves are drawn here too)
    model = MODELS[kind]
    assert _viable(model, y0, v0)
    gen = generator(kind, cls)
    gen.reset(y0, v0)
    box = np.array(model.state_max) * (1 + 1e-9)
    sp = None
    for i, (target, ttg, hold) in enumerate(segments):
        steps = hold + (300 if i == len(segments) - 1 else 0)  # the last: time to settle
        for k in range(steps):
            left = None if ttg is None else max(ttg - k * TS, 0.0)
            sp = gen.step(target, left)
            x = np.array(sp.state)
            assert x.shape == (model.n,)
            assert np.all(np.isfinite(x)) and math.isfinite(sp.u), sp
            assert math.isfinite(sp.y) and math.isfinite(sp.v) and math.isfinite(sp.a), sp
            assert np.all(np.abs(x) <= box), (i, k, sp)
            assert abs(sp.u) <= model.input_max, sp
            assert sp.y == x[model.position]
    assert sp is not None
    target = segments[-1][0]
    assert sp.status is Status.SETTLED, sp
    assert model.settled(np.array(sp.state), target, gen.settle_tol), sp


CONTRACT = [(k, c) for k in MODELS for c in ("TOMPC", "EOMPC")]


@pytest.mark.parametrize(("kind", "cls"), CONTRACT)
@settings(max_examples=12)
@given(case=scenarios())
def test_random_contract_on_models(kind, cls, case):
    _run_contract(kind, cls, *case)


@pytest.mark.slow
@pytest.mark.parametrize(("kind", "cls"), CONTRACT)
@settings(max_examples=300)
@given(case=scenarios())
def test_random_contract_on_models_long(kind, cls, case):
    _run_contract(kind, cls, *case)


@pytest.mark.parametrize("kind", list(MODELS))
# regression (found by this test, now fixed): a target at the stroke end (|target| = ŷ, accepted
#  by check_command) is never reached on a non-rigid model: ModelQP narrows the boxes of the
#  samples before the end by BOX_MARGIN (ŷ − 1.9e-6) while the terminal equality asks x_K = ŷ·r;
#  the generator hovers at ŷ − 1.9e-6 (two-mass: load 0.16 mm short) with Status.MOVING forever
def test_target_at_the_stroke_end_settles(kind):
    model = MODELS[kind]
    gen = generator(kind, "TOMPC")
    gen.reset(0.0, 0.0)
    for _ in range(300):  # 3 s; a 1.9 m move takes < 1 s
        sp = gen.step(model.ymax, None)
    assert sp.status is Status.SETTLED, sp


@pytest.mark.parametrize("kind", list(MODELS))
# regression (found by this test, now fixed): from a start reset(y, v) accepted by check_state
#  that cannot stop inside the stroke (1.8 m at 3 m/s), the model MPCs glide on at v̂ forever
#  (Status.FALLBACK; y = 10.8 m after 3 s): ModelStep.fallback ends in 'hold' (u = 0) instead of
#  braking; the rigid MPC brakes at â and settles
def test_unstoppable_start_brakes_and_comes_back(kind):
    model = MODELS[kind]
    gen = generator(kind, "TOMPC")
    gen.reset(1.8, 3.0)
    peak = -math.inf
    for _ in range(300):
        sp = gen.step(0.0, None)
        peak = max(peak, sp.y)
    # braking at once overshoots the stroke by < 0.1 m (jerk: v²/2â + v·â/2ĵ = 0.17 m from 1.8)
    assert peak <= model.ymax + 0.15
    assert sp.status is Status.SETTLED, sp


# regression (found by this test, now fixed): issue 11 asks the stroke 'also between samples where
#  the motion reverses'; ModelQP checks it at the samples only (narrowed by 1.9e-6), and a
#  jerk-limited reversal at the stroke goes 4e-5 m past ŷ inside the sample
def test_jerk_reversal_at_the_stroke_stays_inside_between_samples():
    model = JERK
    gen = generator("jerk_limited", "TOMPC")
    # the last start (by 1e-4 m) from 3 m/s that stops inside the stroke between samples too:
    # from 1.7255 braking at once at â overshoots by 4e-5 m inside a sample (first found at
    # 1.725498, which stops inside at the samples only); such a start gives way in position
    # and keeps |a| <= â (test_unstoppable_start_brakes_and_comes_back)
    y0 = 1.7254
    gen.reset(y0, 3.0)
    ad, bd = model.discrete(TS / 100)
    x, peak = model.state(y0, 3.0), -math.inf
    for _ in range(60):
        sp = gen.step(-1.0, None)
        xf = x.copy()
        for _ in range(100):  # the held jerk's motion inside the sample, exactly
            xf = ad @ xf + bd * sp.u
            peak = max(peak, float(xf[0]))
        x = np.array(sp.state)
    assert peak <= model.ymax * (1 + 1e-9), peak - model.ymax


@pytest.mark.parametrize(("kind", "distance"), [("jerk_limited", 1e-3), ("two_mass", 0.00390625)])
# regression (found by this test, now fixed): a small move from rest (1 mm jerk-limited, 3.9 mm
#  two-mass; found by the long contract) never starts: the horizons with fewer blocks than states
#  (K = 2, 3 < n) make DAQP's update fail, ModelQP reports FAILED (not INFEASIBLE), Problem B's
#  search stops there instead of trying longer horizons, and ModelStep.fallback holds u = 0:
#  Status.FALLBACK forever
def test_small_move_from_rest_settles(kind, distance):
    gen = generator(kind, "TOMPC")
    gen.reset(distance, 0.0)
    for _ in range(300):
        sp = gen.step(0.0, None)
    assert sp.status is Status.SETTLED, sp


# regression (found by this test, now fixed): TOMPC on a user's model never moves: min_time_bound
#  is 0 for kind 'matrices', so Problem B starts at the 2-sample horizon, whose QP (fewer blocks
#  than the 3 terminal equalities) comes back FAILED, and the search stops there: Status.FALLBACK,
#  y = 0 forever
def test_tompc_on_a_user_model_moves():
    chain = AxisModel.from_matrices([[0, 1, 0], [0, 0, 1], [0, 0, 0]], [0, 0, 1],
                                    states=("y", "v", "a"), position=0, velocity=1,
                                    acceleration=2, state_max=[1.9, 3.0, 30.0],
                                    input_max=2000.0)  # the jerk-limited axis, as matrices
    m: Any = chain
    gen = TOMPC(m, blocking=Blocking(k_max=60))
    gen.reset(0.0, 0.0)
    for _ in range(150):
        sp = gen.step(1.0, None)
    assert sp.status is Status.SETTLED, sp


# -- found by an attack with random and bad inputs -----------------------------------------------


@pytest.mark.parametrize(("kind", "start"), [("jerk_limited", (-1.9, -2.8)),
                                             ("jerk_limited", (1.8, 2.9)),
                                             ("two_mass", (1.9, 2.4727)),
                                             ("two_mass", (-1.9, -2.5))])
def test_a_start_that_cannot_stop_gives_way_in_position_only_and_settles(kind, start):
    # regression: the jerk-limited MPC once held a = +30 m/s² for good from (-1.9, -2.8) (the
    # widened-stroke search stopped at a solver failure, and the step chose the input that
    # least crossed the stroke, not the plan's); the two-mass load once reached 1.31·v̂
    model = MODELS[kind]
    gen = generator(kind, "TOMPC")
    gen.reset(*start)
    box = np.array(model.state_max)
    positions = model.position_states()
    worst = np.zeros(model.n)
    for _ in range(300):
        sp = gen.step(0.0, None)
        worst = np.maximum(worst, np.abs(np.array(sp.state)) / box)
    assert np.all(worst[~positions] <= 1 + 1e-9), worst  # velocities, acceleration: held
    assert np.all(worst[positions] <= 1.1), worst  # achieved ≤ 1.081 (braking's overshoot)
    assert sp.status is Status.SETTLED


def test_bad_arguments_of_the_model_oracles_and_mpcs_name_themselves():
    from eomotion.analysis.optimum import model_move_bound

    with pytest.raises(TypeError, match="axis"):
        reference_optimum("x", POWER, 0.0, 0.0, 0.5, 1.0)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="model"):
        model_move_bound("x", POWER, 0.0, 0.0, 0.5, 1.0)  # type: ignore[arg-type]
    m: Any = JERK
    with pytest.raises(TypeError, match="blocking"):
        TOMPC(m, blocking="x")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="dt"):
        JERK.step(np.zeros(3), 0.0, -1.0)
    # a duration no motion can make is infeasible, not a solver failure
    assert not reference_optimum(JERK, POWER, 0.0, 0.0, 0.5, 1e-4).feasible
