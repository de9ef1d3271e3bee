"""The accepted limits: every generator works at every corner of them, and nothing outside.

``eomotion.core.axis.check_limits`` (and the models' own ranges) accept â, v̂, ŷ in their ranges
with ``v̂/â`` at most 10 s and ``ŷ/v̂`` at most 20 s; a jerk ramp ``â/ĵ`` of 1e-4 to 0.2 s;
two-mass modes of 2 to 40 Hz. At every corner of that region (the vertices of the polytope
it is in log space, computed here from the ranges), every generator of
:data:`eomotion.generators.NAMES` that plans on the kind of model is built and driven through
rest-to-rest moves across the whole stroke and re-targets (with and without a deadline);
every setpoint must be finite and keep the limits (relative 1e-9, as ``test_contract.py``),
and every move must report SETTLED within

``time_to_go + 2·T + 3 s``,

with ``T`` the rigid axis' time-optimal time of the command from the state where it is given,
plus the jerk ramps ``2â/ĵ`` or a two-mass mode's period ``1/f``. (The 3 s: PTOS's 2 mm linear
zone at the least â, 0.01 m/s², has ``ω = √(2αâ/y_l)`` = 3.1 rad/s and needs ``ωt`` = 8.1,
2.6 s, to bring an error of 2 mm to its settling tolerance 1e-5 m critically damped.)

The default run drives a few corners; ``-m slow`` runs every corner and Hypothesis moves at
log-uniform limits inside the region.
"""

from __future__ import annotations

import itertools
import json
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from eomotion.cli.app import main
from eomotion.core import axis as ax_mod
from eomotion.core import models as md
from eomotion.core.axis import Axis, check_limits, min_time
from eomotion.core.models import AxisModel
from eomotion.generators import NAMES, Status, build
from eomotion.generators.peos.tables import PEOSTables
from eomotion.generators.registry import info

REL = 1e-9
SETTLE_EXTRA = 3.0
DEFAULT_TABLES = PEOSTables.default()


# -- the region and its corners ---------------------------------------------------------------

def _rigid_region() -> list[tuple[tuple[float, float, float], float, float]]:
    """The accepted rigid limits as half-spaces of (log â, log v̂, log ŷ): (normal, lo, hi)."""
    return [((1, 0, 0), *ax_mod.AMAX_RANGE), ((0, 1, 0), *ax_mod.VMAX_RANGE),
            ((0, 0, 1), *ax_mod.YMAX_RANGE),
            ((-1, 1, 0), 0.0, ax_mod.TIME_TO_SPEED_MAX),  # v̂/â
            ((0, -1, 1), 0.0, ax_mod.TIME_AT_SPEED_MAX)]  # ŷ/v̂


def rigid_corners() -> list[tuple[float, float, float]]:
    """Every vertex of the accepted region in log space: where three of its planes meet."""
    planes = [(np.array(c, float), math.log10(b)) for c, lo, hi in _rigid_region()
              for b in (lo, hi) if b > 0.0]
    out = set()
    for trio in itertools.combinations(planes, 3):
        m = np.array([p[0] for p in trio])
        if abs(np.linalg.det(m)) < 1e-9:
            continue
        x = np.linalg.solve(m, np.array([p[1] for p in trio]))
        a, v, y = (float(10.0 ** c) for c in x)
        try:
            # a hair inside: the vertex itself is accepted up to the last bit of the powers
            check_limits(*_inside(a, v, y))
        except ValueError:
            continue
        out.add(tuple(float(f"{c:.12g}") for c in _inside(a, v, y)))
    return sorted(out)


def _inside(a: float, v: float, y: float) -> tuple[float, float, float]:
    """Nudge a vertex by 1e-12 relative into the region (it lies on up to three bounds)."""
    lo_a, hi_a = ax_mod.AMAX_RANGE
    lo_v, hi_v = ax_mod.VMAX_RANGE
    lo_y, hi_y = ax_mod.YMAX_RANGE
    e = 1e-12
    a = min(max(a, lo_a * (1 + e)), hi_a * (1 - e))
    v = min(max(v, lo_v * (1 + e)), hi_v * (1 - e), a * ax_mod.TIME_TO_SPEED_MAX * (1 - e))
    y = min(max(y, lo_y * (1 + e)), hi_y * (1 - e), v * ax_mod.TIME_AT_SPEED_MAX * (1 - e))
    return a, v, y


def jerk_corners() -> list[tuple[float, float, float, float]]:
    """Rigid corners × the ramp's ends."""
    out = set()
    for (a, v, y), ramp in itertools.product(rigid_corners(), ax_mod.JERK_RAMP_RANGE):
        ramp = min(max(ramp, ax_mod.JERK_RAMP_RANGE[0] * (1 + 1e-12)),
                   ax_mod.JERK_RAMP_RANGE[1] * (1 - 1e-12))
        out.add((a, v, y, a / ramp))
    return sorted(out)


def two_mass_corners() -> list[tuple[float, float, float, float, float, float]]:
    """Every corner of (frequency, damping, load share) that the region holds, each on the
    longest stroke (of 0.8 m, halved until one is accepted) with â up to 20 m/s² (lowered to
    the spring's deflection cap) and v̂ up to 2 m/s; a corner none of them fits is left out."""
    out = []
    for f, z, s in itertools.product(md.FREQUENCY_RANGE, md.DAMPING_RANGE,
                                     md.LOAD_SHARE_RANGE):
        w = 2 * math.pi * f
        y = 0.8
        while y >= ax_mod.YMAX_RANGE[0]:
            a = min(20.0, md.DEFLECTION_MAX * y * w * w * (1 - s) * (1 - 1e-9))
            v = min(2.0, a * ax_mod.TIME_TO_SPEED_MAX * (1 - 1e-9))
            try:
                AxisModel.two_mass(a, v, y, f, z, s)
            except ValueError:
                y /= 2.0
                continue
            out.append((a, v, y, f, z, s))
            break
    return out


# -- driving a generator ----------------------------------------------------------------------

def _tables_for(axis: Axis) -> PEOSTables:
    """PEOS tables of the shipped shape with limits inside ``axis`` (the shipped values are
    those of the paper's axis, scaled)."""
    a = DEFAULT_TABLES.amax / float(DEFAULT_TABLES.amax.max()) * axis.amax
    v = DEFAULT_TABLES.vmax / float(DEFAULT_TABLES.vmax.max()) * axis.vmax
    return PEOSTables(DEFAULT_TABLES.t_grid, DEFAULT_TABLES.y_grid, a, v,
                      v_grid=DEFAULT_TABLES.v_grid)


def _names_for(model: AxisModel) -> list[str]:
    if model.is_rigid:
        return list(NAMES)
    if model.kind == "jerk_limited":
        return ["tompc", "eompc", "ruckig", "ruckig-jit"]
    return ["tompc", "eompc"]


def _extra(model: AxisModel) -> float:
    if model.kind == "jerk_limited":
        return 2.0 * model.amax / model.jmax
    if model.kind == "two_mass":
        return 1.0 / dict(model.params)["frequency_hz"]
    return 0.0


def drive(name: str, model: AxisModel) -> list[int]:
    """Build ``name`` on ``model`` and run its moves; returns the steps each took to settle."""
    axis = model.axis()
    kw = {"tables": _tables_for(axis)} if info(name).takes("tables") and axis != Axis() else {}
    gen = build(name, model, **kw)
    dt, y = gen.dt, model.ymax
    box = np.asarray(model.state_max)
    # (reset to, first target for 30 ms or None, target, time to go)
    moves = [(-y, None, y, None), (None, None, -y, None), (0.0, 0.5 * y, -0.7 * y, None),
             (-0.5 * y, None, 0.5 * y, 0.5), (None, -y, 0.9 * y, 0.3)]
    taken = []
    for start, first, target, ttg in moves:
        if start is not None:
            gen.reset(start, 0.0)
        if first is not None:
            for _ in range(3):
                _check(name, model, box, gen.step(first, None))
        sp = None
        state = (gen._y, gen._v) if hasattr(gen, "_y") else (0.0, 0.0)
        yy, vv = state
        vv = max(-axis.vmax, min(axis.vmax, vv))
        t_min = axis.min_time(yy, vv, target) + abs(vv) / axis.amax
        bound = math.ceil(((ttg or 0.0) + 2.0 * (t_min + _extra(model)) + SETTLE_EXTRA) / dt)
        k = 0
        while k < bound:
            sp = gen.step(target, None if ttg is None else max(ttg - k * dt, 0.0))
            _check(name, model, box, sp)
            if k == 0 and not getattr(gen, "guard", True):
                # the published PEOS holds looked-up limits, nothing guarding them: it may
                # be late by design; its own limits say how long it takes
                a_l, v_l = gen.limits
                t_slow, y_s, v_s = 0.0, yy, vv
                if abs(vv) > v_l:  # slowed to the looked-up v̂ first, travelling on
                    t_slow = (abs(vv) - v_l) / a_l
                    y_s += math.copysign((abs(vv) + v_l) / 2.0 * t_slow, vv)
                    v_s = math.copysign(v_l, vv)
                t_own = t_slow + min_time(a_l, v_l, y_s, v_s, target)
                bound = max(bound, math.ceil((2.0 * t_own + SETTLE_EXTRA) / dt))
            if sp.status is Status.SETTLED:
                taken.append(k + 1)
                break
            k += 1
        assert sp is not None and sp.status is Status.SETTLED, (
            name, model, start, first, target, ttg, "not SETTLED within", bound, "steps", sp)
        assert abs(sp.y - target) <= 1e-5 + 1e-9 * y, (name, sp.y, target)
    return taken


def _check(name: str, model: AxisModel, box: np.ndarray, sp) -> None:
    values = [sp.y, sp.v, sp.a, sp.u, *sp.state]
    assert all(math.isfinite(x) for x in values), (name, model, sp)
    assert abs(sp.a) <= model.amax * (1 + REL), (name, model, sp)
    assert abs(sp.v) <= model.vmax * (1 + REL) or (model.kind == "two_mass"), (name, sp)
    assert abs(sp.y) <= model.ymax * (1 + REL), (name, model, sp)
    if sp.state:
        assert np.all(np.abs(np.asarray(sp.state)) <= box * (1 + REL)), (name, model, sp)
        assert abs(sp.u) <= model.input_max * (1 + REL), (name, model, sp)


# -- the corners: a few by default, every one with -m slow --------------------------------------

DEFAULT_RIGID = [(1e3 * (1 - 1e-12), 10.0 * (1 - 1e-12), 1e-3 * (1 + 1e-12)),  # 1000 g-ish, 1 mm
                 (0.01 * (1 + 1e-12), 0.001 * (1 + 1e-12), 0.001 * (1 + 1e-12))]  # slowest


@pytest.mark.parametrize("limits", DEFAULT_RIGID, ids=lambda c: "a{:g}-v{:g}-y{:g}".format(*c))
@pytest.mark.parametrize("name", NAMES)
def test_every_generator_works_at_rigid_corners(name, limits):
    drive(name, AxisModel.rigid(*limits))


def test_the_default_corners_are_corners():
    corners = rigid_corners()
    for c in DEFAULT_RIGID:
        assert any(np.allclose(c, k, rtol=1e-9) for k in corners), c


@pytest.mark.parametrize("name", ["tompc", "ruckig"])
def test_a_model_corner_works(name):
    a, v, y, j = max(jerk_corners(), key=lambda c: c[3])  # the stiffest jerk, top â
    drive(name, AxisModel.jerk_limited(a, v, y, j))


@pytest.mark.parametrize("name", ["tompc", "eompc"])
def test_a_model_corner_beyond_the_horizon_works(name):
    # the shortest stroke time above the MPCs' 2 s horizon: crossed by the fallback's approach
    beyond = [c for c in jerk_corners() if ax_mod.min_time(c[0], c[1], -c[2], 0.0, c[2]) > 2.0]
    a, v, y, j = min(beyond, key=lambda c: ax_mod.min_time(c[0], c[1], -c[2], 0.0, c[2]))
    drive(name, AxisModel.jerk_limited(a, v, y, j))


@pytest.mark.slow
@pytest.mark.parametrize("limits", rigid_corners(), ids=lambda c: "a{:g}-v{:g}-y{:g}".format(*c))
def test_every_generator_works_at_every_rigid_corner(limits):
    for name in NAMES:
        drive(name, AxisModel.rigid(*limits))


@pytest.mark.slow
@pytest.mark.parametrize("limits", jerk_corners(),
                         ids=lambda c: "a{:g}-v{:g}-y{:.3g}-j{:g}".format(*c))
def test_every_generator_works_at_every_jerk_corner(limits):
    model = AxisModel.jerk_limited(*limits)
    for name in _names_for(model):
        drive(name, model)


@pytest.mark.slow
@pytest.mark.parametrize("params", two_mass_corners(),
                         ids=lambda c: f"a{c[0]:.3g}-f{c[3]:g}-z{c[4]:g}-s{c[5]:g}")
def test_the_mpcs_work_at_every_two_mass_corner(params):
    model = AxisModel.two_mass(*params)
    for name in _names_for(model):
        drive(name, model)


_log = st.floats(0.0, 1.0)


@pytest.mark.slow
@settings(max_examples=int(os.environ.get("EOMOTION_LIMIT_CASES", 30)), deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(fa=_log, fv=_log, fy=_log, name=st.sampled_from(NAMES))
def test_every_generator_works_at_log_uniform_limits(fa, fv, fy, name):
    def lerp(r, f):
        return 10.0 ** (math.log10(r[0]) + f * (math.log10(r[1]) - math.log10(r[0])))

    limits = (lerp(ax_mod.AMAX_RANGE, fa), lerp(ax_mod.VMAX_RANGE, fv),
              lerp(ax_mod.YMAX_RANGE, fy))
    try:
        check_limits(*limits)
    except ValueError:
        assume(False)
    drive(name, AxisModel.rigid(*limits))


# -- outside: one ValueError naming the field, its value and the range -------------------------

OUTSIDE = [
    ({"amax": 1e-2 / 1.001}, "amax must be in [0.01, 1000] m/s²"),
    ({"amax": 1e3 * 1.001}, "amax must be in [0.01, 1000] m/s²"),
    ({"vmax": 1e-3 / 1.001, "ymax": 1e-3}, "vmax must be in [0.001, 10] m/s"),
    ({"vmax": 10 * 1.001}, "vmax must be in [0.001, 10] m/s"),
    ({"ymax": 1e-3 / 1.001}, "ymax must be in [0.001, 100] m"),
    ({"ymax": 100 * 1.001, "vmax": 10}, "ymax must be in [0.001, 100] m"),
    ({"amax": 0.1, "vmax": 1.001}, "vmax/amax (the time from rest to full speed) must be at "
                                   "most 10 s"),
    ({"vmax": 0.1, "ymax": 2.001}, "ymax/vmax (the time to cross half the stroke at full "
                                   "speed) must be at most 20 s"),
]


@pytest.mark.parametrize("kw,message", OUTSIDE)
@pytest.mark.parametrize("make", [Axis, AxisModel.rigid, AxisModel.jerk_limited,
                                  AxisModel.two_mass], ids=["Axis", "rigid", "jerk", "two_mass"])
def test_limits_just_outside_are_refused_by_name(make, kw, message):
    with pytest.raises(ValueError) as info:
        make(**kw)
    text = str(info.value)
    assert text.startswith(message), text
    assert "\n" not in text
    field = message.split(" ")[0].split("/")[0]
    assert repr(kw[field]) in text or f"{kw[field]:g}" in text, text


@pytest.mark.parametrize("kw,message", [
    ({"jmax": 30 / 0.2 / 1.001}, "jmax must be in [150, 300000] m/s³ for amax 30 m/s²"),
    ({"jmax": 30 / 1e-4 * 1.001}, "jmax must be in [150, 300000] m/s³ for amax 30 m/s²"),
    ({"jmax": 1e-300}, "jmax must be in [150, 300000]"),
])
def test_jerk_limits_just_outside_are_refused_by_name(kw, message):
    with pytest.raises(ValueError, match="^" + message.replace("[", r"\[").replace("]", r"\]")):
        AxisModel.jerk_limited(**kw)


@pytest.mark.parametrize("kw,message", [
    ({"frequency_hz": 2.0 / 1.001}, "frequency_hz must be in [2, 40] Hz"),
    ({"frequency_hz": 40.0 * 1.001}, "frequency_hz must be in [2, 40] Hz"),
    ({"damping": 0.5 * 1.001}, "damping must be in [0, 0.5]"),
    ({"damping": -1e-9}, "damping must be in [0, 0.5]"),
    ({"load_share": 0.05 / 1.001}, "load_share must be in [0.05, 0.95]"),
    ({"load_share": 0.95 * 1.001}, "load_share must be in [0.05, 0.95]"),
    ({"frequency_hz": 2.0, "load_share": 0.5, "ymax": 0.5},  # 30/(4π²·4·0.5) = 0.38 > 0.05
     r"amax/\(\(2π·frequency_hz\)²·\(1 − load_share\)\) \(the spring's deflection"),
])
def test_two_mass_limits_just_outside_are_refused_by_name(kw, message):
    with pytest.raises(ValueError, match="^" + message.replace("[", r"\[").replace("]", r"\]")
                       if "(" not in message else "^" + message):
        AxisModel.two_mass(**kw)


def test_a_users_model_is_held_to_the_same_ranges():
    rigid = {"states": ["y", "v"], "position": 0, "velocity": 1}
    a, b = [[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0]
    AxisModel.from_matrices(a, b, state_max=[0.5, 1.0], input_max=10.0, **rigid)
    with pytest.raises(ValueError, match=r"^input_max must be in \[0.01, 1000\] m/s², got"):
        AxisModel.from_matrices(a, b, state_max=[0.5, 1.0], input_max=1e300, **rigid)
    with pytest.raises(ValueError, match=r"^state_max\[0\] must be in \[0.001, 100\] m"):
        AxisModel.from_matrices(a, b, state_max=[1e-300, 1.0], input_max=10.0, **rigid)
    with pytest.raises(ValueError, match=r"^a must have eigenvalues of at most"):
        AxisModel.from_matrices([[0.0, 1.0], [0.0, -300.0]], b, state_max=[0.5, 1.0],
                                input_max=10.0, **rigid)
    with pytest.raises(ValueError, match=r"^input_max must be in \[150, 300000\] m/s³"):
        AxisModel.from_matrices([[0, 1, 0], [0, 0, 1], [0, 0, 0]], [0, 0, 1],
                                states=["y", "v", "a"], position=0, velocity=1, acceleration=2,
                                state_max=[0.5, 1.0, 30.0], input_max=1e-300)


def test_from_dict_names_the_file_and_the_field():
    with pytest.raises(ValueError, match=r"^m\.json: amax must be in \[0.01, 1000\]"):
        AxisModel.from_dict({"kind": "rigid", "amax": 1e300, "vmax": 1e300, "ymax": 1e300},
                            source="m.json")


# -- the reproducers --------------------------------------------------------------------

@pytest.mark.parametrize("name", NAMES)
def test_huge_limits_are_refused_before_any_generator_sees_them(name):
    """Issue 19.5: ``build("tompc"|"ruckig", Axis(1e300, 1e300, 1e300))`` raised
    ZeroDivisionError, PTOS and PEOS stayed MOVING for ever on that axis."""
    with pytest.raises(ValueError, match=r"^amax must be in \[0.01, 1000\] m/s², got 1e\+300"):
        build(name, Axis(1e300, 1e300, 1e300))


def test_ruckigs_own_jerk_limit_is_held_to_the_ramp_range():
    with pytest.raises(ValueError, match=r"^jmax must be in \[150, 300000\] m/s³"):
        build("ruckig", AxisModel.jerk_limited(30.0, 3.0, 1.9, 1e-300))
    build("ruckig", AxisModel.jerk_limited(30.0, 3.0, 1.9, 2000.0))
    with pytest.raises(ValueError, match="jmax: the jerk limit is the model's"):
        build("ruckig", Axis(), jmax=2000.0)  # carried by the model only


@pytest.mark.parametrize("argv,needles", [
    (["move", "--axis", "{huge}", "--to", "1"], ["--axis", "amax must be in [0.01, 1000]",
                                                 "1e+300"]),
    (["move", "--generator", "tompc", "--jmax", "1e-300", "--to", "0.5"],
     ["--jmax must be in [150, 300000]", "1e-300"]),
    (["move", "--generator", "ruckig", "--jmax", "1e-300", "--to", "0.5"],
     ["--jmax must be in [150, 300000]", "1e-300"]),
    (["move", "--amax", "0.1", "--vmax", "2", "--to", "0.5"], ["vmax/amax", "at most 10 s"]),
])
def test_the_cli_refuses_out_of_range_limits_in_one_line(tmp_path, capsys, argv, needles):
    huge = tmp_path / "huge.json"
    huge.write_text(json.dumps({"kind": "rigid", "amax": 1e300, "vmax": 1e300, "ymax": 1e300}))
    code = main([str(huge) if a == "{huge}" else a for a in argv])
    out, err = capsys.readouterr()
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("eomotion: error: "), err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert "please report" not in lines[0] and "Singular" not in lines[0]


# -- the sample time --------------------------------------------------------------------------

def test_ptos_refuses_a_period_its_linear_zone_is_unstable_at():
    """``PTOS(Axis(), dt=0.01)`` rang for ever (never SETTLED in 20 s toward 0.5 m): its 2 mm
    linear zone has ω = 169 rad/s, ω·dt = 1.69 > 1 sampled at 10 ms."""
    from eomotion.generators.peos.law import PEOS
    from eomotion.generators.ptos import PTOS, linear_zone_radius

    for make in (PTOS, PEOS):
        with pytest.raises(ValueError, match=r"^dt: PTOS's linear zone .* every 0.01 s is "
                                             r"unstable at amax 30 m/s²"):
            make(Axis(), dt=0.01)
        make(Axis(), dt=0.005)
        make(Axis(amax=1000.0))  # the top of the range at the default 1 ms: modulus 0.93
    # the oracle: ξ = 1 puts a double pole where ω·dt = 1 makes the modulus 1
    omega = math.sqrt(2 * 0.95 * 30.0 / 0.002)
    law = PTOS(Axis()).law
    assert linear_zone_radius(law, 0.999 / omega) < 1.0 < linear_zone_radius(law, 1.001 / omega)
    gen = PTOS(Axis(), dt=0.9 / omega)
    gen.reset(0.0)
    assert any(gen.step(0.5).status is Status.SETTLED for _ in range(20_000))


def test_the_band_rule_on_arrays_is_the_scalar_rule_to_the_bit():
    """The limits rule's steps 1-2 (``band_input``) on a batch (the PEOS tuner) equal the
    rule on each float (the generators), bit for bit, and keep the limits they can keep."""
    from eomotion.generators.base import band_input

    rng = np.random.default_rng(7)
    n, dt = 20000, 0.01
    a = rng.uniform(0.5, 60.0, n)
    vm = rng.uniform(0.1, 4.0, n)
    v = rng.uniform(-6.0, 6.0, n)  # a third above the band: the lowered-v̂ case
    u = rng.uniform(-100.0, 100.0, n)
    u[:50] = a[:50]  # on the limit
    batch = band_input(u, v, a, vm, dt)
    one = np.array([band_input(float(ui), float(vi), float(ai), float(vmi), dt)
                    for ui, vi, ai, vmi in zip(u, v, a, vm, strict=True)])
    assert batch.tobytes() == one.tobytes()
    assert np.all(np.abs(one) <= a)
    inside = np.abs(v) <= vm
    v1 = v + one * dt
    back = np.abs(v) - vm <= a * dt * (1 - 1e-9)  # the band is within reach of one step
    assert np.all(np.abs(v1[back]) <= vm[back] * (1 + 1e-12))
    far = np.abs(v) - vm > a * dt * (1 + 1e-9)  # brought back at â, never faster
    assert far.sum() > 1000
    assert np.array_equal(one[far], np.where(v[far] > 0.0, -a[far], a[far]))
    kept = inside & (np.abs(u) <= a) & (np.abs(v + u * dt) <= vm)
    assert np.array_equal(one[kept], u[kept])  # an input that keeps the limits is kept
