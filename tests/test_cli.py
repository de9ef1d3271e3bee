"""The command line: JSON keys, readable output, one-line errors with exit status 2."""

import json
import subprocess
import sys

import pytest

from eomotion import Axis
from eomotion.cli.app import main

KEYS = {"generator", "energy_kJ", "loss_kJ", "window_s", "arrival_s", "error_at_deadline_m",
        "peak_velocity", "peak_acceleration", "limits_ok"}


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_move_json_has_the_promised_keys(capsys):
    code, out, err = run(capsys, "move", "--to", "1", "--time", "0.8", "--json")
    assert code == 0 and err == ""
    data = json.loads(out)
    assert KEYS <= data.keys()
    assert data["generator"] == "ptos" and data["limits_ok"] is True
    assert data["window_s"] == pytest.approx(0.8 + 0.5)
    assert data["error_at_deadline_m"] < 1e-3
    assert Axis().min_time(0, 0, 1) - 0.01 < data["arrival_s"] < 0.45


def test_move_without_deadline_has_a_bound_for_every_generator(capsys):
    for gen in ("ptos", "tompc", "eompc", "ruckig"):
        code, out, _ = run(capsys, "move", "--generator", gen, "--to", "1", "--json")
        data = json.loads(out)
        assert code == 0 and data["bound_kJ"] is not None and data["gap"] >= -1e-3, gen


def test_interrupt_is_one_line_and_exit_130(capsys, monkeypatch):
    import eomotion.analysis.moves

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(eomotion.analysis.moves, "simulate", interrupted)
    code, _, err = run(capsys, "move", "--to", "1")
    assert code == 130 and err.strip() == "eomotion: interrupted"


def test_interrupt_while_building_the_parser_is_one_line(capsys, monkeypatch):
    """Ctrl-C while the library loads (the parser imports it) is one line, exit 130."""
    import eomotion.cli.app as cli

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", interrupted)
    code, out, err = run(capsys, "move", "--to", "1")
    assert code == 130 and err.strip() == "eomotion: interrupted" and out == ""


def test_move_without_deadline_has_no_error_at_a_deadline(capsys):
    code, out, _ = run(capsys, "move", "--from", "0.5", "--to", "-0.5", "--v0", "1", "--json")
    data = json.loads(out)
    assert code == 0 and data["deadline_s"] is None and data["error_at_deadline_m"] is None
    assert data["final_error_m"] <= 1e-3


def test_move_readable_summary(capsys):
    code, out, _ = run(capsys, "move", "--to", "0.7")
    assert code == 0 and "arrival" in out and "kJ" in out and "respected" in out


def test_move_plot_is_written_and_never_overwritten(capsys, tmp_path):
    path = tmp_path / "m.png"
    assert run(capsys, "move", "--to", "1", "--plot", str(path))[0] == 0
    assert path.read_bytes()[:4] == b"\x89PNG"
    before = path.stat().st_mtime_ns
    code, _, err = run(capsys, "move", "--to", "1", "--plot", str(path))
    assert code == 2 and "exists" in err and path.stat().st_mtime_ns == before
    assert run(capsys, "move", "--to", "1", "--plot", str(path), "--force")[0] == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.png"]


@pytest.mark.parametrize("argv,needle", [
    (["move", "--generator", "nope", "--to", "1"], "--generator"),
    (["move", "--to", "2.5"], "--to"),
    (["move", "--to", "nan"], "--to"),
    (["move", "--to", "1", "--from", "inf"], "--from"),
    (["move", "--to", "1", "--time", "-0.5"], "--time"),
    (["move", "--to", "1", "--v0", "4"], "--v0"),
    (["move", "--to", "1", "--amax", "0"], "amax"),
    (["move", "--to", "1", "--plot", "/nonexistent-dir/x.png"], "nonexistent-dir"),
    (["move", "--to", "1", "--power-model", "/nonexistent.json"], "nonexistent.json"),
    (["move", "--to", "1", "--bandwidth", "1000"], "bandwidth"),
    (["move", "--to", "1", "--time", "1e6"], "--time"),
    (["move", "--to", "1", "--time", "2", "--window", "0.3"], "--window"),
    (["move"], "--to"),
    (["dance"], "dance"),
    (["move", "--to", "1", "--generator", "eompc", "--backend", "gurobi"], "--backend"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and needle in err and "Traceback" not in err


@pytest.mark.parametrize("gen", ["tompc", "eompc"])
def test_move_with_the_mpc_generators(capsys, gen):
    code, out, _ = run(capsys, "move", "--generator", gen, "--to", "1", "--time", "0.8", "--json")
    data = json.loads(out)
    assert code == 0 and KEYS <= data.keys() and data["generator"] == gen and data["limits_ok"]
    assert data["error_at_deadline_m"] < 1e-3
    if gen == "eompc":  # just in time, not early
        assert 0.75 < data["arrival_s"] <= 0.8
    else:
        assert data["arrival_s"] < 0.45


def test_bench_quick_json(capsys):
    code, out, _ = run(capsys, "bench", "--quick", "--json")
    data = json.loads(out)
    assert code == 0
    rows = {(r["generator"], r["backend"]) for r in data["rows"]}
    assert {("EOMPC", "daqp"), ("TOMPC", "daqp")} <= rows
    for r in data["rows"]:
        assert 0 < r["median_us"] <= r["p99_us"] <= r["max_us"] and r["qps_mean"] >= 1.0


def test_tune_peos_small_budget_writes_tables_and_never_overwrites(capsys, tmp_path):
    out = tmp_path / "t.json"
    figs = tmp_path / "figs"
    figs.mkdir()
    code, stdout, _ = run(capsys, "tune-peos", "--generations", "2", "--population", "60",
                          "--seed", "4", "--out", str(out), "--plot", str(figs))
    assert code == 0 and "wrote" in stdout
    data = json.loads(out.read_text())
    assert data["kind"] == "eomotion.PEOSTables" and data["meta"]["seed"] == 4
    assert sorted(p.name for p in figs.iterdir()) == ["peos_amax.png", "peos_pareto.png",
                                                       "peos_vmax.png"]
    before = out.read_bytes()
    code, _, err = run(capsys, "tune-peos", "--generations", "2", "--out", str(out))
    assert code == 2 and "exists" in err and out.read_bytes() == before
    code, shown, _ = run(capsys, "tables", "show", str(out))
    assert code == 0 and "â [m/s²]" in shown and "seed 4" in shown
    code, moved, _ = run(capsys, "move", "--generator", "peos", "--tables", str(out), "--to",
                         "0.5", "--time", "1.0", "--json")
    assert code == 0 and json.loads(moved)["generator"] == "peos"


def test_tune_peos_interrupted_says_how_to_resume(capsys, tmp_path, monkeypatch):
    import eomotion.generators.peos.tuning

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(eomotion.generators.peos.tuning, "tune", interrupted)
    out = tmp_path / "t.json"
    code, _, err = run(capsys, "tune-peos", "--out", str(out))
    assert code == 130 and "nothing kept" in err and not out.exists()


def test_tables_show_the_shipped_ones(capsys):
    code, out, _ = run(capsys, "tables", "show")
    assert code == 0 and "seed 0" in out and "50 x 200" in out


@pytest.mark.parametrize("argv,needle", [
    (["tune-peos", "--generations", "0", "--out", "OUT"], "generations"),
    (["tune-peos", "--population", "x", "--out", "OUT"], "--population"),
    (["tune-peos", "--out", "/nonexistent-dir/t.json"], "nonexistent-dir"),
    (["tables", "show", "BAD"], "BAD"),
    (["move", "--generator", "peos", "--tables", "BAD", "--to", "1", "--time", "1"], "BAD"),
])
def test_peos_bad_input_is_one_line_and_exit_2(capsys, tmp_path, argv, needle):
    bad = tmp_path / "bad.json"
    bad.write_text("{broken")
    argv = [str(tmp_path / "o.json") if a == "OUT" else str(bad) if a == "BAD" else a
            for a in argv]
    needle = "bad.json" if needle == "BAD" else needle
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and needle in err


def test_console_script_entry_point():
    proc = subprocess.run([sys.executable, "-m", "eomotion.cli", "move", "--to", "0.3",
                           "--json"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0 and json.loads(proc.stdout)["generator"] == "ptos"
    bad = subprocess.run([sys.executable, "-m", "eomotion.cli.app", "move", "--to", "9"],
                         capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_move_adapt_reports_the_estimate_and_needs_eompc(capsys):
    code, out, err = run(capsys, "move", "--generator", "eompc", "--to", "1", "--time", "0.8",
                         "--adapt", "--json")
    assert code == 0 and err == ""
    data = json.loads(out)
    est = data["estimate"]
    assert set(est) == {"c0", "c1", "c2", "c3"} and data["reweights"] >= 1
    # the meter is Table 1's physics: the estimate stays near it
    assert est["c3"] == pytest.approx(0.005, rel=0.1) and est["c0"] == pytest.approx(0.12, rel=0.05)
    assert data["error_at_deadline_m"] < 1e-3
    code, out, err = run(capsys, "move", "--to", "1", "--adapt")
    assert code == 2 and out == "" and "--adapt" in err and len(err.strip().splitlines()) == 1


def test_tables_show_prints_the_velocity_slices_or_the_rest_note(capsys):
    from pathlib import Path

    code, out, _ = run(capsys, "tables", "show")
    assert code == 0 and "v0 = -3 m/s" in out and "v0 = 3 m/s" in out and "note" not in out
    old = Path(__file__).parent / "data" / "peos_tables_v1.json"
    code, out, _ = run(capsys, "tables", "show", str(old))
    assert code == 0 and "tuned on moves from rest" in out and "v0 =" not in out
    code, out, err = run(capsys, "move", "--generator", "peos", "--tables", str(old), "--to", "1",
                         "--time", "1", "--json")
    assert code == 0 and json.loads(out)["error_at_deadline_m"] < 1e-3
    assert err.startswith("eomotion: note: --tables") and "from rest" in err
    assert len(err.strip().splitlines()) == 1
