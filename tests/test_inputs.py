"""Bad input, end to end: one line on stderr and exit 2 from the CLI, TypeError/ValueError
naming the argument from the API, never NaN in JSON, nothing lost or half-written (issue 10,
items 10-12). Each test is a reproducer of the issue that used to fail."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from eomotion import Axis, Loop, Plant, PowerModel
from eomotion.cli.app import main
from eomotion.core import _checks
from eomotion.generators.peos.tables import PEOSTables
from eomotion.generators.peos.tuning import TuneSettings, tune


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def strict_json(text: str) -> object:
    """Parse JSON refusing NaN/Infinity (Python's json accepts them by default)."""
    def refuse(name: str) -> None:
        raise AssertionError(f"{name} in the JSON output")

    return json.loads(text, parse_constant=refuse)


def _power_file(tmp_path: Path, name: str, **coefficients: float) -> str:
    path = tmp_path / name
    path.write_text(json.dumps({"kind": "eomotion.PowerModel", "version": 1, **coefficients}))
    return str(path)


def one_line_exit_2(code: int, out: str, err: str) -> None:
    assert code == 2, err
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err


# -- item 10 and 12: the CLI ---------------------------------------------------------------


@pytest.mark.parametrize("argv,needles,absent", [
    (["move", "--to", "1", "--time", "1e-8"], ["--time", "period"], []),
    (["move", "--to", "1", "--noise", "1e308"], ["noise", "0.01"], []),
    (["move", "--to", "1", "--mass-ratio", "1e-300"], ["--mass-ratio", "[0.5, 5]"], []),
    (["move", "--to", "1", "--amax", "1e-6"], ["--amax", "[0.01, 1000]", "1e-06"], []),
    (["move", "--to", "1", "--vmax", "1e-6"], ["--vmax", "[0.001, 10]", "1e-06"], ["--time"]),
    (["move", "--to", "1", "--seed", "-1", "--noise", "1e-6"], ["--seed"], []),
    (["move", "--to", "1", "--power-model", ""], ["--power-model", "empty"], []),
    (["move", "--to", "1", "--plot", ""], ["--plot", "empty"], []),
    (["move", "--generator", "peos", "--to", "1", "--tables", ""], ["--tables", "empty"], []),
    (["rally", "--out", ""], ["--out", "empty"], []),
    (["rally", "--tables", ""], ["--tables", "empty"], []),
    (["tune-peos", "--out", "x.json", "--power-model", ""], ["--power-model"], []),
    (["identify", ""], ["log", "empty"], []),
    (["rally", "--seed", "-1"], ["--seed"], []),
    (["move", "--to", "1", "--mass-ratio", "0.5", "--bandwidth", "100"], ["diverged"], []),
    (["move", "--to", "1", "--plot", "/dev/null", "--force"], ["not a regular file"], []),
])
def test_bad_cli_input_is_one_line_naming_the_right_thing(capsys, argv, needles, absent):
    code, out, err = run(capsys, *argv)
    one_line_exit_2(code, out, err)
    for n in needles:
        assert n in err, (n, err)
    for n in absent:
        assert n not in err, (n, err)


def test_tables_show_with_a_string_meta_names_file_and_key(capsys, tmp_path):
    data = PEOSTables.default().to_dict()
    data["meta"] = "x"
    path = tmp_path / "F.json"
    path.write_text(json.dumps(data))
    code, out, err = run(capsys, "tables", "show", str(path))
    one_line_exit_2(code, out, err)
    assert "F.json" in err and "'meta'" in err


@pytest.mark.parametrize("coefficients,needle", [
    ({"c0": 0, "c1": 0, "c2": 0, "c3": 0}, "c0 = c1 = c3 = 0"),
    ({"c0": 0.12, "c1": 0.081, "c2": 0.062, "c3": 1e308}, "c3"),
    ({"c0": 0.12, "c1": 0.081, "c2": "x", "c3": 0.005}, "c2"),
])
def test_rally_power_model_is_refused_before_the_run(capsys, tmp_path, coefficients, needle):
    pm = _power_file(tmp_path, "pm.json", **coefficients)
    out_dir = tmp_path / "out"
    start = time.perf_counter()
    code, out, err = run(capsys, "rally", "--hits", "2", "--generators", "PTOS,EOMPC",
                         "--power-model", pm, "--out", str(out_dir))
    one_line_exit_2(code, out, err)
    assert needle in err and "pm.json" in err
    assert not out_dir.exists() and time.perf_counter() - start < 3.0  # up front, not after


def test_move_with_an_overflowing_power_model_names_file_and_coefficient(capsys, tmp_path):
    pm = _power_file(tmp_path, "big.json", c0=0.12, c1=0.081, c2=0.062, c3=1e308)
    code, out, err = run(capsys, "move", "--generator", "eompc", "--to", "1",
                         "--power-model", pm)
    one_line_exit_2(code, out, err)
    assert "big.json" in err and "c3" in err and "DAQP" not in err


@pytest.mark.parametrize("failure", [OverflowError("math range error"),
                                     ZeroDivisionError("float division by zero"), math.nan])
def test_a_failing_bound_is_a_note_and_null_not_a_traceback(capsys, monkeypatch, failure):
    import eomotion.analysis.lower_bounds

    def bound(*args, **kwargs):
        if isinstance(failure, Exception):
            raise failure
        return failure

    monkeypatch.setattr(eomotion.analysis.lower_bounds, "move_bound", bound)
    code, out, err = run(capsys, "move", "--to", "1", "--time", "0.8", "--json")
    assert code == 0
    data = strict_json(out)
    assert data["bound_kJ"] is None and data["gap"] is None
    assert err.startswith("eomotion: note: no energy bound") and len(err.splitlines()) == 1


@pytest.mark.slow
def test_move_with_a_six_minute_deadline(capsys):
    """``--time 360`` overflowed ``cosh`` in the bound (OverflowError)."""
    code, out, err = run(capsys, "move", "--to", "1", "--time", "360", "--json")
    assert code == 0 and "Traceback" not in err
    data = strict_json(out)
    assert data["limits_ok"] and data["error_at_deadline_m"] < 1e-3


def test_json_output_never_holds_nan(capsys, monkeypatch):
    import eomotion.analysis.moves
    from eomotion.analysis.metrics import move_metrics

    class NaNEnergy:
        """The real metrics, but a NaN energy in what goes to the JSON."""

        def __init__(self, real: object) -> None:
            self._real = real

        def __getattr__(self, name: str) -> object:
            return getattr(self._real, name)

        def to_dict(self) -> dict:
            return {**self._real.to_dict(), "energy_kJ": math.nan}

    def nan_metrics(*args, **kwargs):
        return NaNEnergy(move_metrics(*args, **kwargs))

    monkeypatch.setattr(eomotion.analysis.moves, "move_metrics", nan_metrics)
    code, out, err = run(capsys, "move", "--to", "1", "--json")
    one_line_exit_2(code, out, err)
    assert "energy_kJ" in err


def test_typeerror_from_the_library_is_one_line(capsys, monkeypatch):
    # an input type error of the library names its argument: one line, exit 2, by the option
    # (a plain TypeError is a bug: exit 1, tests/test_cli_errors.py)
    import eomotion.analysis.moves
    from eomotion.core.errors import InputTypeError

    def typed(*args, **kwargs):
        raise InputTypeError("target", "must be a real number, got str '1.0'")

    monkeypatch.setattr(eomotion.analysis.moves, "simulate", typed)
    code, out, err = run(capsys, "move", "--to", "1")
    one_line_exit_2(code, out, err)
    assert err.strip() == "eomotion: error: --to must be a real number, got str '1.0'"


def test_importing_the_command_line_loads_nothing_heavy():
    # the window before main()'s guard is this import: it must stay short
    code = ("import sys, eomotion.cli.app; heavy = [m for m in ('numpy', 'scipy', 'matplotlib', "
            "'daqp') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]", out


def test_ctrl_c_during_start_up_is_one_line():
    # interrupted while main() loads the library and builds the generator
    # the child takes SIGINT as a terminal's Ctrl-C does, whatever it inherits (a shell's
    # background job starts with SIGINT ignored, and Python then keeps ignoring it)
    proc = subprocess.Popen([sys.executable, "-c", "import signal, sys; "
                             "signal.signal(signal.SIGINT, signal.default_int_handler); "
                             "from eomotion.cli.app import main; "
                             "print('ready', file=sys.stderr, flush=True); "
                             # EOMPC's build (about a second): the signal lands inside the
                             # work even when this process is descheduled for a while (a
                             # PTOS move was over before it on a loaded machine)
                             "sys.exit(main(['move', '--generator', 'eompc', '--to', '1', "
                             "'--time', '0.8']))"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    assert proc.stderr.readline().strip() == "ready"
    time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode in (2, 130) and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, err


# -- item 11: nothing lost, nothing half-done ----------------------------------------------


def _log(tmp_path: Path) -> str:
    rng = np.random.default_rng(0)
    t = np.arange(2000) * 1e-3
    v = np.sin(2 * np.pi * t) * 2.0
    a = np.gradient(v, t)
    p = PowerModel.table1().power(v, a) + rng.normal(0, 1e-3, t.size)
    path = tmp_path / "log.csv"
    np.savetxt(path, np.column_stack([t, v, a, p]), delimiter=",", header="t,v,a,P",
               comments="")
    return str(path)


def test_identify_checks_the_plot_format_before_writing_the_model(capsys, tmp_path):
    log = _log(tmp_path)
    model = tmp_path / "m.json"
    code, out, err = run(capsys, "identify", log, "--out", str(model), "--plot",
                         str(tmp_path / "x.foo"))
    one_line_exit_2(code, out, err)
    assert "x.foo" in err and "format" in err
    assert not model.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv"]


def test_move_plot_writes_through_a_symlink(capsys, tmp_path):
    real = tmp_path / "real.png"
    real.write_bytes(b"old")
    link = tmp_path / "link.png"
    link.symlink_to(real)
    code, _, err = run(capsys, "move", "--to", "0.5", "--plot", str(link), "--force")
    assert code == 0, err
    assert link.is_symlink() and real.read_bytes()[:4] == b"\x89PNG"


def test_figures_leave_the_matplotlib_backend_alone(monkeypatch, tmp_path):
    import matplotlib

    from eomotion import simulate
    from eomotion.generators import PTOS
    from eomotion.viz.plots import plot_move

    def forbidden(*args, **kwargs):
        raise AssertionError("matplotlib.use called: it switches a notebook's backend")

    monkeypatch.setattr(matplotlib, "use", forbidden)
    before = matplotlib.rcParams["backend"]
    plot_move(simulate(PTOS(), 0.3, duration=0.3), tmp_path / "m.svg")
    assert (tmp_path / "m.svg").read_text().lstrip().startswith("<?xml")
    assert matplotlib.rcParams["backend"] == before


def test_tune_failing_its_own_check_leaves_no_checkpoint_to_resume(capsys, tmp_path,
                                                                    monkeypatch):
    import eomotion.generators.peos.tuning

    def too_few(*args, **kwargs):  # the averaging's own check, as on a small Pareto set
        raise ValueError("the Pareto set must have at least neighbours = 50 points, got 42")

    monkeypatch.setattr(eomotion.generators.peos.tuning, "spatial_average", too_few)
    out = tmp_path / "t.json"
    argv = ("tune-peos", "--generations", "1", "--population", "50", "--out", str(out))
    for _ in range(2):  # the rerun fails the same way afresh, not "resuming"
        code, stdout, err = run(capsys, *argv)
        one_line_exit_2(code, stdout, err)
        assert "Pareto" in err and "removed" in err and "resuming from" not in err
        assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_tune_budget_below_the_averaging_is_refused_up_front():
    with pytest.raises(ValueError, match="neighbours"):
        TuneSettings(generations=1, population=4)


SMALL = TuneSettings(generations=5, population=24, neighbours=10)


@pytest.fixture(scope="module")
def uninterrupted() -> PEOSTables:
    return tune(SMALL, rng=11)


@pytest.mark.parametrize("k", [1, 3])
def test_resumed_tuning_gives_the_same_tables(tmp_path, uninterrupted, k):
    ck = tmp_path / "t.json.checkpoint"

    def stop(gen: int, total: int) -> None:
        if gen == k:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        tune(SMALL, rng=11, checkpoint=ck, progress=stop)
    assert json.loads(ck.read_text())["generation"] == k
    resumed = tune(SMALL, rng=11, checkpoint=ck)
    for name in ("amax", "vmax", "pareto"):
        assert np.array_equal(getattr(resumed, name), getattr(uninterrupted, name)), name


@pytest.fixture(scope="module")
def small_rally():
    from eomotion.badminton.play import play
    from eomotion.badminton.rally import RallySettings

    return play(RallySettings(hits=2), ["PTOS"], workers=1, with_bound=False)


def test_rally_force_replaces_only_rally_files(tmp_path, small_rally):
    from eomotion.badminton.play import write_results

    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "zoom_ruckig.png").write_bytes(b"stale")  # rally output this run does not make
    elsewhere = tmp_path / "kept"
    elsewhere.mkdir()
    (elsewhere / "summary.json").write_text("{}")
    (out / "summary.json").symlink_to(elsewhere / "summary.json")
    write_results(small_rally, out, force=True)
    assert (out / "notes.txt").read_text() == "mine"
    assert not (out / "zoom_ruckig.png").exists()
    assert (out / "summary.json").is_symlink()
    assert json.loads((elsewhere / "summary.json").read_text())["hits"] == 2
    assert (out / "report.html").is_file() and (out / "hits.csv").is_file()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no staging left


def test_report_shows_limit_violations_when_the_summary_has_them(tmp_path, small_rally):
    from eomotion.badminton.play import write_results
    from eomotion.viz.rally_report import write_report

    out = write_results(small_rally, tmp_path / "r", report=False)
    summary = json.loads((out / "summary.json").read_text())
    summary["generators"]["PTOS"]["limit_violations"] = 0
    (out / "summary.json").write_text(json.dumps(summary))
    page = write_report(out).read_text()
    assert "limit violations" in page and "<td>0</td>" in page


# -- item 12: the API rule -----------------------------------------------------------------


@pytest.mark.parametrize("make,name", [
    (lambda: Axis(amax="3"), "amax"),
    (lambda: Axis(amax=True), "amax"),
    (lambda: Axis(vmax=None), "vmax"),
    (lambda: Axis(ymax=1j), "ymax"),
    (lambda: Plant(noise="0"), "noise"),
    (lambda: Loop(bandwidth_hz=np.array([15.0])), "bandwidth_hz"),
    (lambda: PowerModel(0.1, 0.1, True, 0.1), "c2"),
    (lambda: TuneSettings(generations=True), "generations"),
    (lambda: TuneSettings(population=24.0), "population"),
    (lambda: tune(SMALL, axis="default"), "axis"),
    (lambda: tune(SMALL, power={"c0": 1}), "power"),
])
def test_wrong_types_raise_typeerror_naming_the_argument(make, name):
    with pytest.raises(TypeError, match=name):
        make()


@pytest.mark.parametrize("kw,name,exc", [
    ({"tables": "tables.json"}, "tables", TypeError),
    ({"power": {"c0": 1.0}}, "power", TypeError),
    ({"workers": 0}, "workers", ValueError),
    ({"workers": 1.5}, "workers", TypeError),
    ({"with_bound": "yes"}, "with_bound", TypeError),
    ({"jmax": "inf"}, "jmax", TypeError),
])
def test_rally_arguments_are_checked_before_any_process(kw, name, exc):
    from eomotion.badminton.play import play
    from eomotion.badminton.rally import RallySettings

    with pytest.raises(exc, match=name):
        play(RallySettings(hits=1), ["PTOS"], **kw)
    with pytest.raises(TypeError, match="settings"):
        play({"hits": 1}, ["PTOS"])


def test_numpy_real_scalars_are_numbers():
    assert Axis(amax=np.float32(3.0), vmax=np.int64(2)).vmax == 2.0
    assert _checks.integer("n", np.int32(4), lo=1) == 4


def test_out_of_range_names_argument_value_and_range():
    with pytest.raises(ValueError, match=r"mass_ratio must be in \[0.5, 5\], got 1e-300"):
        Plant(mass_ratio=1e-300)
    with pytest.raises(ValueError, match=r"c3 must be in \[0, 1000\].*1e\+308"):
        PowerModel(0.1, 0.1, 0.1, 1e308)


_ANY = (st.none() | st.booleans() | st.text(max_size=4) | st.complex_numbers()
        | st.lists(st.floats(), max_size=2) | st.integers() | st.floats())


@given(value=_ANY)
def test_checks_give_a_float_or_name_the_argument(value):
    for check in (_checks.finite, _checks.positive, _checks.nonnegative,
                  lambda n, v: _checks.within(n, v, -1.0, 1.0)):
        try:
            x = check("arg", value)
        except (TypeError, ValueError) as exc:
            assert str(exc).startswith("arg ")
            is_real = isinstance(value, (int, float)) and not isinstance(value, bool)
            assert isinstance(exc, ValueError) == is_real
        else:
            assert isinstance(x, float) and math.isfinite(x)
            assert not isinstance(value, (bool, str, complex, list, type(None)))


@given(noise=st.floats(allow_nan=True), mass=st.floats(allow_nan=True))
def test_plant_is_valid_or_refused(noise, mass):
    try:
        p = Plant(mass_ratio=mass, noise=noise)
    except ValueError as exc:
        assert "mass_ratio" in str(exc) or "noise" in str(exc)
    else:
        assert 0.5 <= p.mass_ratio <= 5 and 0 <= p.noise <= 0.01



def test_rally_and_identify_refuse_what_cannot_be_run(capsys, tmp_path):
    # found by an attack on the trust fixes: runaway workers, a huge --hits, a temporary
    # folder named instead of --out, logs that overflow the regressors or step by 1e-300 s
    for args, needle in ((["rally", "--hits", "2", "--workers", "100000"], "workers"),
                         (["rally", "--hits", "99999999999999999999"], "hits"),
                         (["rally", "--hits", "2", "--out", "/proc/eomotion-x"],
                          "/proc/eomotion-x")):
        code, out, err = run(capsys, *args)
        one_line_exit_2(code, out, err)
        assert needle in err and ".tmp" not in err, err
    n = 300
    i = np.arange(n)
    for name, cols, needle in (("ov.csv", [i * 1e-3, 1e300 * (i % 2), np.full(n, 1e300)], "y"),
                               ("tiny.csv", [i * 1e-300, i * 1e-300, np.ones(n)], "time steps")):
        path = tmp_path / name
        np.savetxt(path, np.column_stack(cols), delimiter=",", header="t,y,P", comments="")
        code, out, err = run(capsys, "identify", str(path))
        one_line_exit_2(code, out, err)
        assert needle in err, err


def test_range_errors_name_the_option_given(capsys, tmp_path):
    for args, option in ((["simulate-log", "--duration", "-1", "--out", str(tmp_path / "l.csv")],
                          "--duration"), (["rally", "--homing", "1e308", "--hits", "2"],
                                          "--homing")):
        code, out, err = run(capsys, *args)
        one_line_exit_2(code, out, err)
        assert f"error: {option} must" in err, err


def test_move_gives_no_bound_for_a_plant_it_does_not_bound(capsys):
    # the bound is of the reference's motion on the nominal plant: a lighter plant's meter
    # (copper loss of the smaller force) could beat it (gap −0.26 at mass ratio 0.5)
    code, out, _err = run(capsys, "move", "--generator", "eompc", "--to", "1", "--time", "1",
                         "--mass-ratio", "0.5", "--json")
    data = json.loads(out)
    assert code == 0 and data["bound_kJ"] is None and data["gap"] is None
    code, out, _err = run(capsys, "move", "--generator", "eompc", "--to", "1", "--time", "1",
                         "--json")
    data = json.loads(out)
    assert code == 0 and 0.0 < data["gap"] < 0.1
