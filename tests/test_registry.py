"""The registry as a table: one register call adds a generator everywhere; specs refuse what
their generator does not take; callers ask capabilities, never names; ``compiled`` comes from
the export, which the registry never imports; the jerk limit is the model's."""

from __future__ import annotations

import ast
import json
import math
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from eomotion.analysis.moves import run_move
from eomotion.badminton.rally import RallySettings, make_scenario, run_generator
from eomotion.core.axis import Axis
from eomotion.core.models import KINDS, AxisModel
from eomotion.core.power import PowerModel
from eomotion.generators import registry
from eomotion.generators.mpc.blocking import Blocking
from eomotion.generators.peos.tables import PEOSTables
from eomotion.generators.ptos import PTOS
from eomotion.generators.registry import GeneratorSpec, Option, info, register, which
from eomotion.generators.ruckig_gen import RuckigGenerator
from eomotion.loop.sim import simulate

SRC = Path(__file__).resolve().parents[1] / "src" / "eomotion"
SHIPPED = ("ptos", "peos", "tompc", "eompc", "ruckig", "ruckig-jit", "peos-paper")


def _positive(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ValueError(f"{name} must be a number > 0 [s], got {value!r}")
    return float(value)


@pytest.fixture
def toy():
    """A toy generator, registered by one call: PTOS with its period as an option."""
    register("toy", lambda model, **options: PTOS(model.axis(), **options),
             accepts={"dt": Option(1e-3, _positive, doc="update period [s]")}, deadline=False)
    yield "toy"
    registry.unregister("toy")


def test_one_register_call_makes_a_generator_of_move_and_the_rally(toy):
    assert "toy" in registry.plain_names() and "TOY" in _rally_names()
    # the oracle: PTOS itself, built by hand with the same period
    report, trace = run_move(GeneratorSpec("toy", dt=2e-3), 1.0, with_bound=False,
                             with_optimum=False)
    direct = simulate(PTOS(Axis(), dt=2e-3), 1.0, duration=trace.t[-1])
    assert np.array_equal(trace.y, direct.y) and np.array_equal(trace.energy, direct.energy)
    assert report.to_dict()["generator"] == "toy"
    # the rally's spec path: a spec (pickled as a worker gets it), its label in the run
    settings = RallySettings(hits=2, seed=3)
    hits = make_scenario(settings)
    spec = pickle.loads(pickle.dumps(GeneratorSpec("toy")))
    run = run_generator(spec, hits, settings)
    ptos = run_generator(GeneratorSpec("ptos"), hits, settings)
    assert run.name == "TOY" and run.energy_kJ == ptos.energy_kJ  # the same law, same period
    assert [h.y_robot for h in run.hits] == [h.y_robot for h in ptos.hits]


def _rally_names() -> tuple[str, ...]:
    from eomotion.badminton.play import generator_names

    return generator_names()


def test_options_a_generator_does_not_take_are_refused_by_name(toy):
    with pytest.raises(ValueError, match=r"^power: not an option of PTOS"):
        GeneratorSpec("ptos", power=PowerModel.table1())
    with pytest.raises(ValueError, match=r"^tables: not an option of EOMPC"):
        GeneratorSpec("eompc", tables=PEOSTables.default())
    with pytest.raises(ValueError, match=r"^backend must be one of daqp, qpoases, got 'x'"):
        GeneratorSpec("tompc", backend="x")
    with pytest.raises(ValueError, match=r"^dt must be a number > 0"):
        GeneratorSpec("toy", dt=-1.0)
    with pytest.raises(TypeError, match="power"):
        GeneratorSpec("eompc", power="table1")
    with pytest.raises(ValueError, match=r"^jmax: the jerk limit is the model's"):
        GeneratorSpec("ruckig", jmax=2000.0)
    with pytest.raises(ValueError, match=r"^axis: PTOS plans on rigid models only"):
        GeneratorSpec("ptos", AxisModel.jerk_limited())
    with pytest.raises(ValueError, match="generator must be one of ptos, peos"):
        GeneratorSpec("nope")
    with pytest.raises(ValueError, match=r"unknown_key: not an option of PEOS"):
        GeneratorSpec.from_dict({"name": "peos", "unknown_key": 1})
    with pytest.raises(ValueError, match="adapt needs a generator with a power model"):
        GeneratorSpec("tompc").build(adapt=object())
    assert GeneratorSpec("tompc", backend="daqp") == GeneratorSpec("tompc")  # the default


def test_capabilities_are_what_the_generators_do():
    assert registry.plain_names()[:7] == SHIPPED
    assert which(lambda g: g.adapts) == ("eompc",)
    assert which(lambda g: g.takes("power")) == ("eompc",)
    assert which(lambda g: g.takes("tables")) == ("peos", "peos-paper")
    assert which(lambda g: g.takes("blocking")) == ("tompc", "eompc")
    assert which(lambda g: g.exports) == ("ptos", "peos", "tompc", "eompc")
    # deadline: whether the time to go changes the motion (time-optimal ones ignore it)
    for name in SHIPPED:
        gen_a, gen_b = registry.build(name), registry.build(name)
        a = simulate(gen_a, 1.0, duration=1.6, deadline=1.5)
        b = simulate(gen_b, 1.0, duration=1.6, deadline=None)
        assert info(name).deadline == (not np.array_equal(a.y, b.y)), name
    assert registry.kinds("tompc") == registry.kinds("eompc") == KINDS
    assert info("RUCKIG").label == "RUCKIG" and GeneratorSpec("ruckig-jit").label == "RUCKIG-JIT"


def _old_to_dict(name: str, axis: AxisModel, power=None, tables=None, jmax=math.inf,
                 backend="daqp") -> dict:
    """A spec as the eomotion before the table wrote it (every field, for every generator)."""
    return {"name": name, "axis": axis.to_dict(),
            "power": None if power is None else power.to_dict(),
            "tables": None if tables is None else tables.to_dict(),
            "jmax": None if math.isinf(jmax) else jmax, "backend": backend}


def test_earlier_specs_still_load_and_every_spec_round_trips():
    power = PowerModel(0.1, 0.5, 0.0, 2e-4)
    tables = PEOSTables.default()
    for name in SHIPPED:
        old = json.loads(json.dumps(_old_to_dict(name, AxisModel.rigid(20, 2, 1.5))))
        assert GeneratorSpec.from_dict(old) == GeneratorSpec(name, AxisModel.rigid(20, 2, 1.5))
    assert GeneratorSpec.from_dict(_old_to_dict("eompc", AxisModel.rigid(), power=power,
                                                backend="qpoases")) == \
        GeneratorSpec("eompc", power=power, backend="qpoases")
    peos = GeneratorSpec.from_dict(json.loads(json.dumps(_old_to_dict("peos", AxisModel.rigid(),
                                                                      tables=tables))))
    assert np.array_equal(peos.tables.amax, tables.amax)
    with pytest.raises(ValueError, match="power: not an option of PTOS"):  # never dropped
        GeneratorSpec.from_dict(_old_to_dict("ptos", AxisModel.rigid(), power=power))
    specs = [GeneratorSpec("eompc", AxisModel.two_mass(30, 3, 1.9), power=power,
                           blocking=Blocking(n_max=20, fine=3), ts=0.02),
             GeneratorSpec("tompc", blocking=Blocking(fixed=(1, 2, 4, 8))),
             GeneratorSpec("ruckig-jit", AxisModel.jerk_limited(jmax=900.0))]
    for spec in specs:
        assert GeneratorSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
        assert pickle.loads(pickle.dumps(spec)) == spec


def test_the_jerk_limit_is_the_models_also_for_ruckig():
    """Ruckig's jerk limit was ``spec.jmax`` beside a rigid axis: now it is the model's, and
    an earlier spec's ``jmax`` becomes it; the generator steps exactly as Ruckig built with
    the limit by hand (the oracle)."""
    old = GeneratorSpec.from_dict(_old_to_dict("ruckig", AxisModel.rigid(), jmax=500.0))
    assert old.axis == AxisModel.jerk_limited(30, 3, 1.9, 500.0)
    spec_gen, hand = old.build(), RuckigGenerator(Axis(), jmax=500.0)
    a, b = simulate(spec_gen, 1.0, duration=0.8), simulate(hand, 1.0, duration=0.8)
    assert np.array_equal(a.y, b.y) and np.array_equal(a.u_ff, b.u_ff)
    report, _ = run_move(old, 1.0, with_bound=False, with_optimum=False)
    assert report.to_dict()["limits"]["jmax"] == 500.0
    assert report.to_dict()["axis"]["kind"] == "jerk_limited"
    with pytest.raises(ValueError, match="jmax"):
        GeneratorSpec.from_dict(_old_to_dict("ptos", AxisModel.rigid(), jmax=500.0))


def _run(code: str) -> str:
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_compiled_is_registered_by_the_export_which_the_registry_never_imports():
    out = _run("import sys\n"
               "import eomotion.generators.registry as r\n"
               "print(sorted(m for m in sys.modules if m.startswith('eomotion.export')))\n"
               "print('compiled' in r.names(plugins=False))\n"
               "import eomotion.export\n"
               "print('compiled' in r.names(plugins=False), r.info('compiled:/x').argument)\n")
    assert out.split("\n")[:3] == ["[]", "False", "True library"]
    tree = ast.parse((SRC / "generators" / "registry.py").read_text(encoding="utf-8"))
    imported = [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)] + [
        a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    assert all(m is None or m.split(".")[1] in ("core", "generators") for m in imported
               if m is not None and m.startswith("eomotion")), imported
    pyproject = (SRC.parents[1] / "pyproject.toml").read_text(encoding="utf-8")
    assert '[project.entry-points."eomotion.generators"]\ncompiled = ' \
           '"eomotion.export.compiled"' in pyproject


def test_an_entry_point_is_loaded_when_its_name_is_asked(monkeypatch):
    """A package's generator, declared as an entry point, is found by name (as a worker
    process that unpickles a spec finds it)."""
    import importlib.metadata

    loaded = []

    class EntryPoint:
        name = "toy-plugin"

        def load(self):
            def enter():
                loaded.append(True)
                register("toy-plugin", lambda model: PTOS(model.axis()), deadline=False)
            return enter

    real = importlib.metadata.entry_points
    monkeypatch.setattr(importlib.metadata, "entry_points",
                        lambda group=None: [EntryPoint()] if group == registry.ENTRY_POINTS
                        else real(group=group))
    monkeypatch.setattr(registry, "_PLUGINS_LOADED", False)
    try:
        assert "toy-plugin" not in registry.names(plugins=False)
        assert GeneratorSpec("TOY-PLUGIN").build().dt == 1e-3 and loaded == [True]
        GeneratorSpec("toy-plugin")
        assert loaded == [True]  # loaded once
    finally:
        registry.unregister("toy-plugin")


def _compared_names(path: Path, names: set[str]) -> list[str]:
    """String constants of generator names inside comparisons (``==``, ``in``) of a module."""
    def named(node: ast.AST) -> bool:
        return isinstance(node, ast.Constant) and isinstance(node.value, str) and (
            node.value.lower() in names or node.value.lower().rstrip(":") in names)

    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        parts: list[ast.AST] = []
        if isinstance(node, ast.Compare):
            parts = [node.left, *node.comparators]
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", "") in (
                "startswith", "endswith"):  # name.startswith("ruckig")
            parts = list(node.args)
        for part in parts:
            consts = part.elts if isinstance(part, (ast.Tuple, ast.List, ast.Set)) else [part]
            found += [f"{path.name}:{node.lineno} {c.value!r}"  # type: ignore[attr-defined]
                      for c in consts if named(c)]
    return found


def test_no_generator_name_is_compared_outside_the_registry():
    names = set(SHIPPED) | {"compiled"}
    offenders = [hit for path in sorted(SRC.rglob("*.py"))
                 if path != SRC / "generators" / "registry.py"
                 for hit in _compared_names(path, names)]
    assert offenders == []
