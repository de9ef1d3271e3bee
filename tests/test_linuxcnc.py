"""The LinuxCNC HAL component of an export: built with ``halcompile``, its demo run by
``halrun`` in user space, the sampled pos-cmd against the Python generator's.

Needs Debian's ``linuxcnc-uspace`` and ``linuxcnc-uspace-dev`` and root (``halcompile
--install`` writes LinuxCNC's modules folder, the only one ``rtapi_app`` loads from); skipped
without them, unless ``EOMOTION_REQUIRE_TOOLS`` is set and this is root (``.ci/run`` sets it
after installing them)."""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from eomotion.export import export
from eomotion.export._linuxcnc import DEMO_COMMANDS, read_samples, reference
from eomotion.generators.registry import GeneratorSpec

MODULES = Path("/usr/lib/linuxcnc/modules")
READY = (all(shutil.which(t) for t in ("halcompile", "halrun", "halsampler", "halstreamer"))
         and MODULES.is_dir() and os.access(MODULES, os.W_OK))
pytestmark = pytest.mark.skipif(
    not READY and not (os.environ.get("EOMOTION_REQUIRE_TOOLS") and os.geteuid() == 0),
    reason="needs linuxcnc-uspace(-dev) and a writable LinuxCNC modules folder (root)")


@pytest.fixture(scope="module")
def daqp_src() -> str:
    from eomotion.export import _daqp

    return str(_daqp.find_sources().src.parent)


def _run(cmd: list[str], cwd: Path, env: dict[str, str] | None = None) -> str:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=300,
                          env=env, check=False)
    assert proc.returncode == 0, (cmd, proc.stdout[-2000:], proc.stderr[-2000:])
    return proc.stdout


def _demo(tmp_path: Path, daqp_src: str, gen: str, precision: str = "double"
          ) -> tuple[dict[str, list[float]], Path]:
    """Export ``gen`` with ``--linuxcnc`` (and built, for ``Compiled``), build its component
    under a name of this test's own (installed, then removed), run the demo; its samples and
    the export."""
    out = export(GeneratorSpec(gen), tmp_path / gen, precision=precision, daqp_src=daqp_src,
                 linuxcnc=True, build=True)
    hal = out / "linuxcnc"
    name = f"eomotion_{gen}"
    mine = f"eomt{os.getpid()}_{gen}"  # never a module of somebody else's
    comp = (hal / f"{name}.comp").read_text().replace(f"component {name} ", f"component {mine} ")
    (hal / f"{mine}.comp").write_text(comp)
    demo = (hal / "demo.hal").read_text()
    assert f"loadrt {name}\n" in demo
    demo = demo.replace(f"loadrt {name}\n", f"loadrt {mine}\n").replace(
        name.replace("_", "-") + ".0", mine.replace("_", "-") + ".0")
    (hal / "demo_test.hal").write_text(demo)
    env = dict(os.environ)
    if os.geteuid() == 0:  # rtapi_app refuses root without a user to fall back to
        env["RTAPI_UID"] = "65534"
        fifo = tmp_path / "rtapi"
        fifo.mkdir()
        env["RTAPI_FIFO_PATH"] = str(fifo / "fifo")
        for p in (tmp_path, *tmp_path.rglob("*")):
            p.chmod(0o777 if p.is_dir() else 0o666)
    try:
        _run(["halcompile", "--install", f"{mine}.comp"], hal)
        _run(["halrun", "-f", "demo_test.hal"], hal, env)
    finally:
        (MODULES / f"{mine}.so").unlink(missing_ok=True)
    return read_samples((hal / "samples.txt").read_text()), out


@pytest.fixture
def open_tmp():
    """A scratch folder that the user rtapi_app falls back to (nobody) can enter: pytest's
    own are private to root."""
    folder = Path(tempfile.mkdtemp(prefix="eomotion-hal-"))
    folder.chmod(0o777)
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def test_the_hal_component_steps_as_the_python_generator(open_tmp, daqp_src):
    """EOMPC (double) in a 1 ms thread: every period's pos-cmd within 1e-9 m of the Python
    generator's motion (the component follows its steps of 10 ms with the acceleration
    held), the same statuses (LATE where the demo's deadline cannot be met), the simulated
    axis following."""
    gen = GeneratorSpec("eompc").build()
    got, _ = _demo(open_tmp, daqp_src, "eompc")
    want = reference(gen)
    assert len(got["pos"]) == len(want["pos"]) == 5000
    dy = np.abs(np.array(got["pos"]) - np.array(want["pos"]))
    assert dy.max() <= 1e-9, (dy.max(), int(dy.argmax()))  # the bound
    assert dy.max() <= 1e-11  # what is achieved (5e-13 m): a regression guard
    assert got["status"] == want["status"]
    assert {0, 1, 2} <= set(got["status"])  # moving, settled and LATE all seen
    # every command's target reached, then held
    for (t0, target, _), (t1, _, _) in itertools.pairwise(DEMO_COMMANDS):
        if t1 - t0 > 1.0:
            assert abs(got["pos"][round(t1 * 1000) - 1] - target) <= 1e-3
    # vel-cmd is the derivative of pos-cmd (6 decimals printed)
    v = np.array(got["vel"])
    assert np.abs(np.diff(np.array(got["pos"])) / 1e-3 - 0.5 * (v[1:] + v[:-1])).max() <= 1e-5
    # the PID on the double integrator follows within 2 mm
    assert np.abs(np.array(got["axis"]) - np.array(got["pos"])).max() <= 2e-3


def test_the_single_precision_component_is_its_generator_and_rests_when_settled(open_tmp,
                                                                                 daqp_src):
    """Single precision (no heap): every period's pos-cmd is the single-precision library's
    own motion (its setpoint at each step's end) to float rounding — the component is
    compiled by halcompile's flags, the library by the export's CMake (DAQP's
    ``-fassociative-math``, ``-fsingle-precision-constant``): 3.1e-8 m here — and once settled
    pos-cmd stays exactly where the generator is (no drift from a float velocity left
    over)."""
    from eomotion.export import Compiled

    got, out = _demo(open_tmp, daqp_src, "eompc", "single")
    with Compiled(out) as c:
        want = reference(c)
    dy = np.abs(np.array(got["pos"]) - np.array(want["pos"]))
    assert dy.max() <= 1e-6, (dy.max(), int(dy.argmax()))  # the single-precision bound
    assert dy.max() <= 3e-7  # ten times what is achieved: a regression guard
    # (a status decided at a knife edge may differ: one step here, late in one, fallback in
    # the other, with the same motion)
    assert sum(a != b for a, b in zip(got["status"], want["status"], strict=True)) <= 30
    settled = [k for k in range(1000, 1200) if got["status"][k] == 1]  # the 0.8 m target
    assert len(settled) > 100
    assert len({got["pos"][k] for k in settled}) == 1 and {got["vel"][k] for k in settled} <= {
        0.0, -0.0}
