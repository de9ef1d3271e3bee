"""AxisModel against oracles it does not compute itself.

- ZOH: ``expm([[A, B], [0, 0]]·dt)`` (scipy.linalg) and, for the integrator chains, the
  closed-form polynomials; the rigid model against :class:`eomotion.core.axis.Axis` (state order
  ``(v, y)`` there, ``(y, v)`` here).
- Blocking and the per-sample maps against repeated :meth:`AxisModel.step`.
- The Van Loan step loss against a numerical integral of ``c1 v_m² + c2 a v_m + c3 a²``
  along the exact trajectory (adaptive ``quad_vec`` on expm-based ``x(t)``, and Gauss-Legendre
  on the closed-form polynomials), and against :meth:`PowerModel.loss` for the rigid axis.
- The two-mass model against its analytic modal data and its centre of mass.
- rest/glide, errors, and files.

Achieved (this machine): ZOH vs expm bit-identical (cont2discrete exponentiates the same
augmented matrix; the integrator chains also match their Taylor polynomials to 1 ulp), blocked
vs expm at ``b_k·ts`` ≤ 6e-14 relative; step loss vs quad_vec ≤ 3e-15 of the size of its terms.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad_vec
from scipy.linalg import expm

from eomotion.core.axis import Axis
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel

KIND_MODELS = [
    AxisModel.rigid(),
    AxisModel.rigid(12.0, 1.5, 0.7),
    AxisModel.jerk_limited(30.0, 3.0, 1.9, 2000.0),
    AxisModel.jerk_limited(5.0, 0.5, 0.3, 40.0),
    AxisModel.two_mass(30.0, 3.0, 1.9, 8.0, 0.02, 0.3),
    AxisModel.two_mass(10.0, 2.0, 1.0, 35.0, 0.4, 0.8),
    AxisModel.two_mass(10.0, 2.0, 1.0, 2.0, 0.0, 0.05),
]
IDS = [f"{m.kind}-{i}" for i, m in enumerate(KIND_MODELS)]


def zoh_expm(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``Ad, Bd`` from the exponential of the augmented matrix (the definition of ZOH)."""
    n = a.shape[0]
    f = np.zeros((n + 1, n + 1))
    f[:n, :n], f[:n, n] = a, b
    e = expm(f * dt)
    return e[:n, :n], e[:n, n]


def trajectory(model: AxisModel, x0: np.ndarray, u: float, t: float) -> np.ndarray:
    ad, bd = zoh_expm(model.A, model.B, t)
    return ad @ x0 + bd * u


def power_along(model: AxisModel, power: PowerModel, x: np.ndarray, u: float) -> float:
    v = x[model.velocity]
    a = u if model.acceleration is None else x[model.acceleration]
    return power.c1 * v * v + power.c2 * a * v + power.c3 * a * a


def random_model(seed: int, n: int) -> AxisModel | None:
    """A random controllable pair with one rest direction (A r = 0, r[0] != 0)."""
    rng = np.random.default_rng(seed)
    a0 = rng.normal(scale=3.0, size=(n, n))
    r = rng.normal(size=n)
    r[0] = 1.0 + abs(r[0])
    a = a0 - np.outer(a0 @ r, r) / (r @ r)  # A r = 0
    b = rng.normal(size=n)
    try:
        return AxisModel.from_matrices(a, b, states=[f"x{i}" for i in range(n)], position=0,
                                       velocity=1, state_max=[0.2] + [1.0] * (n - 1),
                                       input_max=10.0)  # limits in the accepted ranges
    except ValueError:
        return None


# -- discretisation ----------------------------------------------------------------------------


@pytest.mark.parametrize("model", KIND_MODELS, ids=IDS)
@pytest.mark.parametrize("dt", [1e-3, 0.01, 0.037])
def test_zoh_matches_expm_of_the_augmented_matrix(model, dt):
    ad, bd = model.discrete(dt)
    ad_x, bd_x = zoh_expm(model.A, model.B, dt)
    # achieved: bit-identical; a few ulps allowed (another scipy may order the products anew)
    np.testing.assert_allclose(ad, ad_x, rtol=0, atol=1e-15)
    np.testing.assert_allclose(bd, bd_x, rtol=0, atol=1e-15 * dt)


@pytest.mark.parametrize("dt", [1e-3, 0.01, 0.05])
def test_zoh_of_the_integrator_chains_is_the_taylor_polynomial(dt):
    ad, bd = AxisModel.rigid().discrete(dt)
    np.testing.assert_allclose(ad, [[1, dt], [0, 1]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(bd, [dt * dt / 2, dt], rtol=1e-14, atol=0)
    ad, bd = AxisModel.jerk_limited().discrete(dt)
    np.testing.assert_allclose(ad, [[1, dt, dt * dt / 2], [0, 1, dt], [0, 0, 1]], rtol=0,
                               atol=1e-15)
    np.testing.assert_allclose(bd, [dt**3 / 6, dt * dt / 2, dt], rtol=1e-14, atol=0)


@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 5),
       dt=st.floats(1e-4, 0.05))
def test_zoh_of_random_matrices_matches_expm(seed, n, dt):
    model = random_model(seed, n)
    assume(model is not None)
    assert model is not None
    ad, bd = model.discrete(dt)
    ad_x, bd_x = zoh_expm(model.A, model.B, dt)
    scale = max(1.0, float(np.abs(ad_x).max()))
    np.testing.assert_allclose(ad, ad_x, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(bd, bd_x, rtol=0, atol=1e-12 * scale * dt)


@pytest.mark.parametrize("dt", [1e-3, 0.01])
def test_rigid_model_is_the_double_integrator(dt):
    # the closed forms: y⁺ = y + t·v + t²/2·u, v⁺ = v + t·u over a step (or a block) of t
    ad, bd = AxisModel.rigid().discrete(dt)
    np.testing.assert_allclose(ad, [[1.0, dt], [0.0, 1.0]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(bd, [dt * dt / 2, dt], rtol=0, atol=1e-18)
    blocks = [1, 2, 3, 7, 1, 12]
    a_m, b_m = AxisModel.rigid().blocked(dt, blocks)
    for k, n in enumerate(blocks):
        t = n * dt
        np.testing.assert_allclose(a_m[k], [[1.0, t], [0.0, 1.0]], rtol=0, atol=1e-14)
        np.testing.assert_allclose(b_m[k], [t * t / 2, t], rtol=1e-13, atol=1e-18)


@pytest.mark.parametrize("model", KIND_MODELS, ids=IDS)
def test_blocked_and_sample_maps_are_repeated_steps(model):
    rng = np.random.default_rng(7)
    ts = 0.01
    blocks = np.array([1, 1, 2, 5, 3, 8], dtype=int)
    x0 = rng.normal(size=model.n)
    u = rng.normal(size=blocks.size) * model.input_max
    xs, x = [], x0.copy()
    for k, b in enumerate(blocks):
        for _ in range(b):
            x = model.step(x, float(u[k]), ts)
            xs.append(x)
    xs_arr = np.array(xs)
    phi, gam = model.sample_maps(ts, blocks)
    scale = np.abs(xs_arr).max()
    # achieved ≤ 2e-15·scale (the same products in another order)
    np.testing.assert_allclose(phi @ x0 + gam @ u, xs_arr, rtol=0, atol=1e-13 * scale)
    a_k, b_k = model.blocked(ts, blocks)
    x = x0.copy()
    ends = np.cumsum(blocks) - 1
    for k in range(blocks.size):
        x = a_k[k] @ x + b_k[k] * u[k]
        np.testing.assert_allclose(x, xs_arr[ends[k]], rtol=0, atol=1e-13 * scale)
    # and against the continuous solution over each held block (expm at b_k·ts)
    for k, b in enumerate(blocks):
        ad_x, bd_x = zoh_expm(model.A, model.B, b * ts)
        sc = max(1.0, float(np.abs(ad_x).max()))  # Ad of the 35 Hz mode over 80 ms is O(100)
        err = max(np.abs(a_k[k] - ad_x).max(), np.abs(b_k[k] - bd_x).max() / (b * ts)) / sc
        assert err <= 1e-12, err  # achieved ≤ 1e-16 (chains), 6e-14 (the stiff 35 Hz mode)


def test_bad_blocks_raise():
    m = AxisModel.jerk_limited()
    for bad in ([], [0, 1], [1.5], [[1, 2]]):
        with pytest.raises(ValueError, match="blocks"):
            m.blocked(0.01, bad)
        with pytest.raises(ValueError, match="blocks"):
            m.sample_maps(0.01, bad)


def test_affine_states_are_those_moving_affinely_in_time():
    # oracle: x_i(t) along a held step is affine iff its midpoint is the mean of its ends
    rng = np.random.default_rng(3)
    for model in KIND_MODELS:
        dt = 0.01
        affine = np.ones(model.n, dtype=bool)
        for _ in range(5):
            x0, u = rng.normal(size=model.n), float(rng.normal() * model.input_max)
            x1 = trajectory(model, x0, u, dt)
            xm = trajectory(model, x0, u, dt / 2)
            scale = np.abs(np.concatenate([x0, x1])).max() + abs(u) * dt
            affine &= np.abs(xm - (x0 + x1) / 2) <= 1e-12 * scale
        np.testing.assert_array_equal(model.affine_states(), affine, err_msg=model.kind)


# -- the exact step loss -------------------------------------------------------------------------

POWERS = [PowerModel.table1(), PowerModel(0.0, 0.3, -0.7, 0.02), PowerModel(1.0, 0.0, 0.0, 1.0),
          PowerModel(0.0, 1.0, 0.0, 0.0), PowerModel(0.0, 0.0, 1.0, 0.0)]


@pytest.mark.parametrize("model", KIND_MODELS, ids=IDS)
@pytest.mark.parametrize("dt", [1e-3, 0.02])
def test_step_cost_is_the_integral_of_the_power(model, dt):
    rng = np.random.default_rng(11)
    n_z = 4
    x0s = rng.normal(size=(n_z, model.n))
    us = rng.normal(size=n_z) * model.input_max

    def va(t: float) -> tuple[np.ndarray, np.ndarray]:
        ad, bd = zoh_expm(model.A, model.B, t)
        xs = x0s @ ad.T + np.outer(us, bd)
        a = us if model.acceleration is None else xs[:, model.acceleration]
        return xs[:, model.velocity], a

    def integrand(t: float) -> np.ndarray:  # (power, z) at once: one expm per node
        v, a = va(t)
        return np.array([p.c1 * v * v + p.c2 * a * v + p.c3 * a * a for p in POWERS])

    exact, _err = quad_vec(integrand, 0.0, dt, epsabs=0.0, epsrel=1e-13, norm="max")
    samples = [va(t) for t in np.linspace(0.0, dt, 9)]
    v_pk = np.max([np.abs(v) for v, _ in samples], axis=0)
    a_pk = np.max([np.abs(a) for _, a in samples], axis=0)
    for i, power in enumerate(POWERS):
        q = model.step_cost(power, dt)
        np.testing.assert_array_equal(q, q.T)
        z = np.column_stack([x0s, us])
        got = np.einsum("ki,ij,kj->k", z, q, z)
        # scale: the size of the three terms, so that a cancelling c2 term is judged fairly
        scale = dt * (power.c1 * v_pk**2 + abs(power.c2) * a_pk * v_pk + power.c3 * a_pk**2)
        # achieved ≤ 3e-15·scale
        assert np.all(np.abs(got - exact[i]) <= 1e-13 * scale), (power, got - exact[i], scale)


def _gauss_legendre_loss(power: PowerModel, v0: float, a0: float, j: float, dt: float) -> float:
    """Loss of a held jerk ``j`` (0: held acceleration) from ``(v0, a0)``: a(t) linear, v(t)
    quadratic, the integrand of degree 4, so 3 Gauss-Legendre nodes are exact."""
    nodes, weights = np.polynomial.legendre.leggauss(3)
    t = (nodes + 1.0) * dt / 2.0
    a = a0 + j * t
    v = v0 + a0 * t + j * t * t / 2.0
    return float(np.sum(weights * dt / 2.0 * (power.c1 * v * v + power.c2 * a * v
                                              + power.c3 * a * a)))


@given(v0=st.floats(-3, 3), u=st.floats(-30, 30), y0=st.floats(-2, 2),
       dt=st.floats(1e-4, 0.1))
def test_rigid_step_cost_is_gauss_legendre_and_powermodel_loss(v0, u, y0, dt):
    model = AxisModel.rigid()
    for power in POWERS[:2]:
        z = np.array([y0, v0, u])
        got = z @ model.step_cost(power, dt) @ z
        gl = _gauss_legendre_loss(power, v0, u, 0.0, dt)
        ref = power.loss(np.array([u]), dt, v0)
        scale = dt * (power.c1 * (abs(v0) + abs(u) * dt) ** 2 + abs(power.c2) * abs(u)
                      * (abs(v0) + abs(u) * dt) + power.c3 * u * u) + 1e-300
        assert abs(got - gl) <= 1e-12 * scale
        assert abs(got - ref) <= 1e-12 * scale


@given(v0=st.floats(-3, 3), a0=st.floats(-30, 30), j=st.floats(-2000, 2000),
       y0=st.floats(-2, 2), dt=st.floats(1e-4, 0.05))
def test_jerk_step_cost_is_gauss_legendre(v0, a0, j, y0, dt):
    model = AxisModel.jerk_limited()
    power = PowerModel(0.0, 0.3, -0.7, 0.02)
    z = np.array([y0, v0, a0, j])
    got = z @ model.step_cost(power, dt) @ z
    gl = _gauss_legendre_loss(power, v0, a0, j, dt)
    a_pk = abs(a0) + abs(j) * dt
    v_pk = abs(v0) + abs(a0) * dt + abs(j) * dt * dt
    scale = dt * (power.c1 * v_pk**2 + abs(power.c2) * a_pk * v_pk + power.c3 * a_pk**2) + 1e-300
    assert abs(got - gl) <= 1e-11 * scale


def test_step_cost_ignores_c0_and_is_linear_in_the_coefficients():
    model = AxisModel.two_mass()
    dt = 0.01
    parts = [model.step_cost(PowerModel(0.0, *c), dt) for c in np.eye(3)]
    p = PowerModel(5.0, 0.081, 0.062, 0.005)
    np.testing.assert_allclose(model.step_cost(p, dt),
                               0.081 * parts[0] + 0.062 * parts[1] + 0.005 * parts[2],
                               rtol=0, atol=1e-15)


# -- the two-mass model --------------------------------------------------------------------------


@pytest.mark.parametrize(("f", "zeta", "s"), [(8.0, 0.02, 0.3), (35.0, 0.4, 0.8),
                                              (2.0, 0.0, 0.05), (40.0, 0.5, 0.5)])
def test_two_mass_modes_are_analytic(f, zeta, s):
    model = AxisModel.two_mass(10.0, 3.0, 1.0, f, zeta, s)
    a, b = model.A, model.B
    w = 2 * math.pi * f
    # characteristic polynomial s²(s² + 2ζω s + ω²) at a few points (det avoids the
    # ill-conditioned double zero of eig)
    for z in (0.3 + 0.1j, -2.0, 1j * w, w * (0.5 - 0.2j)):
        want = z * z * (z * z + 2 * zeta * w * z + w * w)
        m = z * np.eye(4) - a
        got = np.linalg.det(m)
        hadamard = float(np.prod(np.linalg.norm(m, axis=1)))  # the scale of det's rounding
        assert abs(got - want) <= 1e-13 * hadamard
    lam = np.linalg.eigvals(a)
    lam = lam[np.argsort(np.abs(lam))]
    osc = -zeta * w + 1j * w * math.sqrt(1 - zeta * zeta)
    assert np.all(np.abs(lam[:2]) <= 1e-6 * w)  # the double zero (a rigid-body Jordan block)
    np.testing.assert_allclose(sorted(lam[2:], key=lambda c: c.imag), [osc.conjugate(), osc],
                               rtol=1e-9)
    # the centre of mass is a double integrator: m_m ẍ_m + m_l ẍ_l = u for every state
    mm, ml = 1 - s, s
    np.testing.assert_allclose(mm * a[1] + ml * a[3], 0.0, atol=1e-12 * w * w)
    assert mm * b[1] + ml * b[3] == pytest.approx(1.0, rel=1e-15)
    # the deflection δ = y_l − y_m: δ̈ = −ω² δ − 2ζω δ̇ − u/m_m
    dd = a[3] - a[1]
    np.testing.assert_allclose(dd, [w * w, 2 * zeta * w, -w * w, -2 * zeta * w],
                               rtol=1e-12, atol=1e-12)
    assert b[3] - b[1] == pytest.approx(-1 / mm, rel=1e-15)
    assert model.position == 2 and model.motor_position == 0 and model.velocity == 1


# -- rest, glide, settled ------------------------------------------------------------------------


@pytest.mark.parametrize("model", KIND_MODELS, ids=IDS)
def test_rest_and_glide(model):
    a = model.A
    r, d = model.rest, model.glide
    assert r[model.position] == 1.0
    scale = float(np.abs(a).max())  # r from an SVD: A r = 0 to rounding of |A| (achieved 1e-14)
    np.testing.assert_allclose(a @ r, 0.0, atol=1e-13 * scale)
    np.testing.assert_allclose(a @ d, r, atol=1e-13 * scale)
    # rest and glide of the integrator chains and the two masses are the rigid-body motion
    want_r = {"rigid": [1, 0], "jerk_limited": [1, 0, 0], "two_mass": [1, 0, 1, 0]}[model.kind]
    want_d = {"rigid": [0, 1], "jerk_limited": [0, 1, 0], "two_mass": [0, 1, 0, 1]}[model.kind]
    np.testing.assert_allclose(r, want_r, rtol=0, atol=1e-13)  # null_space rounds
    np.testing.assert_allclose(d, want_d, rtol=0, atol=1e-13)
    # a glide with no input moves rigidly: x(t) = (y + v t)·r + v·d
    x0 = model.state(0.4, -1.3)
    x1 = trajectory(model, x0, 0.0, 0.25)
    np.testing.assert_allclose(x1, model.state(0.4 - 1.3 * 0.25, -1.3), atol=1e-12)
    np.testing.assert_allclose(model.step(x0, 0.0, 0.25), x1, atol=1e-12)
    np.testing.assert_array_equal(model.rest_state(0.7), 0.7 * r)
    assert model.settled(model.rest_state(0.7), 0.7, 1e-9)
    off = model.rest_state(0.7)
    off[-1] += 2e-6
    assert not model.settled(off, 0.7, 1e-6)
    assert model.settled(off, 0.7, 3e-6)


def test_min_time_bound_is_the_rigid_time():
    ax = Axis(30.0, 3.0, 1.9)
    for model in KIND_MODELS[:1] + KIND_MODELS[2:3] + KIND_MODELS[4:5]:
        for y, v, tgt in ((0.0, 0.0, 1.0), (0.5, 2.0, -1.0), (-1.0, -3.0, 1.5)):
            assert model.min_time_bound(model.state(y, v), tgt) == pytest.approx(
                ax.min_time(y, v, tgt), rel=1e-12)


# -- errors --------------------------------------------------------------------------------------

GOOD: dict[str, Any] = {"states": ["y", "v"], "position": 0, "velocity": 1, "state_max": [0.5, 1.0],
        "input_max": 10.0}


@pytest.mark.parametrize(("a", "b", "kw", "match"), [
    ([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0, 1.0], {}, r"^a must be a square"),
    ([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0, 2.0], {}, r"^b must have shape \(2,\)"),
    ([[0.0, 1.0], [0.0, 0.0]], [[0.0, 1.0]], {}, r"^b must have shape"),
    ([[0.0, np.nan], [0.0, 0.0]], [0.0, 1.0], {}, r"^a and b must hold finite"),
    ([[0.0, 1.0], [0.0, 0.0]], [np.nan, 1.0], {}, r"^a and b must hold finite"),
    ([[0.0, 1.0], [0.0, 0.0]], [np.inf, 1.0], {}, r"^a and b must hold finite"),
    ([[0.0, 1.0], [0.0, 0.0]], [1.0, 0.0], {}, r"^\(a, b\) must be controllable"),
    ([[0.0, 0.0], [0.0, -1.0]], [0.0, 1.0], {}, r"^\(a, b\) must be controllable"),
    ([[-1.0, 0.0], [0.0, -2.0]], [1.0, 1.0], {}, r"^a must have exactly one rest direction"),
    ([[0.0, 0.0], [0.0, -1.0]], [1.0, 1.0], {"position": 1},
     r"^a must have exactly one rest direction"),
    ([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], {"states": ["y"]}, r"^states must name"),
    ([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], {"state_max": [1.0]}, r"^state_max must"),
    ([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], {"state_max": [1.0, -1.0]}, r"^state_max must"),
    ([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], {"state_max": [1.0, np.nan]}, r"^state_max must"),
    ([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], {"position": 2}, r"position"),
    ([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], {"input_max": 0.0}, r"input_max"),
])
def test_from_matrices_errors_name_the_argument(a, b, kw, match):
    with pytest.raises(ValueError, match=match):
        AxisModel.from_matrices(a, b, **{**GOOD, **kw})


def test_from_matrices_accepts_the_rigid_pair_and_equals_its_dynamics():
    m = AxisModel.from_matrices([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], **GOOD)
    np.testing.assert_array_equal(m.discrete(0.01)[0], AxisModel.rigid().discrete(0.01)[0])
    np.testing.assert_array_equal(m.discrete(0.01)[1], AxisModel.rigid().discrete(0.01)[1])
    assert m.kind == "matrices" and not m.is_rigid


@pytest.mark.parametrize(("kind", "bad", "match"), [
    ("rigid", {"amax": 0.0}, "amax"),
    ("jerk_limited", {"jmax": -1.0}, "jmax"),
    ("two_mass", {"frequency_hz": 0.0}, "frequency_hz"),
    ("two_mass", {"frequency_hz": 2000.0}, "frequency_hz"),
    ("two_mass", {"damping": -0.1}, "damping"),
    ("two_mass", {"load_share": 1.0}, "load_share"),
    ("two_mass", {"load_share": 0.0}, "load_share"),
])
def test_constructor_errors_name_the_parameter(kind, bad, match):
    with pytest.raises(ValueError, match=match):
        getattr(AxisModel, kind)(**bad)


# -- files ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("model", KIND_MODELS + [
    AxisModel.from_matrices([[0.0, 1.0, 0.0], [0.0, -3.0, 2.0], [0.0, 0.0, -50.0]],
                            [0.0, 0.0, 50.0], states=("y", "v", "i"), position=0, velocity=1,
                            state_max=[1.0, 2.0, np.inf], input_max=10.0)], ids=[*IDS, "mat"])
def test_to_dict_round_trip(model, tmp_path):
    d = model.to_dict()
    assert d["kind"] == model.kind
    back = AxisModel.from_dict(d)
    assert back == model
    text = json.dumps(d)
    assert AxisModel.from_dict(json.loads(text)) == model
    path = tmp_path / "axis.json"
    path.write_text(text, encoding="utf-8")
    assert AxisModel.load(path) == model
    np.testing.assert_array_equal(AxisModel.load(path).discrete(0.01)[0], model.discrete(0.01)[0])


def test_issue_file_forms_load():
    jl = AxisModel.from_dict({"kind": "jerk_limited", "amax": 30, "vmax": 3, "ymax": 1.9,
                              "jmax": 2000})
    assert jl == AxisModel.jerk_limited(30.0, 3.0, 1.9, 2000.0)
    tm = AxisModel.from_dict({"kind": "two_mass", "amax": 30, "vmax": 3, "ymax": 1.9,
                              "frequency_hz": 8, "damping": 0.02, "load_share": 0.3})
    assert tm == AxisModel.two_mass(30.0, 3.0, 1.9, 8.0, 0.02, 0.3)


@pytest.mark.parametrize(("data", "match"), [
    ({"kind": "flexible"}, r"^model: 'kind' must be one of"),
    ({}, r"^model: 'kind' must be one of"),
    ([1, 2], r"^model: expected a JSON object"),
    ("rigid", r"^model: expected a JSON object"),
    ({"kind": "rigid", "amax": 30, "jmax": 2000}, r"^model: .*jmax"),
    ({"kind": "jerk_limited", "speed": 3}, r"^model: .*speed"),
    ({"kind": "rigid", "amax": "fast"}, r"^model: .*amax"),
    ({"kind": "rigid", "amax": None}, r"^model: .*amax"),
    ({"kind": "rigid", "amax": True}, r"^model: .*amax"),
    ({"kind": "two_mass", "load_share": [0.3]}, r"^model: .*load_share"),
    ({"kind": "matrices", "a": [[0, 1], [0, 0]]}, r"^model: "),
    ({"kind": "matrices", "a": "eye", "b": [0, 1], "states": ["y", "v"], "position": 0,
      "velocity": 1, "state_max": [1, 1], "input_max": 1}, r"^model: "),
])
def test_bad_dicts_raise_value_error(data, match):
    with pytest.raises(ValueError, match=match):
        AxisModel.from_dict(data)


def test_bad_files_raise_value_error(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text("{not json", encoding="utf-8")
    with pytest.raises(ValueError, match="is not JSON"):
        AxisModel.load(p)
    with pytest.raises(ValueError, match=r"model file .*missing\.json' does not exist"):
        AxisModel.load(tmp_path / "missing.json")
    p.write_text('{"kind": "rigid", "vmax": -3}', encoding="utf-8")
    with pytest.raises(ValueError, match=r"^model file .*vmax"):
        AxisModel.load(p)


# regression (found by this test, now fixed): issue 11 asks for AxisModel 'exported from
#  eomotion'; `from eomotion import AxisModel` raises ImportError
def test_axis_model_is_exported_from_the_package():
    import eomotion

    assert eomotion.AxisModel is AxisModel
