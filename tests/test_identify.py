"""Power-model identification: recovery, term selection, the differentiator, bad logs."""

import json

import numpy as np
import pytest

from eomotion.cli import main
from eomotion.energy import PowerModel
from eomotion.identify import Log, differentiate, fit, model_energy, read_log
from eomotion.simlog import Meter, make_log, write_log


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


def test_validation_like_fig2_under_one_percent(log_csv, tmp_path):
    model = fit(read_log(log_csv)).power_model()
    for gens, seed in ((("ptos",), 5), (("peos",), 6)):
        path = tmp_path / f"{gens[0]}.csv"
        write_log(make_log(60.0, seed=seed, generators=gens), path)
        e_model, e_meas = model_energy(model, read_log(path))
        assert e_model[-1] == pytest.approx(e_meas[-1], rel=0.01)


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
