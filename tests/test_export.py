"""The embedded export: the folder it writes, what it refuses, DAQP's sources, and the built C
against the Python generator it was exported from.

The build tests configure and build each export once per session (CMake + the system C
compiler, which CI has: a missing one fails, it does not skip). In the default run: PTOS and
EOMPC in double precision (setpoints equal the Python generator's within 1e-9 on seeded random
moves with changing targets and deadlines), EOMPC in single precision (no heap at all, within
0.1 mm of double at the deadlines); PEOS and TOMPC are marked slow.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import tarfile
from pathlib import Path

import numpy as np
import pytest

from eomotion.cli.app import main
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel
from eomotion.export import GENERATORS, MANIFEST, _daqp, build_export, export, read_record
from eomotion.export._data import FIELDS
from eomotion.generators import GeneratorSpec
from eomotion.generators.base import stop_distance, stoppable
from eomotion.loop.sim import simulate

C_DIR = Path(__file__).parents[1] / "src" / "eomotion" / "export" / "c"
TOL = 1e-9


@pytest.fixture(scope="session")
def daqp_src() -> str:
    """DAQP's sources of the installed version, as an export finds them by itself (the
    environment variable, the cache, or pip download once)."""
    return str(_daqp.find_sources().src.parent)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _files(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}


# -- the folder --------------------------------------------------------------------------------

@pytest.mark.parametrize("name", GENERATORS)
def test_the_folder_holds_what_the_record_lists(tmp_path, daqp_src, name):
    out = export(GeneratorSpec(name), tmp_path / name, daqp_src=daqp_src)
    record = read_record(out)
    assert _files(out) == set(record["files"]) | {MANIFEST}
    assert record["kind"] == "eomotion-export" and record["version"] == 2
    assert record["generator"] == name and record["precision"] == "double"
    assert record["spec"] == GeneratorSpec(name).to_dict()
    assert record["daqp"] == _daqp.installed_version()
    for f in C_DIR.iterdir():  # the runtime, unchanged
        if not f.name.endswith(".in"):
            assert (out / "src" / f.name).read_bytes() == f.read_bytes()
    assert {f"daqp/src/{s}.c" for s in _daqp.SOURCES} <= set(record["files"])
    assert "daqp/LICENSE" in record["files"]
    header = (out / "include" / f"eomotion_{name}.h").read_text()
    assert "@" not in re.sub(r"/\*.*?\*/", "", header, flags=re.S)
    assert f"#define EOMOTION_{name.upper()}_STATE_BYTES {record['state_bytes']}" in header
    config = (out / "src" / "eomotion_config.h").read_text()
    macros = dict(re.findall(r"^#define (\w+(?:\(x\))?) (.*?)(?: /\*.*)?$", config, re.M))
    assert macros == {
        "EOMOTION_GENERATOR": f"EO_GEN_{name.upper()}", "EO_NAME(x)": f"eomotion_{name}_##x",
        "EO_DATA_NAME": f"eomotion_{name}_data", "EO_PUBLIC_HEADER": f'"eomotion_{name}.h"',
        "EO_STATE_TYPE": f"eomotion_{name}", "EO_SETPOINT": f"eomotion_{name}_setpoint",
        "EO_INFO": f"eomotion_{name}_info",
        "EO_STATE_BYTES": f"EOMOTION_{name.upper()}_STATE_BYTES",
        "EOMOTION_ARENA_BYTES": str(record["arena_bytes"]),
        "EOMOTION_CONDENSE_ON_TARGET": "0", "EOMOTION_SINGLE": "0",
        "EOMOTION_N_MAX": str(max(record["n_max"], 1)), "EOMOTION_MODEL": "0",
        "EOMOTION_MODEL_N": "1", "EOMOTION_ROWS_MAX": "1", "EOMOTION_N_SUB": "1"}
    cmake = (out / "CMakeLists.txt").read_text()
    assert all(f"daqp/src/{s}.c" in cmake for s in _daqp.SOURCES)
    assert "DAQP_SINGLE_PRECISION" not in cmake and "-fassociative-math" in cmake
    assert f"OUTPUT_NAME eomotion_{name}" in cmake
    readme = (out / "README.md").read_text()
    assert f"eomotion_{name}_step" in readme and "cmake -S" in readme


def test_single_precision_condenses_on_the_target(tmp_path, daqp_src):
    out = export(GeneratorSpec("eompc"), tmp_path / "e", precision="single", daqp_src=daqp_src)
    config = (out / "src" / "eomotion_config.h").read_text()
    assert "#define EOMOTION_SINGLE 1" in config
    assert "#define EOMOTION_CONDENSE_ON_TARGET 1" in config
    assert read_record(out)["arena_bytes"] > 0
    assert "typedef float eomotion_eompc_real;" in (out / "include/eomotion_eompc.h").read_text()
    cmake = (out / "CMakeLists.txt").read_text()
    assert "DAQP_SINGLE_PRECISION" in cmake and "src/eomotion_arena.h" in cmake


def test_the_data_is_the_generators_own_numbers(tmp_path, daqp_src):
    """Every number of the data file reads back to the Python generator's, to the bit."""
    power = PowerModel(0.1, 0.05, 0.02, 0.011)
    axis = AxisModel.rigid(20.0, 2.5, 1.2)
    gen = GeneratorSpec("eompc", axis, power=power).build()
    out = export(GeneratorSpec("eompc", axis, power=power), tmp_path / "e", daqp_src=daqp_src)
    text = (out / "src" / "eomotion_eompc_data.c").read_text()
    fields = dict(re.findall(r"^\s+\.(\w+) = ([^,]+),$", text, re.M))
    assert [f for f, _ in FIELDS] == list(fields)  # every field, in the struct's order
    law = gen._fallback
    for key, want in (("dt", gen.dt), ("amax", 20.0), ("vmax", 2.5), ("ymax", 1.2),
                      ("settle_tol", gen.settle_tol), ("y_l", law.y_l), ("xi", law.xi),
                      ("alpha", law.alpha), ("c1", 0.05), ("c3", 0.011)):
        assert float(fields[key]) == want, key
    horizons = gen.blocking.horizons()
    assert int(fields["n_horizons"]) == len(horizons)
    assert int(fields["n_max"]) == max(h.size for h in horizons)
    blocks = re.search(r"eo_eompc_blocks\[\d+\] = \{(.*?)\};", text, re.S).group(1)
    assert [int(b) for b in blocks.replace(",", " ").split()] == \
        [int(b) for h in horizons for b in h]
    assert fields["t_grid"] == "NULL" and fields["guard"] == "0"

    peos = GeneratorSpec("peos").build()
    out = export(GeneratorSpec("peos"), tmp_path / "p", daqp_src=daqp_src)
    text = (out / "src" / "eomotion_peos_data.c").read_text()
    a_tab = re.search(r"eo_peos_a_tab\[\d+\] = \{(.*?)\};", text, re.S).group(1)
    values = np.array([float(x) for x in a_tab.replace(",", " ").split()])
    assert np.array_equal(values, peos.tables.amax.ravel())  # row-major, exact
    fields = dict(re.findall(r"^\s+\.(\w+) = ([^,]+),$", text, re.M))
    assert int(fields["nv"]) == (0 if peos.tables.v_grid is None else peos.tables.v_grid.size)
    assert float(fields["retarget_tol"]) == peos.retarget_tol
    assert int(fields["guard"]) == 1 and int(fields["brake_floor"]) == 1


def test_the_data_fields_are_the_runtime_headers():
    """The writer's field list is ``eo_data`` of ``eomotion_rt.h``, in order."""
    text = (C_DIR / "eomotion_rt.h").read_text()
    body = re.search(r"typedef struct \{([^{}]*)\} eo_data;", text).group(1)
    body = re.sub(r"/\*.*?\*/", "", body, flags=re.S)
    names = []
    for decl in body.split(";"):
        decl = decl.strip()
        if decl:
            names += [n.strip().lstrip("*") for n in decl.split(None, 2)[-1].split(",")] \
                if decl.startswith("const") else [n.strip().lstrip("*") for n in
                                                  decl.split(None, 1)[1].split(",")]
    assert names == [f for f, _ in FIELDS]


# -- what it refuses, and never loses --------------------------------------------------------

@pytest.mark.parametrize("spec,needle", [
    (GeneratorSpec("ruckig"), "ptos, peos, tompc, eompc"),
    (GeneratorSpec("tompc", backend="qpoases"), "backend"),
])
def test_a_generator_it_cannot_write_is_refused(tmp_path, spec, needle):
    with pytest.raises(ValueError, match=needle) as exc:
        export(spec, tmp_path / "x")
    assert str(exc.value).startswith("spec")
    assert list(tmp_path.iterdir()) == []


def test_bad_arguments_name_themselves(tmp_path, daqp_src):
    with pytest.raises(ValueError, match="precision must be one of double, single"):
        export(GeneratorSpec("ptos"), tmp_path / "x", precision="half")
    with pytest.raises(TypeError, match="spec"):
        export("ptos", tmp_path / "x")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="force"):
        export(GeneratorSpec("ptos"), tmp_path / "x", force=1)  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []


def test_an_existing_folder_is_refused_and_force_replaces_only_an_export(tmp_path, daqp_src):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    for force in (False, True):  # not an export: refused even with force
        with pytest.raises(ValueError, match="not an eomotion export" if force else "exists"):
            export(GeneratorSpec("ptos"), mine, daqp_src=daqp_src, force=force)
    assert _files(mine) == {"notes.txt"}

    out = export(GeneratorSpec("ptos"), tmp_path / "e", daqp_src=daqp_src)
    before = {f: (out / f).read_bytes() for f in _files(out)}
    with pytest.raises(ValueError, match=r"exists already.*force=True"):
        export(GeneratorSpec("eompc"), out, daqp_src=daqp_src)
    assert {f: (out / f).read_bytes() for f in _files(out)} == before
    # what the earlier export did not write is kept: a build folder, a file of the user's
    (out / "build").mkdir()
    (out / "build" / "libeomotion_ptos.a").write_bytes(b"lib")
    (out / "src" / "main.c").write_text("int main(void) { return 0; }\n")
    export(GeneratorSpec("eompc"), out, daqp_src=daqp_src, force=True)
    record = read_record(out)
    assert record["generator"] == "eompc"
    assert _files(out) == set(record["files"]) | {MANIFEST, "build/libeomotion_ptos.a",
                                                   "src/main.c"}
    assert not (out / "src" / "eomotion_ptos_data.c").exists()  # the earlier export's own
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    # a file of the user's where the new export would write: refused, nothing changed
    (out / "include" / "eomotion_tompc.h").write_text("mine")
    before = {f: (out / f).read_bytes() for f in _files(out)}
    with pytest.raises(ValueError, match=r"eomotion_tompc\.h"):
        export(GeneratorSpec("tompc"), out, daqp_src=daqp_src, force=True)
    assert {f: (out / f).read_bytes() for f in _files(out)} == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_bad_daqp_source_leaves_nothing(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    for bad, needle in ((empty, "holds no DAQP C sources"),
                        (tmp_path / "missing", "does not exist")):
        with pytest.raises(ValueError, match=needle) as exc:
            export(GeneratorSpec("eompc"), tmp_path / "out", daqp_src=bad)
        msg = str(exc.value)
        assert "\n" not in msg and "--daqp-src" in msg and "pip download" in msg
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]


def test_daqp_not_found_says_how_to_point_at_it(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv(_daqp.ENV, raising=False)
    calls = []

    def offline(version, cache):
        calls.append(version)
        return "pip download failed: no network"

    monkeypatch.setattr(_daqp, "_download", offline)
    version = _daqp.installed_version()
    with pytest.raises(ValueError) as exc:
        export(GeneratorSpec("ptos"), tmp_path / "out")
    msg = str(exc.value)
    assert calls == [version]  # tried once
    assert "\n" not in msg and "no network" in msg and "--daqp-src" in msg
    assert f"pip download --no-deps --no-binary daqp daqp=={version}" in msg
    assert not (tmp_path / "out").exists()


def test_daqp_sources_of_another_version_are_refused(tmp_path, daqp_src):
    version = _daqp.installed_version()
    other = tmp_path / "daqp-0.0.1"
    shutil.copytree(Path(daqp_src), other / "csrc")
    (other / "PKG-INFO").write_text("Metadata-Version: 2.1\nName: daqp\nVersion: 0.0.1\n")
    with pytest.raises(ValueError, match=f"holds DAQP 0.0.1, the installed daqp is {version}"):
        export(GeneratorSpec("ptos"), tmp_path / "out", daqp_src=other)
    (tmp_path / "daqp-0.0.1.tar.gz").write_bytes(b"")
    with pytest.raises(ValueError, match=r"is DAQP 0\.0\.1"):
        export(GeneratorSpec("ptos"), tmp_path / "out", daqp_src=tmp_path / "daqp-0.0.1.tar.gz")
    assert not (tmp_path / "out").exists()


def test_a_source_tarball_is_unpacked_into_the_cache(tmp_path, daqp_src, monkeypatch):
    """``pip download``'s folder (the tarball in it) works, and fills the cache."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    version = _daqp.installed_version()
    downloads = tmp_path / "downloads"
    downloads.mkdir()
    with tarfile.open(downloads / f"daqp-{version}.tar.gz", "w:gz") as tar:
        tar.add(daqp_src, arcname=f"daqp-{version}/csrc")
        info = tmp_path / "PKG-INFO"
        info.write_text(f"Metadata-Version: 2.1\nName: daqp\nVersion: {version}\n")
        tar.add(info, arcname=f"daqp-{version}/PKG-INFO")
    out = export(GeneratorSpec("ptos"), tmp_path / "out", daqp_src=downloads)
    assert (tmp_path / "cache" / "eomotion" / f"daqp-{version}" / "csrc" / "src" /
            "daqp.c").is_file()
    monkeypatch.setattr(_daqp, "_download", lambda *a: pytest.fail("the cache was not used"))
    assert "cache" in _daqp.find_sources().origin
    assert (out / "daqp" / "src" / "daqp.c").is_file()


# -- the command line --------------------------------------------------------------------------

def test_cli_export_prints_what_it_wrote(capsys, tmp_path, daqp_src):
    code, out, err = run(capsys, "export", "--generator", "PTOS", "--out", str(tmp_path / "p"),
                         "--daqp-src", daqp_src, "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["generator"] == "ptos" and data["build_s"] is None
    assert set(data["files"]) == _files(tmp_path / "p")
    code, out, err = run(capsys, "export", "--generator", "peos", "--out", str(tmp_path / "q"),
                         "--daqp-src", daqp_src)
    assert code == 0 and out.startswith(f"wrote {tmp_path / 'q'} (PEOS") and "cmake -S" in out


@pytest.mark.parametrize("argv,needle", [
    (["--generator", "ruckig"], "--generator"),
    (["--generator", "eompc", "--precision", "half"], "--precision"),
    (["--generator", "eompc", "--daqp-src", "/nonexistent/daqp"], "--daqp-src"),
    (["--generator", "eompc", "--tables", "t.json"], "--tables"),
    (["--generator", "ptos", "--power-model", "p.json"], "--power-model"),
    (["--generator", "ptos", "--axis", "JERK"], "--axis"),
    (["--generator", "eompc", "--axis", "JERK", "--precision", "single"], "--precision"),
    (["--generator", "tompc", "--axis", "JERK", "--linuxcnc"], "--linuxcnc"),
    (["--generator", "eompc", "--axis", "missing.json"], "--axis"),
    (["--generator", "eompc", "--power-model", "ZERO"], "--power-model"),
    (["--generator", "eompc", "--out", "EXISTS"], "--force"),
    (["--generator", "eompc", "--precision", "single", "--setup-cap", "-1"], "--setup-cap"),
    (["--generator", "eompc", "--precision", "single", "--setup-cap", "4294967297"],
     "--setup-cap"),
    (["--generator", "eompc", "--setup-cap", "1"], "--setup-cap"),
    (["--generator", "ptos", "--precision", "single", "--setup-cap", "1"], "--setup-cap"),
])
def test_cli_export_bad_input_is_one_line_and_exit_2(capsys, tmp_path, daqp_src, argv, needle):
    jerk = tmp_path / "jerk.json"
    jerk.write_text(json.dumps(AxisModel.jerk_limited(30, 3, 1.9, 2000).to_dict()))
    zero = tmp_path / "zero.json"
    zero.write_text(json.dumps(PowerModel(0.1, 0.0, 0.0, 0.0).to_dict()))
    (tmp_path / "exists").mkdir()
    argv = [{"JERK": str(jerk), "ZERO": str(zero), "EXISTS": str(tmp_path / "exists")}.get(a, a)
            for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    if "--daqp-src" not in argv:
        argv += ["--daqp-src", daqp_src]
    code, out, err = run(capsys, "export", *argv)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and needle in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_compiled_name_in_the_registry_and_cli(capsys, tmp_path, daqp_src):
    out = export(GeneratorSpec("eompc", AxisModel.rigid(20, 2, 1.5)), tmp_path / "e",
                 daqp_src=daqp_src)
    spec = GeneratorSpec(f"compiled:{out}")
    assert spec.name == "compiled" and spec.library == str(out.resolve())
    assert spec.axis == AxisModel.rigid(20, 2, 1.5) and spec.label == "EOMPC-C"
    assert GeneratorSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    assert "library" not in GeneratorSpec("eompc").to_dict()
    with pytest.raises(ValueError, match=r"is not built.*cmake -S"):
        spec.build()
    with pytest.raises(ValueError, match=r"power.*fixed in its export"):
        GeneratorSpec(f"compiled:{out}", power=PowerModel.table1())
    with pytest.raises(ValueError, match="axis"):
        GeneratorSpec(f"compiled:{out}", AxisModel.rigid(10, 1, 1))
    with pytest.raises(ValueError, match="not an eomotion export"):
        GeneratorSpec(f"compiled:{tmp_path}")
    for argv, needle in (([f"compiled:{out}", "--to", "1"], "cmake --build"),
                         ([f"compiled:{out}", "--to", "1", "--amax", "3"], "--amax"),
                         ([f"compiled:{tmp_path / 'none'}", "--to", "1"], "not an eomotion"),
                         (["compiled:", "--to", "1"], "--generator")):
        code, o, err = run(capsys, "move", "--generator", *argv)
        assert code == 2 and o == "" and len(err.strip().splitlines()) == 1 and needle in err
    code, o, err = run(capsys, "rally", "--generators", f"EOMPC,compiled:{out}", "--hits", "1",
                       "--out", str(tmp_path / "r"))
    assert code == 2 and "cmake --build" in err and not (tmp_path / "r").exists()


# -- built: the C against the Python ----------------------------------------------------------

_BUILT: dict[tuple[str, str], Path] = {}


@pytest.fixture(scope="module")
def built(tmp_path_factory, daqp_src):
    """``built(name, precision)``: the export, built (once per session)."""
    assert shutil.which("cmake") and (shutil.which("cc") or shutil.which("gcc")), \
        "the build tests need CMake and a C compiler"

    def get(name: str, precision: str = "double") -> Path:
        key = (name, precision)
        if key not in _BUILT:
            out = tmp_path_factory.mktemp("export") / f"{name}-{precision}"
            export(GeneratorSpec(name), out, precision=precision, daqp_src=daqp_src,
                   build=True)
            _BUILT[key] = out
        return _BUILT[key]

    return get


def _random_moves(rng: np.random.Generator, axis, dt: float, n: int):
    """Starts (a third near a stroke end, moving toward it, some unable to stop inside), then
    1-5 commands: a target and a time to go (or none) held for a while; the last one long
    enough to settle."""
    for _ in range(n):
        v0 = float(rng.uniform(-axis.vmax, axis.vmax))
        if rng.integers(3) == 0 and v0 != 0.0:
            room = float(rng.choice([rng.uniform(0, 1.2), 1.0])) * stop_distance(v0, axis.amax,
                                                                                dt)
            y0 = math.copysign(max(0.0, axis.ymax - room), v0)
        else:
            y0 = float(rng.uniform(-axis.ymax, axis.ymax))
        commands = []
        for _ in range(int(rng.integers(1, 6))):
            target = float(rng.uniform(-axis.ymax, axis.ymax))
            ttg = None if rng.integers(3) == 0 else float(rng.uniform(0.0, 2.0))
            commands.append((target, ttg, float(rng.uniform(0.02, 0.6))))
        target, ttg, _ = commands[-1]
        commands[-1] = (target, ttg, (ttg or 0.0) + 1.2)
        yield y0, v0, commands


def _compare(c_gen, py_gen, seed: int, n: int) -> tuple[float, int]:
    """Worst difference of y, v, a over ``n`` random moves, and the moves with steps whose
    statuses differ: those only where the two states, an ulp or so apart, lie on either side of the
    edge of what can stop inside the stroke (a start exactly at it is among the draws)."""
    worst, edges = 0.0, 0
    ax, dt = py_gen.axis, py_gen.dt
    for y0, v0, commands in _random_moves(np.random.default_rng(seed), ax, dt, n):
        c_gen.reset(y0, v0)
        py_gen.reset(y0, v0)
        now_c = now_py = (y0, v0)
        edge = False
        for target, ttg, duration in commands:
            for k in range(max(1, round(duration / dt))):
                left = None if ttg is None else max(ttg - k * dt, 0.0)
                a, b = c_gen.step(target, left), py_gen.step(target, left)
                if a.status is not b.status:
                    assert stoppable(ax, *now_c, dt) != stoppable(ax, *now_py, dt), \
                        (y0, v0, commands, k, a, b)
                    edge = True
                worst = max(worst, abs(a.y - b.y), abs(a.v - b.v), abs(a.a - b.a))
                now_c, now_py = (a.y, a.v), (b.y, b.v)
        edges += edge
    return worst, edges


@pytest.mark.parametrize("name,moves", [
    ("ptos", 25), ("eompc", 40),
    pytest.param("peos", 40, marks=pytest.mark.slow),
    pytest.param("tompc", 40, marks=pytest.mark.slow),
])
def test_compiled_steps_equal_the_python_generator(built, name, moves):
    from eomotion.export import Compiled

    with Compiled(built(name)) as c:
        assert c.info["precision"] == 64 and c.dt == GeneratorSpec(name).build().dt
        worst, edges = _compare(c, GeneratorSpec(name).build(), seed=12, n=moves)
    assert worst <= TOL and edges <= moves // 4  # a sixth of the starts are at the edge
    # the 1e-9 is within 10x of what is achieved on these moves (1.1e-10 for eompc)


@pytest.mark.parametrize("name", ["ptos", "eompc"])
def test_compiled_in_the_loop_and_its_errors_are_the_pythons(built, name):
    from eomotion.export import Compiled

    c, py = Compiled(built(name)), GeneratorSpec(name).build()
    traces = [simulate(g, 0.9, duration=1.2, y0=-0.4, v0=1.0, deadline=0.7) for g in (c, py)]
    for key in ("y_ref", "v_ref", "u_ff", "y", "energy"):
        assert np.max(np.abs(getattr(traces[0], key) - getattr(traces[1], key))) <= TOL, key
    assert list(traces[0].status) == list(traces[1].status)
    for args in (("x", None), (True, None), (5.0, None), (0.5, -1.0), (float("nan"), None),
                 (0.5, float("nan")), (0.5, math.inf), (0.5, "1")):
        with pytest.raises((ValueError, TypeError)) as e_py:
            py.step(*args)
        with pytest.raises((ValueError, TypeError)) as e_c:
            c.step(*args)
        assert type(e_c.value) is type(e_py.value) and str(e_c.value) == str(e_py.value)
    for args in ((9.0, 0.0), (0.0, 9.0), ("0", 0.0)):
        with pytest.raises((ValueError, TypeError)) as e_py:
            py.reset(*args)
        with pytest.raises((ValueError, TypeError)) as e_c:
            c.reset(*args)
        assert type(e_c.value) is type(e_py.value) and str(e_c.value) == str(e_py.value)
    if name == "eompc":
        c.reset(0.0)
        c.step(1.0, 0.8)
        assert c.last_qps >= 1 and c.last_iterations >= 1
    c.close()
    c.close()
    with pytest.raises(ValueError, match="closed"):
        c.step(0.5)


def test_single_precision_within_a_tenth_of_a_millimetre_of_double(built):
    from eomotion.export import Compiled

    single, double = Compiled(built("eompc", "single")), Compiled(built("eompc"))
    assert single.info["precision"] == 32 and single.info["heap"] == 0
    assert 0 < single.info["arena_used"] <= single.info["arena_bytes"]
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(12):
        y0, target = rng.uniform(-1.5, 1.5, 2)
        ttg = float(rng.uniform(0.4, 1.5))
        for g in (single, double):
            g.reset(float(y0))
        for k in range(round(ttg / 0.01)):
            a = single.step(float(target), ttg - k * 0.01)
            b = double.step(float(target), ttg - k * 0.01)
        worst = max(worst, abs(a.y - b.y))
    assert worst <= 1e-4  # the 0.1 mm at every deadline
    assert worst <= 2e-5  # what is achieved (about 1e-6 m): a regression guard


_HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#include "eomotion_@GEN@.h"

static long calls, frees;
void __real_free(void *p);
void __wrap_free(void *p) { if (p != NULL) frees++; __real_free(p); }
void *__real_malloc(size_t n);
void *__real_calloc(size_t n, size_t m);
void *__real_realloc(void *p, size_t n);
void *__wrap_malloc(size_t n) { calls++; return __real_malloc(n); }
void *__wrap_calloc(size_t n, size_t m) { calls++; return __real_calloc(n, m); }
void *__wrap_realloc(void *p, size_t n) { calls++; return __real_realloc(p, n); }

static eomotion_@GEN@ g;

int main(void)
{
    eomotion_@GEN@_setpoint sp;
    long at_init, in_step;
    int k, m, steps = 0;
    const double targets[] = {1.2, -1.5, 0.3, 1.85, -0.2, 0.0};
    const double times[] = {0.8, 1.5, 0.05, INFINITY, 0.6, 2.0};
    if (eomotion_@GEN@_init(&g) != 0) return 2;
    at_init = calls;
    for (m = 0; m < 6; m++) {
        if (m == 3 && eomotion_@GEN@_reset(&g, 1.7, 2.5) != 0) return 3;
        for (k = 0; k < 150; k++, steps++) {
            double ttg = times[m] - 0.01 * k;
            if (eomotion_@GEN@_step(&g, targets[m], ttg > 0 ? ttg : 0, &sp) < 0) return 4;
        }
    }
    if (eomotion_@GEN@_step(&g, NAN, 1.0, &sp) >= 0) return 5;
    in_step = calls - at_init;
    eomotion_@GEN@_free(&g);
    printf("%ld %ld %d %ld\n", at_init, in_step, steps, calls - frees);
    return 0;
}
"""


@pytest.mark.parametrize("precision", ["double", "single"])
def test_no_heap_in_step_and_none_at_all_in_single_precision(built, tmp_path, precision):
    out = built("eompc", precision)
    src = tmp_path / "harness.c"
    src.write_text(_HARNESS.replace("@GEN@", "eompc"))
    exe = tmp_path / "harness"
    cc = shutil.which("cc") or "gcc"
    cmd = [cc, "-std=c99", "-O1", str(src), "-I", str(out / "include"),
           str(out / "build" / "libeomotion_eompc.a"), "-lm", "-o", str(exe),
           "-Wl,--wrap=malloc", "-Wl,--wrap=calloc", "-Wl,--wrap=realloc", "-Wl,--wrap=free"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    res = subprocess.run([str(exe)], capture_output=True, text=True, check=False)
    assert res.returncode == 0, (res.returncode, res.stdout, res.stderr)
    at_init, in_step, steps, unfreed = (int(x) for x in res.stdout.split())
    assert steps == 900 and in_step == 0
    assert unfreed == 0  # free gives back every allocation of init (DAQP's LDP too)
    assert (at_init == 0) if precision == "single" else (at_init > 0)


def test_a_library_older_than_its_export_is_refused(built, tmp_path, daqp_src):
    from eomotion.export import Compiled

    out = tmp_path / "copy"
    shutil.copytree(built("ptos"), out, copy_function=shutil.copy2, symlinks=True)
    Compiled(out).close()
    export(GeneratorSpec("ptos"), out, daqp_src=daqp_src, force=True)  # build/ kept, now stale
    assert (out / "build").is_dir()
    with pytest.raises(ValueError, match="older than the export"):
        Compiled(out)
    os.utime(out / MANIFEST, (0, 0))  # an old record does not make a library right: the C's
    # own numbers are checked against the record's
    record = json.loads((out / MANIFEST).read_text())
    record["dt"] = 0.002
    (out / MANIFEST).write_text(json.dumps(record))
    os.utime(out / MANIFEST, (0, 0))
    with pytest.raises(ValueError, match="does not match its export"):
        Compiled(out)


@pytest.mark.slow
def test_build_failure_is_one_line_with_the_tools_last_words(tmp_path, daqp_src):
    out = export(GeneratorSpec("ptos"), tmp_path / "e", daqp_src=daqp_src)
    (out / "src" / "eomotion_ptos_data.c").write_text("this is not C;\n")
    with pytest.raises(RuntimeError, match="building the ptos export") as exc:
        build_export(out)
    assert "\n" not in str(exc.value) and "eomotion_ptos_data.c" in str(exc.value)


def test_the_command_lines_names_are_the_librarys():
    from eomotion.cli._args import EXPORT_CHOICES

    assert set(EXPORT_CHOICES) == set(GENERATORS)


def test_seed_0_rally_with_the_compiled_eompc_is_the_pythons_table_3_row(built):
    """The rally of Table 3 (seed 0, 84 hits) with the C EOMPC: the Python EOMPC's energy
    within 0.01 kJ, its loss likewise, and the same hits missed."""
    from eomotion.badminton.rally import (
        MISS_TOL,
        RallySettings,
        make_scenario,
        run_generator,
    )
    from eomotion.generators.registry import GeneratorSpec

    settings = RallySettings(seed=0)
    hits = make_scenario(settings)
    py = run_generator(GeneratorSpec("eompc"), hits, settings)
    c = run_generator(GeneratorSpec(f"compiled:{built('eompc', 'double')}"), hits, settings)
    assert abs(c.energy_kJ - py.energy_kJ) <= 0.01, (c.energy_kJ, py.energy_kJ)
    assert abs(c.loss_kJ - py.loss_kJ) <= 0.01
    assert abs(c.energy_kJ - py.energy_kJ) <= 1e-9  # achieved: 1e-13 kJ
    assert len(c.hits) == len(py.hits) == 84
    missed = [[h.error_ref > MISS_TOL for h in run.hits] for run in (c, py)]  # as Table 3 counts
    assert missed[0] == missed[1]


def test_n_max_shapes_the_horizons_and_is_checked(tmp_path, daqp_src, capsys):
    """``n_max`` (``--n-max``): the horizons of the MPC have at most that many blocks, the
    record says so; a generator without horizons or a value out of range is refused in one
    line, and nothing is written."""
    out = export(GeneratorSpec("eompc"), tmp_path / "e30", daqp_src=daqp_src, n_max=30)
    assert read_record(out)["n_max"] == 30
    for bad, needle in ((1, "n_max must be an integer in [2, 200]"), (True, "n_max must"),
                        (201, "n_max must")):
        with pytest.raises(ValueError, match=re.escape(needle)):
            export(GeneratorSpec("eompc"), tmp_path / "bad", daqp_src=daqp_src, n_max=bad)
    with pytest.raises(ValueError, match="only tompc and eompc"):
        export(GeneratorSpec("peos"), tmp_path / "bad", daqp_src=daqp_src, n_max=30)
    assert not (tmp_path / "bad").exists()
    code = main(["export", "--generator", "ptos", "--n-max", "30", "--out",
                 str(tmp_path / "bad"), "--daqp-src", str(daqp_src)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("eomotion: error: --n-max:")
    code = main(["export", "--generator", "eompc", "--n-max", "500", "--out",
                 str(tmp_path / "bad"), "--daqp-src", str(daqp_src)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--n-max must be an integer in [2, 200]" in err[0]
    assert not (tmp_path / "bad").exists()


@pytest.mark.slow
@pytest.mark.parametrize("n_max", [2, 60, 200])
def test_the_arena_holds_the_largest_qp_at_every_n_max(tmp_path, daqp_src, n_max):
    """The arena's size (``_layout.arena_bytes``, a fit to DAQP 0.11's allocations) holds the
    largest QP at the extremes of ``n_max``: init succeeds and reports what it used, and the
    single-precision steps follow the double ones of the same blocking."""
    from eomotion.export import Compiled
    from eomotion.generators.mpc.two_layer import EOMPC, Blocking

    out = export(GeneratorSpec("eompc"), tmp_path / f"e{n_max}", precision="single",
                 daqp_src=daqp_src, n_max=n_max, build=True)
    c = Compiled(out)
    assert 0 < c.info["arena_used"] <= c.info["arena_bytes"]
    py = EOMPC(blocking=Blocking(n_max=n_max, fine=min(5, n_max - 1)))
    c.reset(-0.5)
    py.reset(-0.5)
    for k in range(80):
        a, b = c.step(0.7, 0.8 - 0.01 * k), py.step(0.7, 0.8 - 0.01 * k)
    assert abs(a.y - b.y) <= 1e-4
    assert c.info["arena_used"] <= c.info["arena_bytes"]


def test_another_daqp_minor_version_is_refused_in_one_line(tmp_path, monkeypatch, capsys):
    """The runtime calls DAQP 0.11's C API: another installed minor version is refused before
    anything is written, in one line that says which to install."""
    monkeypatch.setattr(_daqp, "installed_version", lambda: "0.10.2")
    with pytest.raises(ValueError, match=re.escape("daqp 0.10.2 is installed")):
        _daqp.find_sources()
    code = main(["export", "--generator", "ptos", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "pip install 'daqp==0.11.*'" in err[0]
    assert not (tmp_path / "x").exists()


def test_a_single_precision_step_sets_up_at_most_its_cap_and_keeps_every_limit(tmp_path,
                                                                                daqp_src):
    """``setup_cap=1``: no step condenses more than one QP; a step out of set-ups falls back
    as one out of iterations (its plan's rest toward the same target, else the law) and the
    random moves keep |a|, |v|, |y| within the limits and end as near their last target as
    the export without a set-up cap (within 1 mm). The default cap is recorded and reported
    by ``get_info``."""
    from eomotion.export import SETUP_CAP, Compiled

    out = export(GeneratorSpec("eompc"), tmp_path / "s1", precision="single",
                 daqp_src=daqp_src, build=True, setup_cap=1)
    free = export(GeneratorSpec("eompc"), tmp_path / "s0", precision="single",
                  daqp_src=daqp_src, build=True, setup_cap=0)
    c, ref = Compiled(out), Compiled(free)
    assert c.info["setup_cap"] == 1 and read_record(out)["setup_cap"] == 1
    ax, dt = c.axis, c.dt
    capped = 0
    for y0, v0, commands in _random_moves(np.random.default_rng(11), ax, dt, 60):
        c.reset(y0, v0)
        ref.reset(y0, v0)
        inside = stoppable(ax, y0, v0, dt)  # (else it overshoots the stroke whatever it does)
        for target, ttg, duration in commands:
            for k in range(max(1, round(duration / dt))):
                left = None if ttg is None else max(ttg - k * dt, 0.0)
                sp, free_sp = c.step(target, left), ref.step(target, left)
                assert c.last_setups <= 1
                capped += ref.last_setups > 1
                assert abs(sp.a) <= ax.amax * (1 + 1e-6) and abs(sp.v) <= ax.vmax * (1 + 1e-6)
                assert abs(sp.y) <= ax.ymax + 1e-6 or not inside
        assert abs(sp.y - target) <= abs(free_sp.y - target) + 1e-3, (y0, v0, commands)
    assert capped > 0  # steps that needed more than the cap were among these
    default = export(GeneratorSpec("eompc"), tmp_path / "s2", precision="single",
                     daqp_src=daqp_src)
    assert read_record(default)["setup_cap"] == SETUP_CAP
    with pytest.raises(ValueError, match=r"setup_cap must be an integer in \[0, 1000000\], got -1"):
        export(GeneratorSpec("eompc"), tmp_path / "s3", precision="single", daqp_src=daqp_src,
               setup_cap=-1)


def test_single_precision_defaults_to_the_largest_n_max_that_fits_32_kib(tmp_path, daqp_src):
    """The state at the default Nmax and a firmware's reserve fit 32 KiB; one block more does
    not. A double export keeps the blocking's 35; an explicit n_max wins."""
    from eomotion.export import FIRMWARE_RESERVE, RAM_GOAL, _layout, single_n_max

    n = single_n_max("eompc")
    assert n == 30
    assert _layout.state_bytes("eompc", n, "single") + FIRMWARE_RESERVE <= RAM_GOAL
    assert _layout.state_bytes("eompc", n + 1, "single") + FIRMWARE_RESERVE > RAM_GOAL
    single = export(GeneratorSpec("eompc"), tmp_path / "s", precision="single",
                    daqp_src=daqp_src)
    assert read_record(single)["n_max"] == n and read_record(single)["state_bytes"] <= RAM_GOAL
    double = export(GeneratorSpec("eompc"), tmp_path / "d", daqp_src=daqp_src)
    assert read_record(double)["n_max"] == 35
    wide = export(GeneratorSpec("tompc"), tmp_path / "w", precision="single", n_max=35,
                  daqp_src=daqp_src)
    assert read_record(wide)["n_max"] == 35


@pytest.mark.parametrize("kwargs,needle", [
    ({"precision": "single", "setup_cap": 2**32 + 1}, "setup_cap must be an integer in"),
    ({"precision": "single", "setup_cap": True}, "setup_cap must be an integer"),
    ({"precision": "single", "setup_cap": 1.5}, "setup_cap must be an integer"),
    ({"setup_cap": 1}, "only a single-precision export sets QPs up"),
    ({"precision": "single", "setup_cap": 1, "gen": "peos"}, "only tompc and eompc set QPs up"),
    ({"linuxcnc": 1}, "linuxcnc must be"),
])
def test_bad_setup_caps_and_flags_are_refused_before_anything_is_written(tmp_path, daqp_src,
                                                                          kwargs, needle):
    gen = kwargs.pop("gen", "eompc")
    with pytest.raises((ValueError, TypeError), match=needle):
        export(GeneratorSpec(gen), tmp_path / "x", daqp_src=daqp_src, **kwargs)
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("moves,needle", [
    ([(0.0, 0.0, [(math.nan, 1.0)])], "target nan must be finite"),
    ([(0.0, 0.0, [(0.5, -1.0)])], "time to go -1.0 >= 0"),
    ([(0.0, 0.0, [(0.5, -math.inf)])], "time to go -inf >= 0"),
    ([(math.inf, 0.0, [(0.5, None)])], "both must be finite"),
])
def test_emulate_refuses_commands_it_cannot_encode(tmp_path, moves, needle):
    from eomotion.export.emulate import emulate

    with pytest.raises(ValueError, match=needle):
        emulate(tmp_path, moves)


def test_an_export_of_the_former_format_is_refused_but_force_replaces_it(tmp_path, daqp_src):
    """Format 1 had a setpoint without ``setups`` and an info without ``setup_cap``: its
    library would be misread, so its record is refused; ``force`` still replaces it."""
    out = export(GeneratorSpec("ptos"), tmp_path / "p", daqp_src=daqp_src)
    record = json.loads((out / MANIFEST).read_text())
    record["version"] = 1
    (out / MANIFEST).write_text(json.dumps(record))
    with pytest.raises(ValueError, match="has format version 1; this eomotion reads version 2"):
        read_record(out)
    export(GeneratorSpec("ptos"), out, daqp_src=daqp_src, force=True)
    assert read_record(out)["version"] == 2
