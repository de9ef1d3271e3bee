"""Exact energy of piecewise-constant acceleration against numerical integrals and the cosh
optimum."""

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import quad

from eomotion import PowerModel

P = PowerModel.table1()


def _quad_energy(model, a, dts, v0):
    """∫P dt by adaptive quadrature, step by step (independent of the closed form)."""
    total, v = 0.0, v0
    for ak, dk in zip(a, dts):
        total += quad(lambda s, v=v, ak=ak: model.power(v + ak * s, ak), 0.0, dk)[0]
        v += ak * dk
    return total


@given(st.lists(st.tuples(st.floats(-30, 30), st.floats(1e-3, 0.2)), min_size=1, max_size=20),
       st.floats(-3, 3))
def test_exact_energy_matches_quadrature(steps, v0):
    a = np.array([s[0] for s in steps])
    dts = np.array([s[1] for s in steps])
    # achieved <= 9e-16 (300 random cases): the closed form is exact, quad resolves polynomials
    assert P.energy(a, dts, v0) == pytest.approx(_quad_energy(P, a, dts, v0), rel=1e-12,
                                                 abs=1e-15)
    assert P.loss(a, dts, v0) == pytest.approx(
        P.energy(a, dts, v0) - P.c0 * dts.sum(), rel=1e-12, abs=1e-12)


def test_table1_in_kw():
    assert (P.c0, P.c1, P.c2, P.c3) == (0.120, 0.081, 0.062, 0.005)
    # standby over a 10-minute rally: 72 kJ (NOTES: only the kW reading matches Table 3)
    assert P.energy(np.zeros(600), 1.0) == pytest.approx(72.0)


def test_av_term_integrates_to_kinetic_difference():
    # c2 ∫ a v dt = c2 (v1² − v0²)/2 whatever the profile
    only_c2 = PowerModel(0.0, 0.0, 1.0, 0.0)
    rng = np.random.default_rng(3)
    a = rng.uniform(-30, 30, 50)
    v1 = 0.7 + np.sum(a * 0.01)
    assert only_c2.loss(a, 0.01, 0.7) == pytest.approx((v1**2 - 0.7**2) / 2, rel=1e-12)


def _cosh_optimum(d, t_end):
    w = math.sqrt(P.c1 / P.c3)
    k = d / (t_end - (2 / w) * math.tanh(w * t_end / 2))
    j_star = P.c1 * d * d / (t_end - (2 / w) * math.tanh(w * t_end / 2))
    return w, k, j_star


@pytest.mark.parametrize("d,t_end", [(1.0, 0.5), (1.2, 1.0), (0.4, 0.75), (2.0, 1.5)])
def test_loss_of_cosh_optimum_profile(d, t_end):
    """Sampling the analytic energy-optimal acceleration on a fine grid reproduces J*."""
    w, k, j_star = _cosh_optimum(d, t_end)
    n = 20000
    dt = t_end / n
    tm = (np.arange(n) + 0.5) * dt  # midpoints
    a = -k * w * np.sinh(w * (tm - t_end / 2)) / math.cosh(w * t_end / 2)
    # midpoint sampling of 20,000 steps: achieved −4e-9 … −1.3e-8 (2 m in 1.5 s)
    assert P.loss(a, dt) == pytest.approx(j_star, rel=4e-8)
    if (d, t_end) == (1.0, 0.5):
        assert j_star == pytest.approx(0.6735, abs=1e-4)  # the NOTES example


def test_time_optimal_move_loss():
    """Bang-coast-bang 1 m at 30 m/s², 3 m/s: 1.1187 kJ (closed form in NOTES)."""
    a = np.concatenate([np.full(100, 30.0), np.zeros(int(round(0.7 / 3 / 1e-3))),
                        np.full(100, -30.0)])
    ta, vp = 0.1, 3.0
    t_coast = 1.0 / 3.0 - 0.1
    oracle = P.c3 * 30.0**2 * 2 * ta + P.c1 * (2 * 30.0**2 * ta**3 / 3 + vp**2 * t_coast)
    assert oracle == pytest.approx(1.1187, abs=1e-4)
    # coast rounded to 1 ms (233 for 233.3 ms): achieved −2.2e-4
    assert P.loss(a, 1e-3) == pytest.approx(oracle, rel=6e-4)


def test_json_round_trip(tmp_path):
    model = PowerModel(0.1, 0.2, -0.3, 0.4)
    path = model.save(tmp_path / "m.json")
    assert PowerModel.load(path) == model
    data = json.loads(path.read_text())
    assert data["units"]["c0"] == "kW"


def test_save_refuses_to_overwrite(tmp_path):
    path = P.save(tmp_path / "m.json")
    with pytest.raises(ValueError, match="exists"):
        PowerModel(1, 1, 1, 1).save(path)
    assert PowerModel.load(path) == P  # earlier result intact
    PowerModel(1, 1, 1, 1).save(path, overwrite=True)
    assert PowerModel.load(path).c0 == 1
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]  # no temporary left behind


@pytest.mark.parametrize("text,match", [
    ("{", "not readable JSON"),
    ('{"kind": "other"}', "not an eomotion power model"),
    ('{"kind": "eomotion.PowerModel", "version": 99}', "version"),
    ('{"kind": "eomotion.PowerModel", "version": 1, "c0": 1, "c1": 1, "c2": 1}', "c3"),
    ('{"kind": "eomotion.PowerModel", "version": 1, "c0": -1, "c1": 1, "c2": 1, "c3": 1}', "c0"),
])
def test_load_names_the_file_and_problem(tmp_path, text, match):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as err:
        PowerModel.load(path)
    assert "bad.json" in str(err.value)


def test_load_missing_file(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        PowerModel.load(tmp_path / "nope.json")


@pytest.mark.parametrize("kw", [{"c0": -0.1}, {"c1": math.nan}, {"c3": -1}, {"c2": math.inf}])
def test_rejects_bad_coefficients(kw):
    args = {"c0": 0.1, "c1": 0.1, "c2": 0.1, "c3": 0.1, **kw}
    with pytest.raises(ValueError, match=next(iter(kw))):
        PowerModel(**args)
