"""PEOS tuning: the vectorised simulator, determinism, spatial averaging, interruption."""

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from eomotion import Axis, PowerModel, simulate
from eomotion.analysis.metrics import arrival_time
from eomotion.generators import PTOS
from eomotion.generators.peos.tuning import (
    TuneSettings,
    pareto_set,
    simulate_ptos_batch,
    spatial_average,
    tune,
)

P = PowerModel.table1()
SMALL = TuneSettings(generations=3, population=24, neighbours=10)


@given(st.lists(st.tuples(st.floats(1.0, 30.0), st.floats(0.3, 3.0), st.floats(0.2, 2.5),
                          st.floats(-1.0, 1.0)), min_size=1, max_size=6))
def test_batch_equals_the_scalar_closed_loop(cases):
    """The batch (the law over arrays) against the generator in the loop, from rest and from
    moving starts (v0 a share of the law's v̂); the dissipative loss adds c2·v0²/2."""
    a, v, y, share = (np.array(c) for c in zip(*cases))
    v0 = share * v
    batch = simulate_ptos_batch(a, v, y, v0, power=P, t_max=2.5)
    for i in range(len(cases)):
        trace = simulate(PTOS(Axis(amax=a[i], vmax=v[i])), y[i] / 2, y0=-y[i] / 2, v0=v0[i],
                         duration=2.5)
        t_arr = arrival_time(trace, y[i] / 2)
        if t_arr is None:
            assert batch.arrival_s[i] == np.inf
            continue
        assert batch.arrival_s[i] == pytest.approx(t_arr, abs=1e-9)
        k = round(t_arr / trace.dt)
        assert batch.loss_kJ[i] == pytest.approx(trace.energy[k] - P.c0 * t_arr, rel=1e-9,
                                                 abs=1e-12)
        assert batch.energy_kJ[i] == pytest.approx(trace.energy[k], rel=1e-9)
        assert batch.dissipative_kJ[i] == pytest.approx(batch.loss_kJ[i] + P.c2 * v0[i] ** 2 / 2)


@given(st.floats(-3.0, 3.0), st.floats(-4.0, 4.0), st.floats(0.5, 30.0), st.floats(0.1, 3.0))
def test_the_law_over_arrays_is_the_generator_s_law(e, v, amax, vmax):
    from eomotion.generators.ptos import PTOSLaw, ptos_accel, ptos_constants

    law = PTOSLaw(amax, vmax, 0.002, 1.0, 0.95)
    arr = ptos_accel(np.array([e, -e]), np.array([v, -v]), np.full(2, amax), np.full(2, vmax),
                     *ptos_constants(np.full(2, amax), 0.002, 1.0, 0.95), 0.002)
    assert arr.tolist() == [law.accel(e, v), law.accel(-e, -v)]


def test_same_seed_same_tables_other_seed_other_tables():
    a = tune(SMALL, rng=5)
    b = tune(SMALL, rng=5)
    c = tune(SMALL, rng=6)
    np.testing.assert_array_equal(a.amax, b.amax)
    np.testing.assert_array_equal(a.vmax, b.vmax)
    assert not np.array_equal(a.amax, c.amax)
    assert a.meta["seed"] == 5 and a.meta["settings"]["generations"] == 3


def test_spatial_average_recovers_a_linear_map():
    rng = np.random.default_rng(0)
    t = rng.uniform(0.5, 1.8, 400)
    y = rng.uniform(0.2, 2.5, 400)
    amax = 2.0 + 3.0 * t + 4.0 * y  # within (1, 30) over the grid
    vmax = 0.4 + 0.2 * t + 1.2 * y
    x = np.column_stack([amax, vmax, y])
    f = np.column_stack([np.ones_like(t), t, 1 / y])
    tables = spatial_average(x, f, TuneSettings())
    tg, yg = np.meshgrid(tables.t_grid, tables.y_grid, indexing="ij")
    np.testing.assert_allclose(tables.amax, 2.0 + 3.0 * tg + 4.0 * yg, rtol=1e-10)
    np.testing.assert_allclose(tables.vmax, np.minimum(0.4 + 0.2 * tg + 1.2 * yg, 3.0),
                               rtol=1e-10)
    assert tables.vmax.max() == 3.0  # clipped to the upper bound


def test_spatial_average_uses_the_nearest_points_only():
    # two regimes far apart in T: each grid row must see only its own
    t = np.concatenate([np.full(60, 0.75), np.full(60, 1.5)])
    y = np.tile(np.linspace(0.3, 2.3, 60), 2)
    amax = np.where(t < 1, 20.0, 2.0)
    x = np.column_stack([amax, np.full(120, 1.0), y])
    f = np.column_stack([np.ones(120), t, 1 / y])
    tables = spatial_average(x, f, TuneSettings(t_grid=(0.75, 1.0, 1.25, 1.5),
                                                y_grid=(0.4, 0.8, 1.25, 1.75, 2.25)))
    assert np.allclose(tables.amax[0], 20.0) and np.allclose(tables.amax[-1], 2.0)


def test_spatial_average_fits_a_plane_to_the_k_nearest_in_grid_scaled_distance():
    """The docstring's promise, on a hand-made Pareto set with neighbours = 3.

    Grid T × y = {1.0, 1.1} s × {1.0, 2.0} m: ranges 0.1 s and 1 m. Around every grid point
    G, three points A (offsets (ΔT, Δy) = (0.02, 0), (0, 0.2), (−0.02, −0.1): scaled distances
    0.2, 0.2, 0.22) carry values on the plane p0(G) + 50 ΔT + 20 Δy (â) and q0(G) + 10 ΔT
    + 2 Δy (v̂), so the least-squares plane through them gives exactly p0(G), q0(G) at G
    (their mean would give p0 + 0.67). A decoy B at (0.05, 0) is the second nearest in
    *unscaled* distance (0.05) but only fifth when scaled (0.5); C at (0, −0.3) is the fourth
    nearest (0.3); both carry 25 m/s², 2.5 m/s. Four far corner points make the data's own
    ranges (1.5 s, 2.3 m) differ from the grid's. Any other metric, neighbour count or
    weighting brings B or C in, or misses the plane."""
    tg, yg = (1.0, 1.1), (1.0, 2.0)
    p0 = np.array([[10.0, 12.0], [14.0, 16.0]])
    q0 = np.array([[1.0, 1.2], [1.4, 1.6]])
    pts = []  # (T, y, â, v̂)
    for i, t0 in enumerate(tg):
        for j, y0 in enumerate(yg):
            for dt, dy in ((0.02, 0.0), (0.0, 0.2), (-0.02, -0.1)):
                pts.append((t0 + dt, y0 + dy, p0[i, j] + 50 * dt + 20 * dy,
                            q0[i, j] + 10 * dt + 2 * dy))
            pts += [(t0 + 0.05, y0, 25.0, 2.5), (t0, y0 - 0.3, 25.0, 2.5)]
    pts += [(t, y, 5.0, 0.5) for t in (0.5, 2.0) for y in (0.2, 2.5)]
    t, y, amax, vmax = (np.array(c) for c in zip(*pts))
    x = np.column_stack([amax, vmax, y])
    f = np.column_stack([np.ones_like(t), t, 1 / y])
    tables = spatial_average(x, f, TuneSettings(neighbours=3, t_grid=tg, y_grid=yg))
    np.testing.assert_allclose(tables.amax, p0, rtol=1e-9)
    np.testing.assert_allclose(tables.vmax, q0, rtol=1e-9)


@pytest.mark.parametrize("x,f,match", [(np.zeros((5, 3)), np.zeros((5, 3)), "at least"),
                                       (np.zeros((60, 2)), np.zeros((60, 3)), "shape")])
def test_spatial_average_rejects_bad_input(x, f, match):
    with pytest.raises(ValueError, match=match):
        spatial_average(x, f, TuneSettings())


def test_pareto_set_keeps_only_non_dominated_points():
    f = np.array([[1, 1, 1], [2, 2, 2], [0.5, 3, 1], [1, 1, 1.5]])
    x, _front = pareto_set(np.arange(4)[:, None], f)
    assert sorted(x.ravel().tolist()) == [0, 2]


def test_interrupted_run_resumes_from_its_checkpoint(tmp_path):
    ck = tmp_path / "t.json.checkpoint"

    def stop_after_two(gen, total):
        if gen == 2:
            raise KeyboardInterrupt

    settings = TuneSettings(generations=4, population=24, neighbours=10)
    with pytest.raises(KeyboardInterrupt):
        tune(settings, rng=3, checkpoint=ck, progress=stop_after_two)
    data = json.loads(ck.read_text())
    assert data["generation"] == 2 and len(data["slices"]) == 7
    assert all(len(part["population"]["X"]) == 24 for part in data["slices"])
    archived = len(data["archive_X"])
    seen = []
    tables = tune(settings, rng=3, checkpoint=ck, progress=lambda g, n: seen.append(g))
    assert seen == [3, 4]  # only the generations still to do
    after = json.loads(ck.read_text())
    # two more generations of offspring archived, the resumed population not a second time
    assert after["generation"] == 4 and len(after["archive_X"]) <= archived + 2 * 24 * 7
    assert tables.pareto.shape[0] >= 10
    # a checkpoint of a finished evolution goes straight to the averaging
    again = tune(settings, rng=3, checkpoint=ck, progress=lambda g, n: seen.append(g))
    assert seen == [3, 4] and np.array_equal(again.amax, tables.amax)


def test_checkpoint_of_another_run_is_refused(tmp_path):
    ck = tmp_path / "c"
    with pytest.raises(KeyboardInterrupt):
        tune(SMALL, rng=1, checkpoint=ck, progress=lambda g, n: (_ for _ in ()).throw(
            KeyboardInterrupt()))
    with pytest.raises(ValueError, match="another run"):
        tune(SMALL, rng=2, checkpoint=ck)


@pytest.mark.parametrize("kw,match", [({"generations": 0}, "generations"),
                                      ({"population": 2}, "population"),
                                      ({"amax_bounds": (5.0, 1.0)}, "amax_bounds"),
                                      ({"t_grid": (1.0, 0.5)}, "t_grid")])
def test_settings_reject_bad_values(kw, match):
    with pytest.raises(ValueError, match=match):
        TuneSettings(**kw)


def test_bounds_beyond_the_axis_are_refused():
    with pytest.raises(ValueError, match="axis limits"):
        tune(SMALL, axis=Axis(amax=10.0), rng=0)
