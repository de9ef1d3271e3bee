"""PEOS tables: bi- and trilinear lookup (against SciPy), clamping outside the grid, files,
the format versions."""

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.interpolate import RegularGridInterpolator

from eomotion.generators.peos.tables import REST_NOTE, PEOSTables

RNG = np.random.default_rng(2)
TABLES = PEOSTables(t_grid=[0.75, 1.0, 1.25, 1.5], y_grid=[0.4, 0.6, 0.8, 1.0, 1.25],
                    amax=RNG.uniform(1, 30, (4, 5)), vmax=RNG.uniform(0.3, 3, (4, 5)))


TABLES3 = PEOSTables(t_grid=[0.75, 1.0, 1.25, 1.5], y_grid=[0.4, 0.6, 0.8, 1.0, 1.25],
                     amax=RNG.uniform(1, 30, (4, 5, 3)), vmax=RNG.uniform(0.3, 3, (4, 5, 3)),
                     v_grid=[-3.0, 0.0, 2.0])
V1_FILE = Path(__file__).parent / "data" / "peos_tables_v1.json"


@given(st.floats(0.75, 1.5), st.floats(0.4, 1.25), st.floats(-3.0, 2.0))
def test_lookup_is_trilinear_inside_the_grid(t, d, v):
    for name, k in (("amax", 0), ("vmax", 1)):
        ref = RegularGridInterpolator((TABLES3.t_grid, TABLES3.y_grid, TABLES3.v_grid),
                                      getattr(TABLES3, name))
        assert TABLES3.lookup(t, d, v)[k] == pytest.approx(float(ref([[t, d, v]])[0]),
                                                           rel=1e-12)


@given(st.floats(0.0, 5.0), st.floats(0.0, 5.0), st.floats(-9.0, 9.0))
def test_trilinear_lookup_clamps_outside_the_grid(t, d, v):
    tc, dc, vc = min(max(t, 0.75), 1.5), min(max(d, 0.4), 1.25), min(max(v, -3.0), 2.0)
    assert TABLES3.lookup(t, d, v) == pytest.approx(TABLES3.lookup(tc, dc, vc), rel=1e-12)


def test_version_2_round_trip_and_version_1_files_still_load(tmp_path):
    back = PEOSTables.load(TABLES3.save(tmp_path / "t3.json"))
    assert json.loads((tmp_path / "t3.json").read_text())["version"] == 2
    np.testing.assert_array_equal(back.amax, TABLES3.amax)
    np.testing.assert_array_equal(back.v_grid, TABLES3.v_grid)
    old = PEOSTables.load(V1_FILE)
    assert json.loads(V1_FILE.read_text())["version"] == 1
    assert old.assumes_rest and old.v_grid is None and "from rest" in REST_NOTE
    # a rest table ignores the start velocity
    assert old.lookup(1.0, 1.0, 2.5) == old.lookup(1.0, 1.0, 0.0) == old.lookup(1.0, 1.0)
    again = PEOSTables.load(old.save(tmp_path / "t1.json"))  # saved as version 1 again
    assert again.assumes_rest
    np.testing.assert_array_equal(again.amax, old.amax)


def test_rest_maps_are_the_zero_velocity_slice():
    a, v = TABLES3.rest_maps()
    np.testing.assert_array_equal(a, TABLES3.amax[:, :, 1])
    assert TABLES3.lookup(1.0, 0.6, 0.0) == pytest.approx((a[1, 1], v[1, 1]))


@pytest.mark.parametrize("mutate,match", [
    (lambda d: d.update(version=3), "version"),
    (lambda d: d.pop("v_grid"), "v_grid"),
    (lambda d: d.update(v_grid=[1.0, 0.0, 2.0]), "v_grid"),
    (lambda d: d.update(amax=[[1.0]]), "amax")])
def test_bad_version_2_files_name_the_problem(tmp_path, mutate, match):
    data = TABLES3.to_dict()
    mutate(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=match):
        PEOSTables.load(path)


@given(st.floats(0.75, 1.5), st.floats(0.4, 1.25))
def test_lookup_is_bilinear_inside_the_grid(t, d):
    for name, k in (("amax", 0), ("vmax", 1)):
        ref = RegularGridInterpolator((TABLES.t_grid, TABLES.y_grid), getattr(TABLES, name))
        assert TABLES.lookup(t, d)[k] == pytest.approx(float(ref([[t, d]])[0]), rel=1e-12)


@given(st.floats(0.0, 5.0), st.floats(0.0, 5.0))
def test_lookup_clamps_outside_the_grid(t, d):
    tc, dc = min(max(t, 0.75), 1.5), min(max(d, 0.4), 1.25)
    assert TABLES.lookup(t, d) == pytest.approx(TABLES.lookup(tc, dc), rel=1e-12)


def test_lookup_hits_the_nodes():
    assert TABLES.lookup(1.0, 0.8) == pytest.approx((TABLES.amax[1, 2], TABLES.vmax[1, 2]))
    assert TABLES.lookup(0.1, 9.0) == pytest.approx((TABLES.amax[0, -1], TABLES.vmax[0, -1]))


def test_round_trip(tmp_path):
    path = TABLES.save(tmp_path / "t.json")
    back = PEOSTables.load(path)
    np.testing.assert_array_equal(back.amax, TABLES.amax)
    np.testing.assert_array_equal(back.t_grid, TABLES.t_grid)
    with pytest.raises(ValueError, match="exists"):
        TABLES.save(path)


def test_shipped_tables():
    t = PEOSTables.default()
    assert t.t_grid.tolist() == [0.15, 0.3, 0.45, 0.6, 0.75, 1.0, 1.25, 1.5]
    assert t.y_grid.tolist() == [0.2, 0.4, 0.6, 0.8, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.75,
                                 3.25]
    assert t.meta["seed"] == 0 and t.meta["settings"]["generations"] == 50
    assert t.meta["settings"]["population"] == 200 and t.pareto.shape[1] == 7
    assert t.v_grid.tolist() == [-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0]
    assert t.amax.max() <= 30.0 and t.vmax.max() <= 3.0


def _valid():
    return TABLES.to_dict()


@pytest.mark.parametrize("mutate,match", [
    (lambda d: d.update(kind="x"), "not an eomotion PEOS table"),
    (lambda d: d.update(version=7), "version"),
    (lambda d: d.pop("amax"), "amax"),
    (lambda d: d.update(amax=[[1.0]]), "shape"),
    (lambda d: d.update(vmax=(-np.ones((4, 5))).tolist()), "positive"),
    (lambda d: d.update(t_grid=[1.0, 0.5, 2.0, 3.0]), "increasing"),
])
def test_bad_files_name_the_file_and_the_problem(tmp_path, mutate, match):
    data = _valid()
    mutate(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=match) as err:
        PEOSTables.load(path)
    assert "bad.json" in str(err.value)


def test_corrupt_and_missing_files(tmp_path):
    bad = tmp_path / "c.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="not readable JSON"):
        PEOSTables.load(bad)
    with pytest.raises(ValueError, match="does not exist"):
        PEOSTables.load(tmp_path / "none.json")


@pytest.mark.parametrize("mutate,key", [
    (lambda d: d.update(meta="x"), "'meta'"),
    (lambda d: d["meta"].update(settings=[1, 2]), "'meta.settings'"),
    (lambda d: d.update(amax="x"), "'amax'"),
    (lambda d: d.update(t_grid=[0.75, True, 1.25, 1.5]), "'t_grid'"),
    (lambda d: d.update(vmax=[[1.0] * 9] * 3 + [[1.0] * 8]), "'vmax'"),
    (lambda d: d.update(pareto=[[1, 2, 3]]), "pareto"),
    (lambda d: d.update(y_grid=None), "'y_grid'"),
])
def test_bad_structure_is_one_error_naming_file_and_key(tmp_path, mutate, key):
    data = _valid()
    mutate(data)
    path = tmp_path / "F.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError) as err:
        PEOSTables.load(path)
    assert "F.json" in str(err.value) and key in str(err.value)


_JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False)
                     | st.text(max_size=3),
                     lambda inner: st.lists(inner, max_size=4)
                     | st.dictionaries(st.text(max_size=3), inner, max_size=3), max_leaves=10)


@given(key=st.sampled_from(["t_grid", "y_grid", "amax", "vmax", "meta", "pareto"]),
       value=_JSON)
def test_any_json_in_any_key_is_a_table_or_a_value_error(key, value):
    data = _valid()
    data[key] = value
    try:
        PEOSTables.from_dict(data, source="table file 'F.json'")
    except ValueError as exc:
        assert "F.json" in str(exc)
