"""Studies: the spec, pure tasks, the Dask runner (real scheduler and workers), the report."""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from eomotion.badminton.rally import RallySettings, RunSettings, make_scenario, run_generator
from eomotion.badminton.vision import REGIMES
from eomotion.cli.app import main
from eomotion.core.power import PowerModel
from eomotion.loop.sim import Plant
from eomotion.study import report, runner
from eomotion.study.spec import DEFAULTS, EXAMPLE, FACTORS, StudySpec, from_dict, parse
from eomotion.study.task import model_power, power_signs, run_task

ROOT = Path(__file__).resolve().parents[1]
SMALL = """
[study]
generators = ["EOMPC", "PEOS", "TOMPC", "PTOS"]
samples = 3
hits = 3
[factors]
mass_ratio = [1.0, 1.2]
vision = ["default", "paper"]
"""


def _content(table):
    """The results without ``wall_time_s`` (the one column allowed to differ between runs)."""
    return table.drop_columns(["wall_time_s"]).to_pydict()


# -- the spec ---------------------------------------------------------------------------------

def test_example_ships_and_parses():
    assert (ROOT / "examples" / "study.toml").read_text(encoding="utf-8") == EXAMPLE
    spec = parse(EXAMPLE)
    assert spec.generators == ("EOMPC", "PEOS", "TOMPC", "PTOS")
    assert spec.samples == 200 and spec.hits == 84
    assert spec.levels("mass_ratio") == (0.8, 1.0, 1.2)
    assert spec.levels("vision") == ("default", "paper")
    assert spec.levels("coulomb") == (DEFAULTS["coulomb"],)  # left out: the default
    assert spec.tasks == 200 * 6 and len(spec.combos()) == 6


@pytest.mark.parametrize("text, key", [
    ("[study]\ngenerators=['EOMPC']\nsamples=0", "study.samples"),
    ("[study]\ngenerators=['EOMPC']\nsamples='3'", "study.samples"),
    ("[study]\ngenerators=['EOMPC']\nsamples=3\nhits=0", "study.hits"),
    ("[study]\ngenerators=['EOMPC', 'FOO']\nsamples=3", "study.generators"),
    ("[study]\ngenerators=['EOMPC', 'EOMPC']\nsamples=3", "study.generators"),
    ("[study]\ngenerators=[]\nsamples=3", "study.generators"),
    ("[study]\nsamples=3", "study.generators"),
    ("[study]\ngenerators=['EOMPC']\nsamples=3\nseed=1", "study.seed"),
    ("[study]\ngenerators=['EOMPC']\nsamples=3\n[factors]\nmass=[1.0]", "factors.mass"),
    ("[study]\ngenerators=['EOMPC']\nsamples=3\n[factors]\nmass_ratio=[0.1]",
     "factors.mass_ratio"),
    ("[study]\ngenerators=['EOMPC']\nsamples=3\n[factors]\nmass_ratio=[nan]",
     "factors.mass_ratio"),
    ("[study]\ngenerators=['EOMPC']\nsamples=3\n[factors]\nmass_ratio=[1.0, 1.0]",
     "factors.mass_ratio"),
    ("[study]\ngenerators=['EOMPC']\nsamples=3\n[factors]\nmass_ratio=[]",
     "factors.mass_ratio"),
    ("[study]\ngenerators=['EOMPC']\nsamples=3\n[factors]\nvision=['fog']", "factors.vision"),
    ("[study]\ngenerators=['EOMPC']\nsamples=3\n[factors]\ncoulomb=[true]", "factors.coulomb"),
    ("[study]\ngenerators=['EOMPC']\nsamples=3\n[factors]\npower_model_error=[0.95]",
     "factors.power_model_error"),
    ("[other]\nx=1", "other"),
    ("[factors]\nvision=['paper']", "[study]"),
    ("[study\n", "TOML"),
])
def test_bad_spec_names_the_key(text, key):
    with pytest.raises((ValueError, TypeError), match=key.replace("[", r"\[").replace("]", r"\]")):
        parse(text)


levels = st.lists(st.sampled_from([0.5, 0.8, 1.0, 1.2, 2.0]), min_size=1, max_size=3,
                  unique=True)


@given(mass=levels, vision=st.lists(st.sampled_from(list(REGIMES)), min_size=1, max_size=3,
                                    unique=True),
       samples=st.integers(1, 500), gens=st.lists(st.sampled_from(["EOMPC", "PEOS", "PTOS"]),
                                                   min_size=1, max_size=3, unique=True))
def test_spec_round_trip_and_crossing(mass, vision, samples, gens):
    spec = StudySpec(generators=tuple(gens), samples=samples,
                     factors=(("mass_ratio", tuple(mass)), ("vision", tuple(vision))))
    again = from_dict(json.loads(json.dumps(spec.to_dict())))
    assert again == spec and again.digest() == spec.digest()
    combos = spec.combos()
    assert len(combos) == len(mass) * len(vision) and spec.tasks == samples * len(combos)
    assert len({tuple(sorted(c.items())) for c in combos}) == len(combos)  # all distinct
    assert all(set(c) == set(FACTORS) for c in combos)


# -- the task -----------------------------------------------------------------------------

def test_power_model_error_is_signed_per_coefficient():
    for sample in range(20):
        signs = power_signs(sample)
        assert signs == power_signs(sample) and set(signs) <= {-1, 1}
        true = PowerModel.table1()
        m = model_power(true, 0.2, signs)
        for c, s in zip(("c1", "c2", "c3"), signs):
            assert getattr(m, c) == pytest.approx(getattr(true, c) * (1 + 0.2 * s))
        assert m.c0 == true.c0
    assert len({power_signs(s) for s in range(40)}) > 1  # drawn, not fixed


def test_task_is_the_rally_and_pure():
    """The nominal task's figures are the rally's own; a task repeated gives the same rows."""
    spec = parse(SMALL)
    rows = run_task(spec, 1, 0)
    again = run_task(spec, 1, 0)
    strip = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]
    assert strip == [{k: v for k, v in r.items() if k != "wall_time_s"} for r in again]
    settings = RallySettings(hits=3, seed=1)
    hits = make_scenario(settings)
    for r in rows:
        direct = run_generator(r["generator"], hits, settings)
        assert r["energy_kJ"] == direct.energy_kJ
        assert r["misses"] == sum(h.error_ref > 0.03 for h in direct.hits)
        assert r["mass_ratio"] == 1.0 and r["vision"] == "default"
    heavy = run_task(spec, 1, spec.combos().index(
        {**spec.combos()[0], "mass_ratio": 1.2}))
    direct = run_generator("PTOS", hits, settings, RunSettings(plant=Plant(mass_ratio=1.2)))
    assert next(r for r in heavy if r["generator"] == "PTOS")["energy_kJ"] == direct.energy_kJ
    with pytest.raises(ValueError, match="sample must be an integer in \\[0, 2\\]"):
        run_task(spec, 3, 0)
    with pytest.raises(ValueError, match="combo"):
        run_task(spec, 0, 4)


def test_default_vision_unchanged_and_paper_earlier():
    """``default`` is today's vision; ``paper`` starts from the opponent's hit, farther off."""
    d = make_scenario(RallySettings(hits=6, seed=2))
    p = make_scenario(RallySettings(hits=6, seed=2, vision="paper"))
    assert [h.t_hit for h in d] == [h.t_hit for h in p]  # the same shots and pauses
    assert all(hp.est_t[0] < hd.est_t[0] for hd, hp in zip(d, p))
    err_d = np.median([abs(h.est_y[0] - h.y_true) for h in d])
    err_p = np.median([abs(h.est_y[0] - h.y_true) for h in p])
    assert err_p > 3 * err_d
    with pytest.raises(ValueError, match="vision must be one of default, paper, poor"):
        RallySettings(vision="fog")


# -- the folder ---------------------------------------------------------------------------

def test_folder_rules(tmp_path):
    spec = parse(SMALL)
    out = tmp_path / "s"
    runner.prepare(spec, out)
    runner.write_part(out, 0, 1, run_task(spec, 0, 1))
    assert runner.done_tasks(out) == {(0, 1)}
    assert not [f for f in (out / runner.RESULTS).iterdir() if f.name.startswith(".")]
    (out / runner.RESULTS / ".part-s000000-c00002.parquet.abcd1234.tmp").write_bytes(b"x")
    (out / "notes.txt").write_text("mine")
    assert runner.done_tasks(out) == {(0, 1)}  # the half-written part is not a task done
    # ... and only a run removes it, at its start (a reader must not: a run may be writing)
    assert (out / runner.RESULTS / ".part-s000000-c00002.parquet.abcd1234.tmp").exists()
    runner._remove_leftovers(out)
    assert not [f for f in (out / runner.RESULTS).iterdir() if f.name.startswith(".")]
    assert runner.prepare(spec, out) == out  # same spec: resume
    more = parse(SMALL.replace("samples = 3", "samples = 4"))
    assert runner.prepare(more, out) == out  # more samples: the study grows, parts stay
    assert runner.read_spec(out) == more and runner.done_tasks(out) == {(0, 1)}
    other = parse(SMALL.replace("hits = 3", "hits = 6"))
    with pytest.raises(ValueError, match=r"another spec \(hits 3 -> 6; only more samples.*--force"):
        runner.prepare(other, out)
    runner.prepare(other, out, force=True)
    assert runner.done_tasks(out) == set() and (out / "notes.txt").read_text() == "mine"
    assert runner.read_spec(out) == other
    foreign = tmp_path / "f"
    foreign.mkdir()
    (foreign / "x").write_text("x")
    with pytest.raises(ValueError, match="holds no study"):
        runner.prepare(spec, foreign, force=True)


def test_growth_is_more_samples_or_more_levels_only():
    base = parse(SMALL)
    grown = [SMALL.replace("samples = 3", "samples = 9"),
             SMALL.replace("[1.0, 1.2]", "[0.8, 1.0, 1.2]"),
             SMALL.replace("[1.0, 1.2]", "[1.2, 1.0]"),  # the same levels in another order
             SMALL + "coulomb = [0.0, 0.5]\n"]  # a factor that had its default as level
    for text in grown:
        assert parse(text).growth_problem(base) is None, text
    refused = {SMALL.replace("samples = 3", "samples = 2"): "samples 3 -> 2",
               SMALL.replace("hits = 3", "hits = 4"): "hits 3 -> 4",
               SMALL.replace('"PTOS"]', '"PTOS", "RUCKIG"]'): "generators",
               SMALL.replace('"TOMPC", "PTOS"', '"PTOS", "TOMPC"'): "generators",
               SMALL.replace("[1.0, 1.2]", "[1.0, 1.3]"): "factors.mass_ratio drops [1.2]",
               SMALL + "coulomb = [0.5]\n": "factors.coulomb drops [0.0]"}
    for text, why in refused.items():
        assert why in parse(text).growth_problem(base), text


def _stored_study(tmp_path, text: str, name: str = "s") -> Path:
    """A study folder with every task of ``text`` run in this process (no cluster)."""
    spec = parse(text)
    out = tmp_path / name
    runner.prepare(spec, out)
    for s in range(spec.samples):
        for c in range(len(spec.combos())):
            runner.write_part(out, s, c, run_task(spec, s, c))
    return out


GROW = """
[study]
generators = ["PTOS"]
samples = 2
hits = 2
[factors]
mass_ratio = [1.0]
vision = ["default", "paper"]
"""


def test_a_study_grows_running_only_the_new_tasks(tmp_path):
    """Regression: more samples and a new level were refused as "another spec". Now only
    the missing tasks run (on Dask), the stored parts stay byte for byte, and the rows are
    those of the grown spec's tasks run directly (the oracle), in the spec's order."""
    out = _stored_study(tmp_path, GROW)
    before = {p.name: p.read_bytes() for p in (out / runner.RESULTS).iterdir()}
    grown = parse(GROW.replace("samples = 2", "samples = 3").replace("[1.0]", "[0.8, 1.0]"))
    run = runner.run_study(grown, out, workers=1, progress=False)
    assert (run.skipped, run.done, run.total) == (4, 8, 12)
    for name, data in before.items():
        assert (out / runner.RESULTS / name).read_bytes() == data
    # the old combinations keep their numbers (mass 1.0: 0, 1); the new ones follow
    table = runner.read_combos(out)
    assert [(c["mass_ratio"], c["vision"]) for c in table] == [
        (1.0, "default"), (1.0, "paper"), (0.8, "default"), (0.8, "paper")]
    assert grown.combos()[0]["mass_ratio"] == 0.8  # ... which is not the spec's own order
    assert runner.done_tasks(out) == {(s, c) for s in range(3) for c in range(4)}
    rows = runner.load_results(out)
    direct = [r for s in range(3) for c in range(4) for r in run_task(grown, s, c)]
    strip = ("wall_time_s", "combo")
    assert rows.drop_columns(list(strip)).to_pylist() == [
        {k: v for k, v in r.items() if k not in strip} for r in direct]
    for r in rows.to_pylist():  # a row's combo is its part's: the folder's numbering
        c = table[r["combo"]]
        assert (c["mass_ratio"], c["vision"]) == (r["mass_ratio"], r["vision"])
    assert runner.run_study(grown, out, workers=1, progress=False).done == 0


def test_report_counts_misses_per_rally_and_warns_below_min_samples(tmp_path, capsys):
    """Regression: a 2-hit study's header said "misses / 84" (scaled to 84 hits) and its
    intervals from 2 samples came without a word."""
    out = _stored_study(tmp_path, GROW.replace("samples = 2", "samples = 3"))
    summary = report.summarise(out)
    table = report.format_table(summary)
    assert "misses / 2 (95 % CI)" in table and "/ 84" not in table
    rows = runner.load_results(out).to_pydict()
    per_sample = [np.mean([m for m, s in zip(rows["misses"], rows["sample"]) if s == k])
                  for k in range(3)]
    assert summary["generators"]["PTOS"]["misses_per_rally"]["mean"] == pytest.approx(
        np.mean(per_sample))
    assert summary["samples"] == 3 and len(summary["warnings"]) == 1
    assert "only 3 samples" in summary["warnings"][0]
    assert "warning: only 3 samples" in table
    assert main(["study", str(out), "--report"]) == 0
    assert "warning: only 3 samples" in capsys.readouterr().out
    assert "warning: only 3 samples" in (out / "report.html").read_text()
    assert report.sample_warning(report.MIN_SAMPLES) is None
    assert report.sample_warning(report.MIN_SAMPLES - 1) is not None


def test_cli_one_line_errors(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[study]\ngenerators=['EOMPC']\nsamples=-1\n")
    cases = [["study", str(bad), "--out", str(tmp_path / "o")],
             ["study", str(tmp_path), "--report"],
             ["study", str(bad)],
             ["study", str(ROOT / "examples" / "study.toml"), "--out", str(tmp_path / "o2"),
              "--scheduler", "nowhere"]]
    expect = ["study.samples", "not a study folder", "--out DIR is required", "scheduler"]
    for argv, word in zip(cases, expect):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err and word in err, err
    assert main(["study", "--example"]) == 0
    assert capsys.readouterr().out == EXAMPLE


# -- on Dask, with real parts ---------------------------------------------------------------

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


def test_distributed_kill_worker_equals_local_and_resume(tmp_path):
    """A scheduler and two workers on 127.0.0.1; one killed midway; rows equal a
    LocalCluster run, and again a run interrupted at half (one worker) and resumed (two)."""
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SMALL)
    spec = parse(spec_path.read_text())
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    sched = _dask("scheduler", "--host", "127.0.0.1", "--port", str(port),
                  "--no-dashboard")
    workers = []
    try:
        for i in range(2):
            # a scratch folder each: workers sharing the default one clean up each other's
            # files as they start (a FileNotFoundError now and then)
            workers.append(_dask("worker", address, "--nthreads", "1", "--host", "127.0.0.1",
                                 "--no-dashboard", "--no-nanny", "--local-directory",
                                 str(tmp_path / f"worker{i}")))
        from distributed import Client

        deadline = time.monotonic() + 60
        with Client(address, timeout=60) as c:
            while len(c.scheduler_info(n_workers=-1)["workers"]) < 2:
                assert time.monotonic() < deadline, "the workers did not connect"
                time.sleep(0.2)
        out = tmp_path / "remote"
        cli = subprocess.Popen([sys.executable, "-m", "eomotion.cli", "study", str(spec_path),
                                "--out", str(out), "--scheduler", address],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # kill a worker as soon as the first result is stored (on an idle machine the
        # twelve small tasks can finish within a few hundred milliseconds)
        while len(runner.done_tasks(out)) < 1 and cli.poll() is None:
            time.sleep(0.005)
        assert cli.poll() is None, ("the study ended before a worker could be killed",
                                    cli.communicate()[1][-300:])
        _stop(workers[0])
        _, stderr = cli.communicate(timeout=300)
        assert cli.returncode == 0, stderr
        assert "Traceback" not in stderr
        assert runner.done_tasks(out) == {(s, c) for s in range(3) for c in range(4)}
    finally:
        for p in [*workers, sched]:
            _stop(p)
    remote = runner.load_results(out)
    local = tmp_path / "local"
    runner.run_study(spec, local, workers=2, progress=False)
    assert _content(runner.load_results(local)) == _content(remote)
    assert remote.num_rows == spec.tasks * len(spec.generators)
    resumed = tmp_path / "resumed"
    first = runner.run_study(spec, resumed, workers=1, progress=False, limit=spec.tasks // 2)
    assert first.done == spec.tasks // 2
    second = runner.run_study(spec, resumed, workers=2, progress=False)
    assert (second.skipped, second.done) == (spec.tasks // 2, spec.tasks - spec.tasks // 2)
    assert _content(runner.load_results(resumed)) == _content(remote)
    # the report from the stored results alone, with no NaN and the paired savings
    assert main(["study", str(out), "--report"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["savings"]) == {"EOMPC_vs_PTOS", "EOMPC_vs_PEOS"}
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 3
    for g in spec.generators:
        ci = summary["generators"][g]["energy_kJ"]
        assert ci["low"] <= ci["mean"] <= ci["high"]


def test_lost_scheduler_keeps_what_is_stored_and_resumes(tmp_path):
    """The scheduler killed midway: the study stops with one line (no traceback, no hang),
    every part stored before stays, and the same command with a local cluster finishes the
    study with the rows of an uninterrupted run."""
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SMALL.replace("samples = 3", "samples = 6"))
    spec = parse(spec_path.read_text())
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    sched = _dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
    worker = _dask("worker", address, "--nthreads", "1", "--host", "127.0.0.1",
                   "--no-dashboard", "--no-nanny", "--local-directory", str(tmp_path / "w"))
    out = tmp_path / "remote"
    try:
        from distributed import Client

        deadline = time.monotonic() + 60
        with Client(address, timeout=60) as c:
            while len(c.scheduler_info(n_workers=-1)["workers"]) < 1:
                assert time.monotonic() < deadline, "the worker did not connect"
                time.sleep(0.2)
        cli = subprocess.Popen([sys.executable, "-m", "eomotion.cli", "study", str(spec_path),
                                "--out", str(out), "--scheduler", address],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        give_up = time.monotonic() + 120
        while len(runner.done_tasks(out)) < 2 and cli.poll() is None:
            assert time.monotonic() < give_up, "no task stored in 120 s"
            time.sleep(0.005)
        assert cli.poll() is None, ("the study ended before the scheduler could be killed",
                                    cli.communicate()[1][-300:])
        _stop(sched)
        stored = {p.name: p.read_bytes() for p in (out / runner.RESULTS).iterdir()}
        _, stderr = cli.communicate(timeout=120)  # no hang: it gives up on the scheduler
    finally:
        for p in (worker, sched):
            _stop(p)
    assert cli.returncode != 0
    lines = [x for x in stderr.splitlines() if x.startswith("eomotion:")]
    assert "Traceback" not in stderr and len(lines) == 1, stderr[-3000:]
    assert "rerun the same command" in lines[0]
    done = runner.done_tasks(out)
    assert 2 <= len(done) < spec.tasks
    for name, data in stored.items():  # nothing stored is lost or changed
        assert (out / runner.RESULTS / name).read_bytes() == data
    resumed = runner.run_study(spec, out, workers=2, progress=False)
    assert resumed.skipped == len(done) and resumed.skipped + resumed.done == spec.tasks
    fresh = tmp_path / "fresh"
    runner.run_study(spec, fresh, workers=2, progress=False)
    assert _content(runner.load_results(out)) == _content(runner.load_results(fresh))


# -- the statistics ----------------------------------------------------------------------

@given(st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=1, max_size=40))
def test_interval_contains_mean(values):
    ci = report.interval(np.array(values))
    assert ci["n"] == len(values)
    assert ci["low"] <= ci["mean"] + 1e-9 * (1 + abs(ci["mean"]))
    assert ci["mean"] <= ci["high"] + 1e-9 * (1 + abs(ci["mean"]))
    assert all(math.isfinite(ci[k]) for k in ("mean", "low", "high"))


def test_interval_covers_known_mean():
    """Oracle: a normal sample's 95 % interval covers the true mean in about 95 % of draws."""
    rng = np.random.default_rng(7)
    hits = sum(lo <= 1.0 <= hi for lo, hi in (
        (c["low"], c["high"]) for c in (report.interval(rng.normal(1.0, 0.5, 60))
                                        for _ in range(200))))
    assert 0.88 <= hits / 200 <= 0.99


def _coverage(draw, mean: float, n: int, trials: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    cover = 0
    for _ in range(trials):
        ci = report.interval(draw(rng, n))
        cover += ci["low"] <= mean <= ci["high"]
    return cover / trials


def test_interval_holds_at_small_samples():
    """Regression: the percentile bootstrap's "95 %" interval of 3 samples covered the true
    mean of normal values in about 75 % of draws. The Student-t interval covers 95 % at any n
    (exact for normal values: 1500 seeded draws, binomial spread ±1.1 %)."""
    def normal(rng, n):
        return rng.normal(3.0, 2.0, n)

    for n in (3, 5):
        assert 0.93 <= _coverage(normal, 3.0, n, 1500, seed=n) <= 0.97


def test_min_samples_is_where_skewed_values_are_covered():
    """Why the warning starts below ``MIN_SAMPLES``: rare counts (per-sample misses, Poisson
    of mean 0.5) and exponential values are covered >= 90 % from there on, far less at 3."""
    def rare(rng, n):
        return rng.poisson(0.5, n).astype(float)

    def skewed(rng, n):
        return rng.exponential(1.0, n)

    n = report.MIN_SAMPLES
    assert _coverage(rare, 0.5, n, 1500, seed=1) >= 0.90
    assert _coverage(skewed, 1.0, n, 1500, seed=2) >= 0.88
    assert _coverage(rare, 0.5, 3, 1500, seed=3) < 0.85


def test_rally_vision_option(tmp_path, capsys):
    assert main(["rally", "--vision", "fog"]) == 2
    assert "--vision" in capsys.readouterr().err
    out = tmp_path / "r"
    assert main(["rally", "--vision", "paper", "--hits", "2", "--generators", "PTOS",
                 "--no-bound", "--workers", "1", "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["settings"]["vision"] == "paper"
    direct = run_generator("PTOS", make_scenario(RallySettings(hits=2, vision="paper")),
                           RallySettings(hits=2, vision="paper"))
    assert summary["generators"]["PTOS"]["energy_kJ"] == pytest.approx(direct.energy_kJ,
                                                                        rel=1e-12)


@pytest.mark.slow
def test_power_model_error_retunes_peos_and_moves_eompc():
    """Re-tuning on Table 1 gives the shipped tables (oracle); a 30 % error changes the
    tables and EOMPC's energy, not the scenario, and the meter stays Table 1."""
    from eomotion.generators.peos.tables import PEOSTables
    from eomotion.study.task import _peos_tables

    shipped = PEOSTables.default()
    again = _peos_tables(PowerModel.table1())
    assert np.array_equal(again.amax, shipped.amax) and np.array_equal(again.vmax, shipped.vmax)
    spec = parse(SMALL.replace('vision = ["default", "paper"]',
                               "power_model_error = [0.0, 0.3]"))
    exact, wrong = run_task(spec, 0, 0), run_task(spec, 0, 1)
    assert [r["power_model_error"] for r in wrong] == [0.3] * 4
    by = {r["generator"]: r for r in exact}
    changed = {r["generator"] for r in wrong if r["energy_kJ"] != by[r["generator"]]["energy_kJ"]}
    assert {"EOMPC", "PEOS"} <= changed and not changed & {"PTOS", "TOMPC"}
