"""A single-precision export on an emulated Cortex-M4F (QEMU's mps2-an386): the firmware's
setpoints against the same export built for this host, and its instruction counts.

Needs Debian's ``gcc-arm-none-eabi``, ``libnewlib-arm-none-eabi`` and ``qemu-system-arm``;
skipped without them unless ``EOMOTION_REQUIRE_TOOLS`` is set (``.ci/run`` sets it after
installing them)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from eomotion import Axis
from eomotion.analysis import benchmark
from eomotion.export import Compiled, export
from eomotion.export.compiled import STATUSES
from eomotion.export.emulate import emulate, missing_tools
from eomotion.generators.registry import GeneratorSpec

pytestmark = pytest.mark.skipif(
    bool(missing_tools()) and not os.environ.get("EOMOTION_REQUIRE_TOOLS"),
    reason="needs gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm")


@pytest.fixture(scope="module")
def daqp_src() -> str:
    from eomotion.export import _daqp

    return str(_daqp.find_sources().src.parent)


def _moves(dt: float, picks: tuple[int, ...]):
    """Standard moves of the benchmark (by index), stepped as ``benchmark.time_generator``
    steps them: the target switches at half the steps, the time to go counts down."""
    cases = benchmark.standard_moves(Axis())
    for i in picks:
        y0, v0, target, deadline, after = cases[i]
        steps = int(round(max(deadline, 0.5) / dt))
        yield y0, v0, [(target if k < steps // 2 else after, max(deadline - k * dt, 0.0))
                       for k in range(steps)]


def _host(folder, moves):
    c = Compiled(folder)
    rows = []
    for y0, v0, cmds in moves:
        c.reset(y0, v0)
        for target, ttg in cmds:
            sp = c.step(target, ttg)
            rows.append((sp.y, sp.v, sp.a, STATUSES.index(sp.status), c.last_iterations,
                         c.last_setups))
    return np.array(rows)


@pytest.mark.parametrize("gen,picks", [
    ("eompc", (0, 13, 27, 28, 31, 32)),  # rest, moving start, infeasible, jumps late
    pytest.param("peos", (0, 13, 27), marks=pytest.mark.slow),  # (bench_m4 runs it too)
])
def test_the_emulated_m4_steps_as_the_host_single_precision_build(tmp_path, daqp_src, gen,
                                                                  picks):
    out = export(GeneratorSpec(gen), tmp_path / gen, precision="single", daqp_src=daqp_src,
                 build=True)
    dt = Compiled(out).dt
    moves = list(_moves(dt, picks))
    m4 = emulate(out, moves, work=tmp_path / "fw")
    host = _host(out, moves)
    assert len(m4["y"]) == len(host) == sum(len(c) for _, _, c in moves)
    assert np.abs(m4["y"] - host[:, 0]).max() <= 1e-6  # the figure
    # what is achieved: the same floats (IEEE single, no fused multiply-add on either side)
    for j, name in enumerate(("y", "v", "a", "status", "iterations", "setups")):
        assert np.array_equal(m4[name], host[:, j]), name
    ins = m4["instructions"]
    assert (ins > 0).all() and np.isfinite(ins).all()
    if gen == "peos":  # a law and a table lookup: a few hundred instructions
        assert 200 <= np.median(ins) <= 2_000
    else:  # a QP condensed on the target and solved: around a million
        assert 2e5 <= np.median(ins) <= 5e6
