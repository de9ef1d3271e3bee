"""The command line's inputs and first run (issue 19, items 3, 4, 6, 7, 8, 10, 13, 17): files
that are no regular file refused at once, a generator never quietly planning on another model,
--adapt never doing nothing, a log's bad rows named, a closed pipe quiet, --plot folders
created, --version and the help, the bench's missing qpOASES rows said."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from eomotion.cli.app import main
from eomotion.core.models import KINDS, AxisModel

TWO_MASS = {"kind": "two_mass", "amax": 30, "vmax": 3, "ymax": 1.9, "frequency_hz": 8,
            "damping": 0.02, "load_share": 0.3}
SRC = str(Path(__file__).resolve().parents[1] / "src")


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_line_exit_2(code: int, out: str, err: str) -> None:
    assert code == 2, err
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}


# -- item 3: every input file the CLI reads is a regular file under a cap -------------------

_DRIVER = textwrap.dedent('''
    import contextlib, faulthandler, io, json, os, sys, time
    from pathlib import Path
    from eomotion.cli.app import main

    root = Path(sys.argv[1])
    out = root / "out"
    log = root / "good.csv"
    t = [i * 1e-3 for i in range(200)]
    log.write_text("t,v,a,P\\n" + "".join(f"{x},{x},1,{1 + x}\\n" for x in t))
    cases = [
        ["move", "--to", "1", "--axis", "{X}"],
        ["move", "--to", "1", "--plant", "{X}"],
        ["move", "--to", "1", "--power-model", "{X}"],
        ["move", "--generator", "peos", "--to", "1", "--tables", "{X}"],
        ["tables", "show", "{X}"],
        ["identify", "{X}"],
        ["identify", str(log), "--validate", "{X}"],
        ["study", "{X}", "--out", str(out)],
        ["export", "--generator", "ptos", "--out", str(out), "--axis", "{X}"],
        ["export", "--generator", "eompc", "--out", str(out), "--power-model", "{X}"],
        ["export", "--generator", "peos", "--out", str(out), "--tables", "{X}"],
        ["tune-peos", "--out", str(root / "t.json"), "--power-model", "{X}"],
        ["rally", "--hits", "1", "--out", str(out), "--tables", "{X}"],
        ["rally", "--hits", "1", "--out", str(out), "--power-model", "{X}"],
    ]

    def call(argv):
        # a watchdog thread: a call blocked in open() (a FIFO) ends the child with its
        # traceback (a SIGALRM may be delivered to another thread and never wake it)
        print(json.dumps({"calling": argv}), flush=True)
        faulthandler.dump_traceback_later(10, exit=True)
        err = io.StringIO()
        t0, c0 = time.perf_counter(), time.process_time()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(argv)
        faulthandler.cancel_dump_traceback_later()
        return code, err.getvalue(), time.perf_counter() - t0, time.process_time() - c0

    for case in cases:  # once with a missing file, so that the timed calls import nothing
        call([a.replace("{X}", str(root / "missing")) for a in case])
    for kind in sys.argv[2:]:
        bad = root / f"input-{kind}"
        for case in cases:
            code, err, s, cpu = call([a.replace("{X}", str(bad)) for a in case])
            print(json.dumps({"kind": kind, "argv": case, "code": code, "err": err,
                              "s": s, "cpu_s": cpu, "out_made": out.exists()}), flush=True)
''')


@pytest.mark.skipif(not hasattr(os, "mkfifo") or not os.path.exists("/dev/zero"),
                    reason="POSIX FIFOs and /dev/zero")
def test_every_input_file_is_refused_unless_a_regular_file(tmp_path: Path) -> None:
    """A FIFO, a link to /dev/zero and a folder, given to each option and argument that names
    a file to read: one line, exit 2, within a second (they used to hang, or eat the memory
    for 45 s). The whole run is in a child under a timeout and a memory cap, so that a
    regression fails here instead of hanging the suite."""
    import resource

    os.mkfifo(tmp_path / "input-fifo")
    (tmp_path / "input-zero").symlink_to("/dev/zero")
    (tmp_path / "input-folder").mkdir()

    def cap_memory() -> None:  # /dev/zero read whole would stop at 4 GiB, not at swap's end
        resource.setrlimit(resource.RLIMIT_AS, (4 * 2**30, 4 * 2**30))

    proc = subprocess.Popen([sys.executable, "-c", _DRIVER, str(tmp_path), "fifo", "zero",
                             "folder"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=_env(), preexec_fn=cap_memory)
    try:
        stdout, stderr = proc.communicate(timeout=150)
    except subprocess.TimeoutExpired:
        proc.kill()
        stdout, stderr = proc.communicate()
    lines = [json.loads(line) for line in stdout.splitlines()]
    assert proc.returncode == 0, (lines[-1:], stderr[-2000:])  # the last call, and where
    results = [r for r in lines if "calling" not in r]
    assert len(results) == 3 * 14
    needle = {"fifo": "is a FIFO, not a regular file", "zero": "is a device, not a regular file",
              "folder": "is a folder, expected a file"}
    for r in results:
        assert r["code"] == 2, r
        assert len(r["err"].strip().splitlines()) == 1 and "Traceback" not in r["err"], r
        assert needle[r["kind"]] in r["err"] and f"input-{r['kind']}" in r["err"], r
        # within a second of work (on a machine shared with others, the wall clock may
        # add waiting for a core: it is held to 5 s; measured 1-30 ms each)
        assert r["cpu_s"] < 1.0 and r["s"] < 5.0, r
        assert not r["out_made"], r  # nothing written before the input was refused


@pytest.mark.skipif(not hasattr(os, "mkfifo") or not os.path.exists("/dev/zero"),
                    reason="POSIX FIFOs and /dev/zero")
def test_daqp_sources_that_are_no_regular_file_are_refused(capsys, tmp_path, monkeypatch):
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "zero").symlink_to("/dev/zero")
    for name, needle in (("fifo", "is a FIFO"), ("zero", "is a device")):
        code, out, err = run(capsys, "export", "--generator", "ptos", "--out",
                             str(tmp_path / "out"), "--daqp-src", str(tmp_path / name))
        one_line_exit_2(code, out, err)
        assert f"--daqp-src '{tmp_path / name}' {needle}, not a regular file" in err
        monkeypatch.setenv("EOMOTION_DAQP_SRC", str(tmp_path / name))
        code, out, err = run(capsys, "export", "--generator", "ptos", "--out",
                             str(tmp_path / "out"))
        one_line_exit_2(code, out, err)
        assert f"EOMOTION_DAQP_SRC '{tmp_path / name}' {needle}" in err
        monkeypatch.delenv("EOMOTION_DAQP_SRC")
    assert not (tmp_path / "out").exists()


def test_a_file_over_the_cap_is_refused_before_it_is_read(capsys, tmp_path, monkeypatch):
    from eomotion.core import _io
    from eomotion.power import identify

    axis = tmp_path / "axis.json"
    axis.write_text(json.dumps({"kind": "rigid", "amax": 30, "vmax": 3, "ymax": 1.9})
                    + " " * 2000)
    log = tmp_path / "log.csv"
    log.write_text("t,y,P\n" + "\n".join(_log_rows(100)) + "\n")
    assert run(capsys, "move", "--to", "1", "--axis", str(axis))[0] == 0
    monkeypatch.setattr(_io, "MAX_TEXT_BYTES", 1000)
    monkeypatch.setattr(identify, "MAX_CSV_BYTES", 1000)
    for argv, size in ((["move", "--to", "1", "--axis", str(axis)], axis.stat().st_size),
                       (["identify", str(log)], log.stat().st_size)):
        code, out, err = run(capsys, *argv)
        one_line_exit_2(code, out, err)
        assert f"is {size / 2**20:.3g} MiB, more than 0.000954 MiB, the most an input" in err


# -- item 4: a generator that plans on the rigid axis refuses a two-mass --axis -------------


@pytest.mark.parametrize("generator", ["ptos", "peos", "ruckig", "ruckig-jit"])
def test_a_rigid_planner_refuses_a_two_mass_axis_naming_plant(capsys, tmp_path, generator):
    belt = tmp_path / "belt.json"
    belt.write_text(json.dumps(TWO_MASS))
    code, out, err = run(capsys, "move", "--generator", generator, "--to", "1", "--axis",
                         str(belt))
    one_line_exit_2(code, out, err)  # it used to exit 0, planning on the rigid axis
    assert "--axis" in err and "two_mass" in err and "give the file as --plant" in err
    # the way it names works: the same file as the plant, planned on the rigid axis
    code, out, err = run(capsys, "move", "--generator", generator, "--to", "1", "--plant",
                         str(belt), "--json")
    data = json.loads(out)
    assert code == 0 and data["axis"]["kind"] == "rigid" and data["plant"]["kind"] == "two_mass"


def test_kinds_are_what_the_generators_accept() -> None:
    """The registry's ``kinds`` (what the CLI checks --axis against) agree with what each
    generator's constructor accepts, for every kind of model."""
    from eomotion.generators.registry import kinds

    models = {"rigid": AxisModel.rigid(), "jerk_limited": AxisModel.jerk_limited(jmax=2000.0),
              "two_mass": AxisModel.two_mass(30, 3, 1.9),
              "matrices": AxisModel.from_matrices(
                  a=[[0, 1], [0, -1.5]], b=[0, 1], states=["y", "v"], position=0,
                  velocity=1, state_max=[1.9, 3.0], input_max=30.0)}
    assert set(models) == set(KINDS)
    from eomotion.generators.ptos import PTOS
    from eomotion.generators.ruckig_gen import RuckigGenerator

    for name, cls in (("ptos", PTOS), ("peos", PTOS), ("ruckig", RuckigGenerator),
                      ("ruckig-jit", RuckigGenerator)):
        for kind, model in models.items():
            try:
                cls(model)
                accepted = True
            except ValueError:
                accepted = False
            assert accepted == (kind in kinds(name)), (name, kind)
    assert kinds("tompc") == kinds("eompc") == tuple(KINDS)
    import eomotion.export  # noqa: F401  (registers compiled:DIR, as its entry point does)

    # (compiled:DIR plans on its export's own model: a rigid axis', or TOMPC/EOMPC's on any)
    assert kinds("compiled:/any") == tuple(KINDS)
    with pytest.raises(ValueError, match="generator must be one of"):
        kinds("nope")


# -- item 6: rally --adapt without EOMPC is refused, as move --adapt is ---------------------


@pytest.mark.parametrize("generators", ["PTOS", "TOMPC", "RUCKIG", "PEOS", "ruckig-jit,ptos",
                                        "compiled:/no/such/export"])
def test_rally_adapt_without_eompc_is_refused(capsys, tmp_path, generators):
    code, out, err = run(capsys, "rally", "--adapt", "--generators", generators, "--hits", "1",
                         "--out", str(tmp_path / "r"))
    one_line_exit_2(code, out, err)  # it used to exit 0 and adapt nothing
    assert "--adapt needs EOMPC" in err and not (tmp_path / "r").exists()
    code, out, err = run(capsys, "move", "--adapt", "--generator", "ptos", "--to", "1")
    one_line_exit_2(code, out, err)
    assert "--adapt needs" in err


def test_rally_adapt_with_eompc_gets_past_the_check(capsys, tmp_path, monkeypatch):
    import eomotion.badminton.play as play

    def interrupted(*args, **kwargs):
        assert kwargs["adapt"] is True
        raise KeyboardInterrupt

    monkeypatch.setattr(play, "play", interrupted)
    code, _, err = run(capsys, "rally", "--adapt", "--generators", "ptos,eompc", "--hits", "1",
                       "--out", str(tmp_path / "r"))
    assert code == 130 and "interrupted" in err


# -- item 7: a log's rows with other fields than its header are named -----------------------


def _log_rows(n: int) -> list[str]:
    return [f"{k * 1e-3:.3f},{np.sin(k / 50):.6f},{1 + (k % 7) * 0.1:.3f}" for k in range(n)]


def test_rows_with_more_fields_than_the_header_are_named(capsys, tmp_path):
    path = tmp_path / "four.csv"
    path.write_text("t,y,P\n" + "\n".join(r + ",9" for r in _log_rows(2000)) + "\n")
    code, out, err = run(capsys, "identify", str(path))
    one_line_exit_2(code, out, err)
    # it said "has 2000 complete rows; at least 50 are needed"
    assert "row 2 has 4 fields, the header (t, y, P) has 3" in err and "complete" not in err


def test_a_short_row_in_the_middle_is_named_by_its_line(capsys, tmp_path):
    rows = _log_rows(300)
    rows[120] = rows[120].rsplit(",", 1)[0]  # line 122 of the file (the header is line 1)
    path = tmp_path / "short.csv"
    path.write_text("t,y,P\n" + "\n".join(rows[:60]) + "\n\n" + "\n".join(rows[60:]) + "\n")
    code, out, err = run(capsys, "identify", str(path))
    one_line_exit_2(code, out, err)
    assert "row 123 has 2 fields, the header (t, y, P) has 3" in err  # the blank line counts
    rows[120] = rows[120] + ",x"
    path.write_text("t,y,P\n" + "\n".join(rows) + "\n")
    code, out, err = run(capsys, "identify", str(path))
    one_line_exit_2(code, out, err)
    assert "row 122, column P: 'x' is not a number" in err


def test_a_good_log_still_fits_and_a_blank_line_is_skipped(capsys, tmp_path):
    from eomotion.power.identify import read_log

    rows = _log_rows(300)
    path = tmp_path / "ok.csv"
    path.write_text("t,y,P\n" + "\n".join(rows[:100]) + "\n\n" + "\n".join(rows[100:]) + "\n")
    log = read_log(path)
    assert log.t.size == 300 and log.t[-1] == pytest.approx(0.299)
    assert np.allclose(log.P, [1 + (k % 7) * 0.1 for k in range(300)])


# -- item 8: a reader that goes away (| head) ends the command quietly ----------------------


@pytest.mark.parametrize("argv", [["--help"], ["move", "--to", "1", "--json"]])
def test_a_closed_pipe_is_quiet_with_status_141(argv):
    """stdout is a pipe whose reader is gone before anything is written (what ``| head -1``
    does to the rest of the output): no "Broken pipe" error, nothing at exit, status 141."""
    read, write = os.pipe()
    os.close(read)
    try:
        proc = subprocess.run([sys.executable, "-m", "eomotion.cli", *argv], stdout=write,
                              stderr=subprocess.PIPE, text=True, timeout=120, env=_env(),
                              check=False)
    finally:
        os.close(write)
    assert proc.stderr == "" and proc.returncode == 141, proc.stderr


def test_a_broken_pipe_in_process_is_quiet(capsys, monkeypatch):
    class Gone:
        def write(self, text: str) -> int:
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self) -> None:
            raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(sys, "stdout", Gone())
    code = main(["move", "--to", "1", "--json"])
    monkeypatch.undo()
    assert code == 141 and capsys.readouterr().err == ""


# -- item 10: --plot DIR is created -------------------------------------------------------


def test_tune_plot_creates_its_folder_and_never_overwrites(capsys, tmp_path, monkeypatch):
    from eomotion.generators.peos import tuning
    from eomotion.generators.peos.tables import PEOSTables

    calls = []

    def tune(*args, **kwargs):
        calls.append(1)
        return PEOSTables.default()

    monkeypatch.setattr(tuning, "tune", tune)
    figs = tmp_path / "figs" / "new"
    code, out, err = run(capsys, "tune-peos", "--out", str(tmp_path / "t.json"), "--plot",
                         str(figs) + "/", "--generations", "1")
    assert code == 0, err  # it said "folder 'figs/' does not exist"
    assert sorted(p.name for p in figs.iterdir()) == ["peos_amax.png", "peos_pareto.png",
                                                      "peos_vmax.png"]
    before = {p.name: p.stat().st_mtime_ns for p in figs.iterdir()}
    # the figures exist: refused before any tuning, nothing touched; --force replaces them
    code, out, err = run(capsys, "tune-peos", "--out", str(tmp_path / "t2.json"), "--plot",
                         str(figs))
    one_line_exit_2(code, out, err)
    assert "exists already" in err and len(calls) == 1 and not (tmp_path / "t2.json").exists()
    assert {p.name: p.stat().st_mtime_ns for p in figs.iterdir()} == before
    # a file where the folder should be, or below a file: refused before tuning
    (tmp_path / "afile").write_text("x")
    for plot in (tmp_path / "afile", tmp_path / "afile" / "sub"):
        code, out, err = run(capsys, "tune-peos", "--out", str(tmp_path / "t3.json"),
                             "--plot", str(plot))
        one_line_exit_2(code, out, err)
    assert len(calls) == 1


def test_tables_show_plot_creates_its_folder(capsys, tmp_path):
    figs = tmp_path / "maps"
    code, _, err = run(capsys, "tables", "show", "--plot", str(figs))
    assert code == 0, err
    assert {p.name for p in figs.iterdir()} == {"peos_amax.png", "peos_vmax.png",
                                                "peos_pareto.png"}


# -- item 13: --version, and help that says what the tool is -------------------------------


def test_version_and_top_level_help(capsys):
    import eomotion
    from eomotion.cli._args import SUMMARIES

    code, out, _ = run(capsys, "--version")
    assert code == 0 and out.strip() == f"eomotion {eomotion.__version__}"
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "energy-optimal point-to-point motion of servo axes" in out
    assert "command line's arguments" not in out and "``" not in out  # no module docstring
    for name, summary in SUMMARIES.items():
        if " " not in name:
            assert summary in " ".join(out.split()), name


def test_every_sub_command_has_a_one_line_summary(capsys):
    from eomotion.cli._args import SUMMARIES

    assert set(SUMMARIES) == {"move", "tune-peos", "tables", "tables show", "simulate-log",
                              "identify", "bench", "rally", "study", "export", "machine",
                              "machine move", "machine cycle", "machine size"}
    for name, summary in SUMMARIES.items():
        assert "\n" not in summary and 10 < len(summary) <= 56, name  # one line at 80 columns
        code, out, _ = run(capsys, *name.split(), "--help")
        assert code == 0 and out.startswith("usage: eomotion " + name)
        description = out.split("\n\n")[1]
        assert description.strip(), name


# -- item 17: the bench says when qpOASES is missing ---------------------------------------


def test_bench_says_which_extra_brings_qpoases(capsys, monkeypatch):
    from eomotion.analysis import benchmark

    monkeypatch.setitem(sys.modules, "casadi", None)  # import casadi raises ImportError
    assert benchmark.available_backends() == ("daqp",)
    seen = []

    def fast(gen, moves):  # the timing itself is not what is tested
        seen.append(gen.backend)
        return np.full(3, 1e-5), np.ones(3, dtype=int)

    monkeypatch.setattr(benchmark, "time_generator", fast)
    code, out, err = run(capsys, "bench", "--quick", "--json")
    assert code == 0
    assert err.strip().splitlines() == [
        "eomotion: note: CasADi is not installed, so the qpOASES rows are left out (DAQP "
        "only); pip install 'eomotion[qpoases]' brings them"]
    rows = json.loads(out)["rows"]
    assert rows and {r["backend"] for r in rows} == {"daqp"} and set(seen) == {"daqp"}
    code, out, _ = run(capsys, "bench", "--help")
    assert "eomotion[qpoases]" in " ".join(out.split())


def test_bench_with_casadi_times_both_and_says_nothing(capsys, monkeypatch):
    pytest.importorskip("casadi")
    from eomotion.analysis import benchmark

    assert benchmark.available_backends() == ("daqp", "qpoases")
    asked = []
    monkeypatch.setattr(benchmark, "run", lambda **kw: asked.append(kw["backends"]) or [])
    code, _, err = run(capsys, "bench", "--quick", "--json")
    assert code == 0 and err == "" and asked == [("daqp", "qpoases")]


def test_a_broken_pipe_that_is_not_the_output_is_an_error():
    """A pipe to another process (a worker) that breaks while stdout is fine is a failure
    said in one line, exit 2: only the output's own reader going away is quiet."""
    code = ("import sys, eomotion.cli.app as cli, eomotion.cli.bench as bench\n"
            "def broken(args):\n"
            "    raise BrokenPipeError(32, 'Broken pipe')\n"
            "bench.command = broken\n"
            "sys.exit(cli.main(['bench', '--quick']))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, env=_env(), check=False)
    assert proc.returncode == 2 and proc.stdout == "", proc.stderr
    assert proc.stderr.strip().splitlines() == [
        "eomotion: error: Broken pipe (a pipe to another process closed)"]
