"""Online estimation, the drifting plant, adaptive EOMPC: against truths known in closed form.

The estimator is fed by the synthetic meter (physical: force, copper, viscous, Coulomb, its
noise, lag and quantisation), never by the model it estimates; the truth is the meter's own
drifting coefficients (or its winding temperature), known exactly.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from eomotion import Axis, PowerModel, simulate
from eomotion.analysis.optimum import reference_optimum
from eomotion.core.drift import Drift
from eomotion.generators import EOMPC
from eomotion.generators.mpc.condensed import CondensedQP, QPStatus
from eomotion.metering import EnergyMeter
from eomotion.power.adaptive import MeteredEstimate, TrueModel
from eomotion.power.identify import OnlineEstimator, OnlineSettings
from eomotion.power.meter import LiveMeter, Meter
from eomotion.power.synthetic import make_log

P = PowerModel.table1()


@pytest.fixture(scope="module")
def moves():
    """200 s of the closed loop's random moves (true v and drive a, 1 kHz)."""
    log = make_log(200.0, seed=4)
    return log.v, log.a


def feed(source, v, a, block=10):
    for k in range(0, v.size, block):
        source.observe(v[k:k + block], a[k:k + block])


# -- drift ---------------------------------------------------------------------------------

def test_drift_parse_and_factors():
    d = Drift.parse("c3=+50%, c1=+20%,c0=-0.1", 600.0)
    assert dict(d.changes) == {"c3": 0.5, "c1": 0.2, "c0": -0.1}
    assert d.factor("c3", 300.0) == pytest.approx(1.25)
    assert d.factor("c3", 900.0) == pytest.approx(1.5)  # held after the drift's end
    assert d.factor("c2", 300.0) == 1.0
    m = d.model(P, 600.0)
    assert (m.c0, m.c1, m.c2, m.c3) == pytest.approx((0.108, 0.0972, 0.062, 0.0075))
    low = d.lowest(P, 100.0, 200.0)
    assert low.c0 == pytest.approx(P.c0 * (1 - 0.1 / 3)) and low.c3 == pytest.approx(
        P.c3 * (1 + 0.5 / 6))


@pytest.mark.parametrize("spec,match", [("c2=+5%", "c2"), ("c3=+50", "c3"), ("c3", "like"),
                                        ("c3=+5%,c3=+1%", "twice"), ("", "like"),
                                        ("c9=1%", "like"), ("c1=-95%", "c1")])
def test_bad_drift_specs_name_the_problem(spec, match):
    with pytest.raises(ValueError, match=match):
        Drift.parse(spec, 600.0)


@given(st.floats(-0.9, 5.0), st.floats(1.0, 1000.0), st.floats(0.0, 2000.0),
       st.floats(0.0, 2000.0))
def test_standby_integral_is_exact(rel, duration, a, b):
    t0, t1 = min(a, b), max(a, b)
    d = Drift((("c0", rel),), duration)

    def ramp(t: float) -> float:  # ∫_0^t clip(s/D, 0, 1) ds, in closed form
        return t * t / (2 * duration) if t <= duration else duration / 2 + (t - duration)

    # the analytic integral (a trapezoid rule across the ramp's kink was the inexact side)
    exact = P.c0 * ((t1 - t0) + rel * (ramp(t1) - ramp(t0)))
    assert d.standby(P, t0, t1) == pytest.approx(exact, rel=1e-12, abs=1e-12)


def test_drift_metering_without_change_is_the_loop_s_and_with_c0_drift_adds_its_integral():
    trace = simulate(EOMPC(), 1.0, duration=1.2, deadline=0.8)
    none = EnergyMeter(P, Drift((), 10.0)).window(trace, 3.0).cumulative
    np.testing.assert_allclose(none, trace.energy, rtol=1e-12, atol=1e-15)
    up = EnergyMeter(P, Drift((("c0", 1.0),), 10.0)).window(trace, 3.0).cumulative
    # c0·∫(t/10) dt over [3, 4.2] = c0·(4.2² − 3²)/20, up to the left-point rule of steps
    extra = P.c0 * (4.2**2 - 3.0**2) / 20.0
    assert up[-1] - none[-1] == pytest.approx(extra, rel=1e-3)


# -- the estimator -------------------------------------------------------------------------

def test_estimate_follows_a_known_drift_and_rests_do_not_move_it(moves):
    """Drift of the meter's copper and viscous losses, +50 % and +20 % over 200 s, read through
    a 5 ms lag, 1 W steps and 5 W noise, with 1 N Coulomb friction (not in the model)."""
    v, a = moves
    drift = Drift.parse("c3=+50%,c1=+20%", 200.0)
    src = MeteredEstimate(P, meter=Meter(lag=0.005, power_resolution=1.0), drift=drift, rng=3,
                          record_every=1.0)
    feed(src, v, a)
    hist = np.array(src.history)
    true = [src.meter.true_model(t) for t in hist[:, 0]]
    e1 = np.abs(hist[:, 2] / [m.c1 for m in true] - 1)
    e3 = np.abs(hist[:, 4] / [m.c3 for m in true] - 1)
    late = hist[:, 0] >= 40.0
    assert e1[late].max() < 0.03 and e3[late].max() < 0.03
    # the fixed model is 20 % and 50 % off by the end: the test can fail
    assert true[-1].c3 / P.c3 - 1 > 0.45
    before = src.model()
    src.rest(60.0)  # a minute at rest: only c0 is excited
    after = src.model()
    assert after.c1 == pytest.approx(before.c1, rel=0.01)
    assert after.c3 == pytest.approx(before.c3, rel=0.01)
    assert after.c0 == pytest.approx(src.meter.true_model().c0, rel=0.01)


def test_estimate_tracks_a_warming_winding_the_model_cannot_express():
    """A meter with a thermal model (the copper resistance follows the winding temperature)
    and 5 N Coulomb friction: c3 drifts with the temperature (+26 % over the log); the truth
    at every sample is k_cu·(1 + α ΔT(t))·m² from the meter's own temperature. (Measured:
    within 1.1 %; with 20 N of friction c3 stays within 3.7 % and c1 takes the Coulomb power,
    +8 %, as the batch fit's does.)"""
    meter = Meter(coulomb=5.0, thermal_resistance=0.2, thermal_time_constant=60.0)
    log = make_log(150.0, seed=7, meter=meter)
    est = OnlineEstimator(P)
    errs = []
    for k in range(0, log.v.size, 10):
        est.update(log.v[k:k + 10], log.a[k:k + 10], log.P[k:k + 10])
        if k % 1000 == 0 and k >= 60_000:
            true_c3 = meter.generating_model(float(log.temperature_rise[k])).c3
            errs.append(est.model().c3 / true_c3 - 1)
    rise = float(log.temperature_rise[-1])
    assert meter.copper_tempco * rise > 0.2  # the winding really warmed (c3 +20 % or more)
    assert max(abs(e) for e in errs) < 0.03


def test_lag_the_estimator_does_not_know_costs_accuracy(moves):
    """The same drift read through a 20 ms lag: with the lag known the estimate is good; told
    no lag, it is worse (the test of the lag model can fail)."""
    v, a = moves[0][:60_000], moves[1][:60_000]
    errs = {}
    for known in (True, False):
        meter = Meter(lag=0.02)
        src = MeteredEstimate(P, meter=meter, rng=1, record_every=0.0,
                              settings=OnlineSettings(lag=0.02 if known else 0.0))
        feed(src, v, a)
        errs[known] = abs(src.model().c3 / src.meter.true_model().c3 - 1)
    assert errs[True] < 0.02 and errs[False] > 2 * errs[True]


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(-30, 30), st.floats(-1.0, 5.0)),
                min_size=1, max_size=40), st.integers(1, 7))
def test_estimate_stays_physical_whatever_the_readings(samples, block):
    est = OnlineEstimator()
    v, a, p = (np.array(c) for c in zip(*samples))
    for k in range(0, v.size, block):
        est.update(v[k:k + block], a[k:k + block], p[k:k + block])
        m = est.model()
        assert m.c0 >= 0 and m.c1 >= 0 and m.c3 >= 0
        assert all(math.isfinite(x) for x in est.std().values())
        sd, own = est.std(), est.filter_std()
        assert max(own[c] / getattr(P, c) for c in ("c1", "c3")) <= 0.3 + 1e-9  # the cap
        assert all(sd[c] >= own[c] for c in sd)


@pytest.mark.parametrize("call,match", [
    (lambda e: e.update(np.zeros(3), np.zeros(2), np.zeros(3)), "shape"),
    (lambda e: e.update(np.zeros(2), np.zeros(2), np.array([0.1, np.nan])), "finite"),
    (lambda e: OnlineSettings(noise=0.0), "noise"),
    (lambda e: OnlineSettings(lag=-1.0), "lag"),
    (lambda e: OnlineSettings(max_drift_rate=-0.01), "max_drift_rate"),
    (lambda e: OnlineSettings(max_coulomb=math.nan), "max_coulomb"),
    (lambda e: OnlineEstimator(dt=0.0), "dt")])
def test_bad_input_is_refused(call, match):
    with pytest.raises(ValueError, match=match):
        call(OnlineEstimator())


def _exact_power(v, a, t, rates=None, coulomb=0.0):
    """Eq. 4 of Table 1 drifting linearly at ``rates`` (relative per second) from t = 0, plus
    the power of a Coulomb force [N] as the synthetic meter has it (F_c·|v| and copper's
    cross term): noise-free, no lag."""
    f = {c: 1.0 + (rates or {}).get(c, 0.0) * t for c in ("c0", "c1", "c3")}
    cross = 2.0 * P.c3 / P.c2 * a * np.sign(v)
    return (P.c0 * f["c0"] + P.c1 * f["c1"] * v**2 + P.c2 * a * v + P.c3 * f["c3"] * a**2
            + coulomb * (np.abs(v) + cross) / 1e3)


def test_bias_is_the_error_a_drift_or_friction_leaves(moves):
    """Oracle: a noise-free meter whose only departure from the model is a known linear drift
    (or a known Coulomb force). The estimator starts at the truth, so its error is exactly
    the sensitivity times the drift rates (or the force), and the reported bias bounds it."""
    v, a = moves[0][:20_000], moves[1][:20_000]
    t = (np.arange(v.size) + 1) * 1e-3  # sample k at the end of its millisecond
    rates = {"c0": 0.003, "c1": -0.004, "c3": 0.005}
    for kind in ("drift", "coulomb"):
        est = OnlineEstimator(P, OnlineSettings(max_drift_rate=0.005, max_coulomb=2.0))
        if kind == "drift":
            p = _exact_power(v, a, t, rates)
        else:
            p = _exact_power(v, a, t, coulomb=2.0)
        for k in range(0, v.size, 10):
            est.update(v[k:k + 10], a[k:k + 10], p[k:k + 10])
        if kind == "drift":  # and 4 s at rest, in one block: the truth drifts on
            est.rest(_exact_power(np.zeros(4000), np.zeros(4000), 20.0 + t[:4000], rates))
            now = 24.0
            truth = [1 + rates["c0"] * now, 1 + rates["c1"] * now, 1.0, 1 + rates["c3"] * now]
            predicted = est._lag_s @ np.array([rates["c0"], rates["c1"], 0.0, rates["c3"]])
        else:
            truth = [1.0] * 4
            predicted = est._coulomb_s * 2.0
        m = est.model()
        err = np.array([m.c0 / P.c0, m.c1 / P.c1, m.c2 / P.c2, m.c3 / P.c3]) - truth
        assert np.max(np.abs(err)) > 1e-3  # the departure is visible: the test can fail
        np.testing.assert_allclose(err, predicted, rtol=1e-6, atol=1e-12)
        bound = est.bias()
        for i, c in enumerate(("c0", "c1", "c2", "c3")):
            assert abs(err[i]) * getattr(P, c) <= bound[c] * (1 + 1e-9)


@pytest.mark.parametrize("spec, seed", [("c1=-40%,c3=+30%", 5), ("c3=+45%,c0=-25%", 6),
                                        (None, 7)])
def test_reported_deviation_covers_what_the_model_lacks(moves, spec, seed):
    """Regression (the rally with c3=+80%, c1=-30% ended 3.3σ off): drifts of up to 0.45 %/s
    the defaults were not chosen on, and no drift, read through the rally's meter (1 N
    Coulomb friction, 5 ms lag): every second after the first, ``|err| <= 3·std`` for c0, c1
    and c3. The filter's own deviation, what was reported before, is exceeded 3-fold."""
    v, a = moves[0][:100_000], moves[1][:100_000]
    drift = None if spec is None else Drift.parse(spec, 100.0)
    src = MeteredEstimate(P, meter=Meter(lag=0.005, power_resolution=1.0), drift=drift,
                          rng=seed, record_every=0.0)
    z, z_own = [], []
    for k in range(0, v.size, 10):
        src.observe(v[k:k + 10], a[k:k + 10])
        if (k + 10) % 1000 == 0 and k > 1000:
            m, truth = src.model(), src.true_model()
            sd, own = src.estimator.std(), src.estimator.filter_std()
            for c in ("c0", "c1", "c3"):
                err = getattr(m, c) - getattr(truth, c)
                z.append(abs(err) / sd[c])
                z_own.append(abs(err) / own[c])
    assert max(z) <= 3.0
    assert max(z_own) > 3.0


def test_live_meter_reads_its_physics():
    m = Meter(noise=0.0, coulomb=0.0)
    live = LiveMeter(m, dt=1e-3)
    v, a = np.array([1.0, 2.0]), np.array([3.0, -4.0])
    np.testing.assert_allclose(live.read(v, a), P.power(v, a), rtol=1e-12)
    q = LiveMeter(Meter(noise=0.0, coulomb=0.0, power_resolution=10.0))
    assert np.all(np.abs(q.read(v, a) * 100 - np.round(q.read(v, a) * 100)) < 1e-9)


# -- the QP and adaptive EOMPC --------------------------------------------------------------

@settings(max_examples=15, deadline=None)
@given(st.floats(0.005, 0.5), st.floats(1e-4, 0.02), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_reweighted_qp_is_the_exact_optimum_of_the_new_model(c1, c3, y0, v0):
    """A QP condensed for Table 1, re-weighted for another model, against the fine-grid
    reference optimum of that model on the same 10 ms grid (an independent QP)."""
    q = PowerModel(0.12, c1, 0.062, c3)
    k = 80
    qp = CondensedQP(Axis(), 0.01, np.ones(k, dtype=int), P)
    qp.set_power(q)
    status, u = qp.solve(y0, v0, 0.5)
    ref = reference_optimum(Axis(), q, y0, v0, 0.5, k * 0.01, dt=0.01)
    assert status is QPStatus.OPTIMAL
    assert qp.planned_loss(u, v0) == pytest.approx(ref.loss_kJ, rel=1e-6, abs=1e-9)


def test_adaptive_eompc_given_a_model_moves_as_eompc_built_with_it():
    q = PowerModel(0.12, 0.3, 0.062, 0.002)
    fixed = simulate(EOMPC(power=q), 1.0, y0=-0.4, v0=1.0, duration=1.3, deadline=0.9)
    gen = EOMPC(power=P, adapt=TrueModel(q))
    adaptive = simulate(gen, 1.0, y0=-0.4, v0=1.0, duration=1.3, deadline=0.9)
    np.testing.assert_allclose(adaptive.y_ref, fixed.y_ref, atol=1e-9)
    assert gen.reweights == 1  # taken once, at the first step
    assert simulate(EOMPC(power=P), 1.0, y0=-0.4, v0=1.0, duration=1.3,
                    deadline=0.9).loss_kJ != pytest.approx(fixed.loss_kJ, rel=1e-3)


def test_observer_sees_every_loop_sample_once_in_order():
    class Tape:
        def __init__(self):
            self.v, self.u = [], []

        def observe(self, v, u):
            self.v.append(v)
            self.u.append(u)

    tape = Tape()
    trace = simulate(EOMPC(), 1.0, duration=0.955, deadline=0.8, observer=tape)
    np.testing.assert_array_equal(np.concatenate(tape.v), trace.v[:-1])
    np.testing.assert_array_equal(np.concatenate(tape.u), trace.u[:-1])
    assert all(len(x) == 10 for x in tape.v[:-1])
    with pytest.raises(TypeError, match="observer"):
        simulate(EOMPC(), 1.0, duration=0.1, observer=object())
    with pytest.raises(TypeError, match="adapt"):
        EOMPC(adapt=object())


@pytest.mark.slow
def test_the_issue_s_rally_ends_within_its_reported_deviation():
    """Regression: ``rally --seed 2026 --hits 30 --drift 'c3=+80%,c1=-30%' --adapt`` ended
    2.4σ (c1) and 3.3σ (c3) off by the filter's own deviation; by ``std()`` within 3σ at
    every second, the estimate itself (so every energy) unchanged."""
    from eomotion.badminton.play import adaptive_source, rally_drift
    from eomotion.badminton.rally import RallySettings, RunSettings, make_scenario, run_generator
    from eomotion.core.axis import Axis

    settings = RallySettings(seed=2026, hits=30)
    hits = make_scenario(settings)
    drift = rally_drift("c3=+80%,c1=-30%", hits)
    est = adaptive_source(P, drift, 2026)
    z = []

    class Probe:
        def observe(self, v, u):
            est.observe(v, u)
            m, truth, sd = est.model(), est.true_model(), est.estimator.std()
            z.append([abs(getattr(m, c) - getattr(truth, c)) / sd[c] for c in ("c1", "c3")])

        def rest(self, duration):
            est.rest(duration)

    run_generator("EOMPC", hits, settings, RunSettings(power=P, drift=drift),
                  make=lambda: EOMPC(Axis(), power=P, adapt=est), observer=Probe())
    own = est.estimator.filter_std()
    m, truth = est.model(), est.true_model()
    assert abs(m.c3 - truth.c3) / own["c3"] > 3.0  # the old deviation: overconfident
    assert np.max(z) <= 3.0


def test_reported_deviation_stays_bounded_over_a_long_rest():
    # at rest nothing informs c1, c2, c3: the drift bias would grow with the age of the
    # information (after 300 s, 153 % of c1's prior); it is capped like the variance, so that
    # std() stays within √2·max_std of each prior
    est = OnlineEstimator(P)
    for _ in range(300):
        est.rest(np.full(1000, P.c0))
    std, prior = est.std(), {"c0": P.c0, "c1": P.c1, "c2": abs(P.c2), "c3": P.c3}
    cap = est.settings.max_std * np.sqrt(2.0)
    for name in ("c1", "c3"):
        assert std[name] <= cap * prior[name] * (1 + 1e-9), (name, std[name], prior[name])
    assert est.bias()["c1"] == pytest.approx(est.settings.max_std * P.c1, rel=1e-9)
