"""Power-model identification: recovery, term selection, the differentiator, bad logs."""

import json
from dataclasses import replace

import numpy as np
import pytest
from scipy import stats

from eomotion.cli.app import main
from eomotion.core.power import PowerModel
from eomotion.power.identify import Log, differentiate, fit, model_energy, read_log
from eomotion.power.meter import Meter
from eomotion.power.synthetic import make_log, write_log


@pytest.fixture(scope="module")
def log_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("logs") / "log.csv"
    write_log(make_log(120.0, seed=2), path)
    return path


def test_recovers_the_generating_coefficients_within_two_percent(log_csv):
    result = fit(read_log(log_csv))
    assert set(result.terms) == {"1", "v^2", "a*v", "a^2"}
    model, truth = result.power_model(), Meter().generating_model()
    for name in ("c0", "c1", "c2", "c3"):
        assert getattr(model, name) == pytest.approx(getattr(truth, name), rel=0.02), name
    assert result.r2 > 0.99


def test_true_velocity_and_acceleration_recover_to_half_a_percent():
    lg = make_log(60.0, seed=3)
    model = fit(Log(lg.t, lg.v, lg.a, lg.P)).power_model()
    truth = Meter().generating_model()
    for name in ("c0", "c1", "c2", "c3"):
        assert getattr(model, name) == pytest.approx(getattr(truth, name), rel=0.005), name


def test_a_large_coulomb_term_is_kept():
    lg = make_log(60.0, seed=4, meter=Meter(coulomb=40.0))
    result = fit(Log(lg.t, lg.v, lg.a, lg.P))
    assert "|v|" in result.terms
    assert 0.01 < result.coefficients["|v|"] < 0.06  # F_c |v| = 0.040 kW per m/s, shared
    with pytest.raises(ValueError, match=r"\|v\|"):
        result.power_model()


def _p_values(x, p):
    """Two-sided OLS p-values, textbook formulas (independent of identify._ols)."""
    n, k = x.shape
    coef = np.linalg.lstsq(x, p, rcond=None)[0]
    resid = p - x @ coef
    se = np.sqrt(resid @ resid / (n - k) * np.diag(np.linalg.inv(x.T @ x)))
    return 2 * stats.t.sf(np.abs(coef / se), n - k)


def test_backward_elimination_drops_exactly_the_terms_above_p_0_01():
    """Terms with chosen p-values 1 (true coefficient 0), 0.25, 0.04 and 0.001: at the default
    threshold 0.01 only the last survives; at p_drop = 0.5 all but the zero term do.

    Design: v, a on a 3×3 grid {-1, 0, 1}² (repeated 50 times); noise made orthogonal to every
    candidate column and scaled to σ = 1, so OLS returns the true coefficients exactly and each
    is set to t·se with t = scipy.stats.t.isf(p/2, dof): the full model's p-values are exactly
    the chosen ones. Each kept term's share of the power is > 2 %, so only p decides."""
    terms = ("1", "v", "a^2", "v^2", "a*v")
    chosen = {"v": 1.0, "a^2": 1e-3, "v^2": 0.04, "a*v": 0.25}
    grid = np.array([-1.0, 0.0, 1.0])
    v, a = np.tile(np.repeat(grid, 3), 50), np.tile(np.tile(grid, 3), 50)
    cols = {"1": np.ones_like(v), "v": v, "a^2": a * a, "v^2": v * v, "a*v": a * v}
    x = np.column_stack([cols[t] for t in terms])
    dof = v.size - len(terms)
    noise = np.random.default_rng(0).normal(size=v.size)
    noise -= x @ np.linalg.lstsq(x, noise, rcond=None)[0]
    noise /= np.sqrt(noise @ noise / dof)
    se = np.sqrt(np.diag(np.linalg.inv(x.T @ x)))
    beta = np.array([1.0] + [stats.t.isf(chosen[t] / 2, dof) * se[j] if chosen[t] < 1 else 0.0
                             for j, t in enumerate(terms) if t != "1"])
    power = x @ beta + noise
    np.testing.assert_allclose(_p_values(x, power)[1:], list(chosen.values()), rtol=1e-9)
    log = Log(np.arange(v.size) * 1e-3, v, a, power)

    default = fit(log, terms=terms)
    assert default.terms == ("1", "a^2")
    assert [t for t, _ in default.dropped] == ["v", "a*v", "v^2"]
    assert all(why.startswith("p = ") for _, why in default.dropped)
    np.testing.assert_allclose(list(default.p_value.values()),
                               _p_values(np.column_stack([cols["1"], cols["a^2"]]), power),
                               rtol=1e-9)
    assert default.coefficients["a^2"] == pytest.approx(beta[2], rel=1e-9)

    lenient = fit(log, terms=terms, p_drop=0.5)
    assert lenient.terms == ("1", "a^2", "v^2", "a*v")
    assert lenient.dropped[0][0] == "v" and len(lenient.dropped) == 1
    assert lenient.coefficients["v^2"] == pytest.approx(beta[3], rel=1e-9)


def test_differentiator_is_exact_for_a_quadratic_and_has_no_lag():
    dt = 1e-3
    t = np.arange(2000) * dt
    y = 0.3 + 0.5 * t - 2.0 * t**2
    v, a = differentiate(y, dt)
    np.testing.assert_allclose(v, 0.5 - 4.0 * t, atol=1e-9)
    np.testing.assert_allclose(a, -4.0, atol=1e-6)
    w = 2 * np.pi * 2.0
    v, a = differentiate(np.sin(w * t), dt)
    np.testing.assert_allclose(a[10:-10], -w * w * np.sin(w * t[10:-10]), rtol=0,
                               atol=1e-3 * w * w)


def test_validation_like_fig2_within_0_3_percent(log_csv, tmp_path):
    """A meter of the model's own structure: achieved +0.063 % (PTOS), −0.112 % (PEOS); the
    paper's < 1 % would let a fit 9× worse pass."""
    model = fit(read_log(log_csv)).power_model()
    for gens, seed in ((("ptos",), 5), (("peos",), 6)):
        path = tmp_path / f"{gens[0]}.csv"
        write_log(make_log(60.0, seed=seed, generators=gens), path)
        e_model, e_meas = model_energy(model, read_log(path))
        assert e_model[-1] == pytest.approx(e_meas[-1], rel=0.003)


# A meter with effects Eq. 4 cannot hold: Coulomb friction 20 N (F_c·|v|, about 15 W of the
# ~570 W average) and a winding that warms by ~20 K over the 120 s identification log
# (R_th = 0.1 K/W, τ = 120 s, copper: +0.393 %/K of copper loss).
OUTSIDE = Meter(coulomb=20.0, thermal_resistance=0.1, thermal_time_constant=120.0)
EQ4 = ("1", "v^2", "a*v", "a^2")


def _measured_log(lg):
    v, a = differentiate(lg.y, 1e-3)
    return Log(lg.t, v, a, lg.P)


def test_validation_against_a_meter_with_friction_and_warming_copper():
    """Fig. 2 against effects outside the model (docs/identify.md, "Outside the model").

    Identification finds the Coulomb term (|v| kept when offered) and the fitted c3 lies
    between the cold and the end-of-log copper loss. Validated on later logs of the same
    meter, warm (continuing at the identification's end temperature) the model under-predicts
    — the copper loss has grown beyond what it was fitted on: achieved −3.22 % (PTOS, winding
    19.9 → 32.5 K), −1.65 % (PEOS, 19.9 → 19.5 K); starting cold instead +0.63 %, +0.60 %.
    Tolerances ~2.5× those; the lower ends make sure the meter's effects are really there."""
    ident = make_log(120.0, seed=2, meter=OUTSIDE)
    assert "|v|" in fit(_measured_log(ident)).terms
    result = fit(_measured_log(ident), terms=EQ4)
    model, rise_end = result.power_model(), float(ident.temperature_rise[-1])
    assert 15.0 < rise_end < 25.0
    assert OUTSIDE.generating_model().c3 < model.c3 < OUTSIDE.generating_model(rise_end).c3
    warm = replace(OUTSIDE, initial_rise=rise_end)
    errors = {}
    for meter, label in ((warm, "warm"), (OUTSIDE, "cold")):
        for gen, seed in (("ptos", 5), ("peos", 6)):
            lg = make_log(60.0, seed=seed, generators=(gen,), meter=meter)
            e_model, e_meas = model_energy(model, _measured_log(lg))
            errors[label, gen] = e_model[-1] / e_meas[-1] - 1
    assert -0.08 < errors["warm", "ptos"] < -0.013
    assert -0.04 < errors["warm", "peos"] < -0.007
    assert 0.003 < errors["cold", "ptos"] < 0.015
    assert 0.003 < errors["cold", "peos"] < 0.015


def test_winding_temperature_is_the_first_order_response():
    """Constant force: ΔT(t) = ΔT∞ (1 − e^{−t(1−g)/τ}), ΔT∞ = h/(1 − g), h = R_th k_cu F²,
    g = α h (the analytic solution of τ dΔT/dt = R_th k_cu (1 + α ΔT) F² − ΔT)."""
    meter = Meter(thermal_resistance=0.2, thermal_time_constant=50.0, coulomb=3.0)
    n, dt = 20000, 1e-3
    v, a = np.full(n, 0.5), np.full(n, 4.0)
    force = meter.mass * 4.0 + 3.0
    h = 0.2 * meter.copper * force**2
    g = meter.copper_tempco * h
    t = np.arange(n) * dt
    expected = h / (1 - g) * -np.expm1(-t * (1 - g) / 50.0)
    np.testing.assert_allclose(meter.temperature_rise(v, a, dt), expected, rtol=1e-9, atol=1e-12)
    p = meter.power_kw(v, a, expected)
    np.testing.assert_allclose(p, (120 + meter.copper * (1 + meter.copper_tempco * expected)
                                   * force**2 + 81 * 0.25 + force * 0.5) / 1e3, rtol=1e-12)
    # a warm start cools with τ when nothing heats
    cooling = replace(meter, thermal_resistance=0.0, initial_rise=30.0)
    np.testing.assert_allclose(cooling.temperature_rise(np.zeros(n), np.zeros(n), dt),
                               30.0 * np.exp(-t / 50.0), rtol=1e-9)
    assert not Meter().temperature_rise(v, a, dt).any()


@pytest.mark.parametrize("kw", [{"thermal_resistance": -0.1}, {"thermal_time_constant": 0.0},
                                {"copper_tempco": -1.0}, {"initial_rise": float("nan")}])
def test_meter_rejects_bad_thermal_settings(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        Meter(**kw)


def test_cli_identify_writes_a_model_that_move_accepts(capsys, log_csv, tmp_path):
    out = tmp_path / "m.json"
    plot = tmp_path / "fig2.png"
    assert main(["identify", str(log_csv), "--json", "--out", str(out), "--plot",
                 str(plot)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["terms"] and {"c0", "c1", "c2", "c3"} <= data["coefficients"].keys()
    assert {"stderr", "r2", "samples"} <= data.keys()
    assert PowerModel.load(out).c3 == pytest.approx(0.005, rel=0.02)
    assert plot.read_bytes()[:4] == b"\x89PNG"
    assert main(["move", "--generator", "eompc", "--to", "1", "--time", "0.8",
                 "--power-model", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["limits_ok"]


def test_cli_simulate_log_never_overwrites(capsys, tmp_path):
    out = tmp_path / "l.csv"
    assert main(["simulate-log", "--out", str(out), "--duration", "5"]) == 0
    before = out.read_bytes()
    assert main(["simulate-log", "--out", str(out), "--duration", "5"]) == 2
    assert "exists" in capsys.readouterr().err and out.read_bytes() == before


BAD = {
    "columns": "t,x,P\n" + "\n".join(f"{k * 1e-3},0,0.1" for k in range(60)),
    "order": "t,y,P\n" + "\n".join(f"{(59 - k) * 1e-3},0,0.1" for k in range(60)),
    "duplicate": "t,y,P\n" + "\n".join(f"{(k // 2) * 1e-3},0,0.1" for k in range(60)),
    "nan": "t,y,P\n" + "\n".join(f"{k * 1e-3},{'nan' if k == 7 else 0},0.1" for k in range(60)),
    "few": "t,y,P\n" + "\n".join(f"{k * 1e-3},0,0.1" for k in range(10)),
    "constant": "t,y,P\n" + "\n".join(f"{k * 1e-3},0.5,0.12" for k in range(200)),
    "text": "t,y,P\n" + "\n".join(f"{k * 1e-3},zero,0.1" for k in range(60)),
}
EXPECT = {"columns": "needs columns", "order": "decreasing", "duplicate": "duplicate",
          "nan": "not finite", "few": "at least", "constant": "constant", "text": "not a number"}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_logs_give_one_line_naming_the_file(capsys, tmp_path, case):
    path = tmp_path / f"{case}.csv"
    path.write_text(BAD[case])
    with pytest.raises(ValueError, match=EXPECT[case]):
        fit(read_log(path))
    assert main(["identify", str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and f"{case}.csv" in err


def test_missing_log(capsys, tmp_path):
    assert main(["identify", str(tmp_path / "none.csv")]) == 2
    assert "does not exist" in capsys.readouterr().err
