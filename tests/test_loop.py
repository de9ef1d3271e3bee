"""The one loop on every model, and metering: against step-by-step references of their own
(scipy's ``expm`` for the dynamics, Simpson's rule and a fine ZOH sub-sampling for the
energies), not against the loop's own numbers."""

import numpy as np
import pytest
from scipy.linalg import expm

from eomotion import Axis, Loop, Plant, PowerModel, simulate
from eomotion.badminton.rally import RunSettings
from eomotion.core.drift import Drift
from eomotion.core.models import AxisModel
from eomotion.generators import PTOS, Setpoint, Status
from eomotion.loop.plant import plant_step
from eomotion.metering import EnergyMeter, Running, held_energy, log_energy, model_energy

P = PowerModel.table1()
TWO_MASS = AxisModel.two_mass(30.0, 3.0, 1.9, 8.0, 0.02, 0.3)
JERK = AxisModel.jerk_limited(30.0, 3.0, 1.9, 2000.0)


def _zoh(model: AxisModel, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``Ad, Bd`` by one ``expm`` of the augmented ``[[A, B], [0, 0]]`` (not cont2discrete)."""
    n = model.n
    f = np.zeros((n + 1, n + 1))
    f[:n, :n], f[:n, n] = model.A, model.B
    e = expm(f * dt)
    return e[:n, :n], e[:n, n]


class JerkScript:
    """A generator on the jerk-limited model that plays given jerks at its own period."""

    def __init__(self, jerks: list[float], dt: float = 0.01) -> None:
        self.jerks, self.dt, self.axis, self.setpoint_model = jerks, dt, Axis(), JERK
        self._ad, self._bd = _zoh(JERK, dt)

    def reset(self, y: float, v: float = 0.0) -> None:
        self.x, self.k = JERK.state(y, v), 0

    def step(self, target: float, time_to_go: float | None) -> Setpoint:
        j = self.jerks[self.k] if self.k < len(self.jerks) else 0.0
        self.k += 1
        self.x = self._ad @ self.x + self._bd * j
        return Setpoint(float(self.x[0]), float(self.x[1]), float(self.x[2]), Status.MOVING,
                        tuple(float(s) for s in self.x), j)


def _reference_loop(sps: list[Setpoint], ref: AxisModel, plant: AxisModel, n_sub: int,
                    steps: int, loop: Loop, y0: float, v0: float) -> dict[str, np.ndarray]:
    """The loop written out step by step with ``expm`` (the setpoints are the generator's)."""
    dt = loop.dt
    kp, kd, ki = loop.gains()
    ad_r, bd_r = _zoh(ref, dt)
    ad_p, bd_p = _zoh(plant, dt)
    xp, xr = plant.state(y0, v0), ref.state(y0, v0)
    err_prev, integ = y0 - xp[plant.motor_position], 0.0
    out: dict[str, list] = {k: [] for k in ("y", "v", "u", "y_ref", "x")}
    for k in range(steps):
        sp = sps[k // n_sub]
        if k % n_sub == 0 and k:
            prev = sps[k // n_sub - 1]
            xr = np.array(prev.state) if not ref.is_rigid else np.array([prev.y, prev.v])
        held = sp.a if ref.is_rigid else sp.u
        x_next = ad_r @ xr + bd_r * held
        ff = held if ref.acceleration is None else (x_next[ref.velocity] - xr[ref.velocity]) / dt
        err = xr[ref.motor_position] - xp[plant.motor_position]
        u = ff + kp * err + kd * (err - err_prev) / dt + ki * integ
        err_prev, integ = err, integ + err * dt
        out["y"].append(xp[plant.position])
        out["v"].append(xp[plant.velocity])
        out["y_ref"].append(xr[ref.position])
        out["u"].append(u)
        out["x"].append(xp)
        xp, xr = ad_p @ xp + bd_p * u, x_next
    out["y"].append(xp[plant.position])
    out["v"].append(xp[plant.velocity])
    return {k: np.array(v) for k, v in out.items()}


class Recorder:
    """Records the setpoints of the generator it wraps."""

    def __init__(self, gen) -> None:
        self.gen, self.sps = gen, []
        self.dt, self.axis = gen.dt, gen.axis
        self.setpoint_model = getattr(gen, "setpoint_model", None)

    def reset(self, y: float, v: float = 0.0) -> None:
        self.gen.reset(y, v)

    def step(self, target: float, time_to_go: float | None) -> Setpoint:
        sp = self.gen.step(target, time_to_go)
        self.sps.append(sp)
        return sp


@pytest.mark.parametrize("case", ["rigid_setpoint_two_mass_plant", "jerk_setpoint_rigid_plant"])
def test_the_loop_on_models_is_the_expm_step_by_step_loop(case):
    if case == "rigid_setpoint_two_mass_plant":
        gen, ref, pm = Recorder(PTOS(Axis())), AxisModel.rigid(), TWO_MASS
        kw = {"plant": Plant(model=TWO_MASS)}
    else:
        rng = np.random.default_rng(4)
        gen, ref, pm = Recorder(JerkScript(list(rng.uniform(-500, 500, 40)))), JERK, \
            AxisModel.rigid()
        kw = {}
    loop = Loop()
    trace = simulate(gen, 0.8, duration=0.4, y0=-0.2, v0=0.5, loop=loop, **kw)
    steps = trace.t.size - 1
    want = _reference_loop(gen.sps, ref, pm, round(gen.dt / loop.dt), steps, loop, -0.2, 0.5)
    for name in ("y", "v"):
        np.testing.assert_allclose(getattr(trace, name), want[name], rtol=0, atol=1e-11)
    np.testing.assert_allclose(trace.y_ref[:-1], want["y_ref"], rtol=0, atol=1e-11)
    np.testing.assert_allclose(trace.u[:-1], want["u"], rtol=1e-9, atol=1e-8)
    if not pm.is_rigid:  # the exact energy of the held steps, from the expm loop's states
        fine = _fine_energy(pm, P, want["x"], want["u"], trace.dt)
        assert trace.energy_kJ == pytest.approx(fine, rel=1e-11)


def _fine_energy(model: AxisModel, power: PowerModel, xs: np.ndarray, us: np.ndarray,
                 dt: float, sub: int = 100) -> float:
    """Held steps of a force-driven model, each sub-sampled 100 times by its ZOH, integrated by
    the composite Simpson rule (error O(h⁴), h = dt/100)."""
    ad, bd = _zoh(model, dt / sub)
    total = 0.0
    for x, u in zip(xs, us):
        vs = [x[model.velocity]]
        for _ in range(sub):
            x = ad @ x + bd * u
            vs.append(x[model.velocity])
        v = np.array(vs)
        p = power.c0 + power.c1 * v * v + power.c2 * u * v + power.c3 * u * u
        w = np.ones(sub + 1)
        w[1:-1:2], w[2:-1:2] = 4.0, 2.0
        total += float(w @ p) * dt / sub / 3.0
    return total


def _simpson_step(power: PowerModel, v0: float, a: float, f: float, dt: float) -> float:
    """∫ P over a held step by Simpson's rule: exact, P being quadratic in time."""
    def p(v: float) -> float:
        return power.c0 + power.c1 * v * v + power.c2 * f * v + power.c3 * f * f
    return dt / 6.0 * (p(v0) + 4.0 * p(v0 + 0.5 * a * dt) + p(v0 + a * dt))


def test_held_energy_is_simpson_s_integral_of_each_step():
    trace = simulate(PTOS(Axis()), 1.0, duration=0.7, plant=Plant(viscous=2.0, coulomb=0.7,
                                                                 mass_ratio=1.3))
    cum = held_energy(P, trace.v, trace.a, trace.u, trace.dt)
    want = np.cumsum([_simpson_step(P, v, a, f, trace.dt)
                      for v, a, f in zip(trace.v[:-1], trace.a[:-1], trace.u[:-1])])
    np.testing.assert_allclose(cum[1:], want, rtol=1e-12)
    assert cum[0] == 0.0
    np.testing.assert_array_equal(trace.energy, cum)  # the loop meters through it


def test_model_energy_is_the_fine_sub_sampled_integral():
    rng = np.random.default_rng(7)
    xs = rng.normal(0.0, [0.3, 1.0, 0.3, 1.0], size=(20, 4))
    us = rng.uniform(-30.0, 30.0, 20)
    cum = model_energy(TWO_MASS, P, xs, us, 1e-3)
    assert cum[-1] == pytest.approx(_fine_energy(TWO_MASS, P, xs, us, 1e-3), rel=1e-11)


def test_drift_metering_is_each_step_under_the_model_at_its_start():
    trace = simulate(PTOS(Axis()), 1.0, duration=0.6, plant=Plant(coulomb=0.5))
    drift = Drift((("c0", 0.4), ("c1", 0.8), ("c3", -0.3)), 20.0)
    t0 = 7.5
    got = EnergyMeter(P, drift).window(trace, t0)
    want = np.cumsum([_simpson_step(drift.model(P, t0 + t), v, a, f, trace.dt)
                      for t, v, a, f in zip(trace.t[:-1], trace.v[:-1], trace.a[:-1],
                                            trace.u[:-1])])
    np.testing.assert_allclose(got.cumulative[1:], want, rtol=1e-12)
    assert got.energy_kJ == got.cumulative[-1]
    assert got.loss_kJ == pytest.approx(
        got.energy_kJ - drift.standby(P, t0, t0 + float(trace.t[-1])), rel=1e-15)
    # without a drift the meter is the loop's own
    fixed = EnergyMeter(P).window(trace, t0)
    np.testing.assert_array_equal(fixed.cumulative, trace.energy)
    assert fixed.loss_kJ == trace.loss_kJ
    assert EnergyMeter(P).standby(2.0, 5.0) == P.c0 * 3.0
    assert EnergyMeter(P, drift).standby(2.0, 5.0) == drift.standby(P, 2.0, 5.0)


def test_a_fixed_meter_refuses_a_trace_of_another_power_model():
    trace = simulate(PTOS(Axis()), 0.3, duration=0.3, power=PowerModel(0.1, 0.08, 0.06, 0.005))
    with pytest.raises(ValueError, match="trace"):
        EnergyMeter(P).window(trace, 0.0)
    with pytest.raises(TypeError, match="drift"):
        EnergyMeter(P, "c3=+50%")  # type: ignore[arg-type]


def test_log_energy_and_running_loss():
    t = np.linspace(0.0, 2.0, 2001)
    p = 1.0 + t * t  # ∫ = 2 + 8/3; the trapezoid's error is dt²·(b − a)·p''/12
    e = log_energy(p, 1e-3)
    assert e[-1] == pytest.approx(2.0 + 8.0 / 3.0 + 1e-6 * 2.0 * 2.0 / 12.0, rel=1e-12)
    np.testing.assert_allclose(log_energy(p, np.diff(t)), e, rtol=1e-12)
    run = Running(P, (3,))
    v, a = np.array([0.0, 1.0, -2.0]), np.array([3.0, -1.0, 0.5])
    run.add(v, a, 0.01)
    got = run.add(v + a * 0.01, a, 0.01)
    want = [_simpson_step(P, vi, ai, ai, 0.01) + _simpson_step(P, vi + ai * 0.01, ai, ai, 0.01)
            - 2 * P.c0 * 0.01 for vi, ai in zip(v, a)]
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_the_observer_sees_every_sample_on_a_model_plant_too():
    """Regression: the loop handed samples to an observer on the rigid axis only (a model plant
    raised ValueError)."""
    seen_v, seen_u = [], []

    class Observer:
        def observe(self, v, u):
            seen_v.append(np.array(v))
            seen_u.append(np.array(u))

    trace = simulate(PTOS(Axis()), 0.5, duration=0.3, plant=Plant(model=TWO_MASS),
                     observer=Observer())
    np.testing.assert_array_equal(np.concatenate(seen_v), trace.v[:-1])
    np.testing.assert_array_equal(np.concatenate(seen_u), trace.u[:-1])


def test_the_rigid_plant_in_closed_form_and_by_its_zoh_agree_to_rounding():
    # behind a model generator the ideal rigid plant steps by Ad, Bd; else in closed form
    rigid = AxisModel.rigid()
    us = np.random.default_rng(1).uniform(-30.0, 30.0, 500)
    runs = []
    for closed in (True, False):
        ps = plant_step(Plant(), rigid, 1e-3, 0.1, -0.4, None, closed_form=closed)
        read = [ps.step(float(u)) for u in us]
        acc = us if ps.a is None else ps.a  # the ideal axis in closed form: a = u
        runs.append(np.column_stack([acc, ps.y[1:], ps.v[1:], read]))
    np.testing.assert_allclose(runs[0], runs[1], rtol=1e-9, atol=1e-12)
    y, v, exact = 0.1, -0.4, []  # the double integrator under held inputs
    for u in us.tolist():
        y, v = y + v * 1e-3 + u * 1e-6 / 2, v + u * 1e-3
        exact.append((u, y, v, y))
    for run in runs:
        np.testing.assert_allclose(run, exact, rtol=1e-9, atol=1e-12)


def test_run_settings_name_their_bad_fields():
    with pytest.raises(TypeError, match="power"):
        RunSettings(power="table1")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="plant"):
        RunSettings(plant=1.2)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="noise_seed"):
        RunSettings(noise_seed=-1)
    assert RunSettings().meter == EnergyMeter(P)
    assert RunSettings().rng(3) is None
    a = RunSettings(plant=Plant(noise=1e-6), noise_seed=5).rng(3).normal()
    assert a == np.random.default_rng([5, 3]).normal()
