"""Dask and pyarrow are the extra ``eomotion[study]``: only the study needs them.

Without them ``eomotion study`` says in one line which extra to install (exit 2, nothing
written), so does importing the modules that store and read a study's results, and
``import eomotion`` and every other module and command work. Their absence is simulated: a
module set to None in ``sys.modules`` is one Python cannot import, and a subprocess whose
import system refuses them shows what loads without them.
"""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

from eomotion.cli.app import main

SRC = Path(__file__).parents[1] / "src" / "eomotion"
HEAVY = ("dask", "distributed", "pyarrow")
"""The top-level packages of the extra [study]."""
GUARDED = ("eomotion.study.runner", "eomotion.study.report")
"""The modules that store and read a study's results: they need the extra."""


def _without(monkeypatch, *names: str) -> None:
    """Make ``names`` (and what imported them) unimportable for this test."""
    for name in list(sys.modules):
        if name.split(".")[0] in names or name in GUARDED:
            monkeypatch.delitem(sys.modules, name)
    for name in names:
        monkeypatch.setitem(sys.modules, name, None)


def _spec(tmp_path: Path) -> Path:
    spec = tmp_path / "spec.toml"
    spec.write_text('samples = 1\nhits = 2\ngenerators = ["PTOS"]\n')
    return spec


@pytest.mark.parametrize("absent", [("pyarrow",), ("distributed",), ("dask", "distributed",
                                                                        "pyarrow")])
def test_study_without_the_extra_says_which_to_install(tmp_path, capsys, monkeypatch, absent):
    _without(monkeypatch, *absent)
    spec = _spec(tmp_path)
    for argv in (["study", str(spec), "--out", str(tmp_path / "run")],
                 ["study", str(tmp_path), "--report"]):
        code = main(argv)
        out, err = capsys.readouterr()
        assert code == 2 and out == ""
        assert err.count("\n") == 1 and err.startswith("eomotion: error: ")
        assert "pip install 'eomotion[study]'" in err
        assert ("pyarrow" in err) == ("pyarrow" in absent)
        assert ("dask.distributed" in err) == ("distributed" in absent)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.toml"]  # nothing written
    assert main(["study", "--example"]) == 0  # the example spec needs neither
    assert "samples" in capsys.readouterr().out


@pytest.mark.parametrize("module", GUARDED)
def test_importing_what_stores_results_without_the_extra_names_it(monkeypatch, module):
    _without(monkeypatch, "pyarrow")
    with pytest.raises(ModuleNotFoundError) as exc:
        importlib.import_module(module)
    assert "\n" not in str(exc.value) and "pip install 'eomotion[study]'" in str(exc.value)
    assert exc.value.name == "pyarrow"
    importlib.import_module("eomotion.study.spec")  # a spec is read without it
    importlib.import_module("eomotion.study.task")


def test_with_the_extra_nothing_is_missing():
    from eomotion.study import missing

    assert missing() == ""  # the test environment has [test], which holds [study]


_BLOCKED_RUN = """
import importlib, pkgutil, sys
HEAVY = {heavy!r}
class Refuse:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in HEAVY:
            raise ModuleNotFoundError(f"No module named {{name!r}} (blocked)", name=name)
        return None
sys.meta_path.insert(0, Refuse())
import eomotion
failed = []
for info in pkgutil.walk_packages(eomotion.__path__, "eomotion."):
    if info.name in {guarded!r} or info.name.endswith('.__main__'):  # runs the command
        continue
    try:
        importlib.import_module(info.name)
    except Exception as exc:
        failed.append(f"{{info.name}}: {{exc!r}}")
from eomotion.cli.app import main
code = main(["move", "--generator", "ptos", "--to", "0.5", "--json"])
loaded = sorted(m for m in sys.modules if m.split(".")[0] in HEAVY)
print(repr((failed, code, loaded)))
"""


def test_eomotion_and_every_other_module_import_without_the_extra():
    """Every module but the two guarded ones, and a command, with dask and pyarrow refused by
    the import system itself (a fresh interpreter: nothing is imported before the block)."""
    proc = subprocess.run([sys.executable, "-c", _BLOCKED_RUN.format(heavy=HEAVY,
                                                                     guarded=GUARDED)],
                          capture_output=True, text=True, timeout=240, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    failed, code, loaded = ast.literal_eval(proc.stdout.strip().splitlines()[-1])
    assert failed == [] and code == 0 and loaded == []


def test_no_module_outside_the_study_imports_dask_or_pyarrow():
    """Not at module level and not inside a function either (a command's lazy import would
    fail only when it runs): the source, read as Python."""
    found = []
    for path in SRC.rglob("*.py"):
        if path.parent.name == "study":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            found += [f"{path.relative_to(SRC)}:{node.lineno} {n}" for n in names
                      if n.split(".")[0] in HEAVY]
    assert found == []
