"""The rally: end to end through the CLI, determinism, calibration, faults, outputs."""

import csv
import json
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from eomotion import PowerModel
from eomotion.badminton.play import play, write_results
from eomotion.badminton.rally import Hit, RallySettings, RunSettings, make_scenario, run_generator
from eomotion.badminton.table3 import summary
from eomotion.cli.app import main
from eomotion.generators.mpc.condensed import CondensedQP, QPStatus

P = PowerModel.table1()


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs, self.tags = [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        for k, v in attrs:
            if k in ("src", "href"):
                self.refs.append(v)


@pytest.fixture(scope="module")
def short_rally(tmp_path_factory):
    out = tmp_path_factory.mktemp("rally") / "out"
    code = main(["rally", "--hits", "4", "--seed", "3", "--out", str(out), "--json"])
    assert code == 0
    return out


def test_short_rally_end_to_end(short_rally, capsys):
    names = {p.name for p in short_rally.iterdir()}
    assert {"hits.csv", "summary.json", "energy.csv", "report.html", "energy.png",
            "errors.png", "zoom_mpc.png", "zoom_peos.png", "zoom_ruckig.png"} <= names
    s = json.loads((short_rally / "summary.json").read_text())
    assert s["hits"] == 4 and s["seed"] == 3
    assert list(s["generators"]) == ["EOMPC", "PEOS", "TOMPC", "PTOS", "RUCKIG", "RUCKIG-JIT",
                                     "BOUND"]
    for g in s["generators"].values():
        assert {"energy_kJ", "loss_kJ", "missed_hits", "mean_abs_error_m",
                "max_abs_error_m"} <= g.keys()
    assert not [p for p in short_rally.parent.iterdir() if p.name.startswith(".")]


def test_report_is_valid_html_and_references_only_existing_files(short_rally):
    parser = _Links()
    parser.feed((short_rally / "report.html").read_text())
    assert parser.tags[0] == "html" and "table" in parser.tags and "img" in parser.tags
    assert parser.refs
    for ref in parser.refs:
        assert "://" not in ref and (short_rally / ref).is_file(), ref
    # a 4-hit rally is not the paper's series: the page names its scenario and says so
    page = (short_rally / "report.html").read_text()
    assert "Scenario: vision default, no drift, adapt off" in page
    assert "is not comparable (4 hits, not 84)" in page


def test_energy_recomputed_from_the_per_hit_csv(short_rally):
    """Windows from the CSV plus standby for the rest equal the reported totals."""
    s = json.loads((short_rally / "summary.json").read_text())
    with open(short_rally / "hits.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for name, g in s["generators"].items():
        mine = [r for r in rows if r["generator"] == name]
        windows = sum(float(r["window_s"]) for r in mine)
        energy = sum(float(r["window_energy_kJ"]) for r in mine)
        assert energy + P.c0 * (s["duration_s"] - windows) == pytest.approx(g["energy_kJ"],
                                                                            rel=1e-6)
        missed = sum(int(r["missed"]) for r in mine)
        assert missed == g["missed_hits"]


def test_same_seed_same_json(tmp_path):
    settings = RallySettings(hits=3, seed=5)
    a = play(settings, ["PTOS", "EOMPC"], workers=2)
    b = play(settings, ["PTOS", "EOMPC"], workers=1)
    assert json.dumps(a.summary) == json.dumps(b.summary)
    write_results(a, tmp_path / "a", report=False)
    write_results(b, tmp_path / "b", report=False)
    assert (tmp_path / "a" / "summary.json").read_bytes() == \
        (tmp_path / "b" / "summary.json").read_bytes()


def test_default_rally_ptos_is_calibrated_to_the_paper():
    """Calibration kept honest: PTOS within 10 % of the paper's 233 kJ, 84 hits in ~10 min."""
    settings = RallySettings()
    hits = make_scenario(settings)
    run = run_generator("PTOS", hits, settings)
    assert 0.9 * 233 <= run.energy_kJ <= 1.1 * 233
    assert 540 <= run.duration_s <= 660
    ttg = np.array([h.t_hit - h.est_t[0] for h in hits])
    assert np.mean((ttg >= 0.5) & (ttg <= 1.2)) >= 0.7
    ys = np.array([h.y_true for h in hits])
    assert ys.min() < -1.5 and ys.max() > 1.5


def test_qp_failures_mid_rally_are_absorbed_and_counted(monkeypatch):
    settings = RallySettings(hits=3, seed=1)
    hits = make_scenario(settings)
    real = CondensedQP.solve
    calls = {"n": 0}

    def flaky(self, *args, **kw):
        calls["n"] += 1
        if calls["n"] % 5 == 0:
            return QPStatus.FAILED, np.full(self.n, np.nan)
        return real(self, *args, **kw)

    monkeypatch.setattr(CondensedQP, "solve", flaky)
    run = run_generator("EOMPC", hits, settings)
    assert sum(h.fallback_steps for h in run.hits) > 0
    assert np.isfinite(run.energy_kJ)
    assert all(h.error_ref < 0.03 for h in run.hits)


def test_existing_results_are_never_overwritten(capsys, short_rally):
    before = (short_rally / "summary.json").read_bytes()
    code, _, err = run_cli(capsys, "rally", "--hits", "2", "--out", str(short_rally))
    assert code == 2 and "not empty" in err and len(err.strip().splitlines()) == 1
    assert (short_rally / "summary.json").read_bytes() == before


def test_force_replaces_the_rally_output_and_keeps_other_files(capsys, tmp_path):
    """Issue 10 item 11: --force must not delete files in the folder that are not rally output
    (details in tests/test_inputs.py); here through the CLI."""
    out = tmp_path / "r"
    out.mkdir()
    (out / "old.txt").write_text("x")
    (out / "summary.json").write_text("stale")
    code, _, _ = run_cli(capsys, "rally", "--hits", "2", "--generators", "ptos", "--out",
                         str(out), "--force")
    assert code == 0 and (out / "old.txt").read_text() == "x"
    assert json.loads((out / "summary.json").read_text())["hits"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


@pytest.mark.parametrize("argv,needle", [
    (["rally", "--hits", "0"], "hits"),
    (["rally", "--seed", "-1"], "seed"),
    (["rally", "--generators", "ptos,foo"], "--generators"),
    (["rally", "--workers", "0"], "--workers"),
    (["rally", "--homing", "0"], "--homing"),
    (["rally", "--tables", "/nonexistent.json"], "nonexistent.json"),
    (["rally", "--out", "."], "current folder"),
    (["rally", "--drift", "c2=+5%"], "c2"),
    (["rally", "--drift", "c3=fifty"], "c3=fifty"),
])
def test_bad_rally_arguments(capsys, tmp_path, argv, needle):
    extra = [] if "--out" in argv else ["--out", str(tmp_path / "x")]
    code, out, err = run_cli(capsys, *argv, *extra)
    assert code == 2 and out == "" and needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_tables_beyond_the_axis_fail_before_the_rally(capsys, tmp_path):
    from eomotion.generators.peos.tables import PEOSTables

    t = PEOSTables.default()
    big = PEOSTables(t.t_grid, t.y_grid, t.amax * 2, t.vmax, t.meta, v_grid=t.v_grid)
    path = big.save(tmp_path / "big.json")
    code, _, err = run_cli(capsys, "rally", "--hits", "2", "--tables", str(path), "--out",
                           str(tmp_path / "x"))
    assert code == 2 and "beyond this axis" in err and not (tmp_path / "x").exists()


def test_rally_settings_validation():
    with pytest.raises(ValueError, match="pause"):
        RallySettings(pause=(0.5, 2.0))


def test_default_output_folder_is_new_every_run(monkeypatch, tmp_path):
    from eomotion.badminton.play import new_output_folder

    monkeypatch.chdir(tmp_path)
    a = new_output_folder()
    a.mkdir(parents=True)
    b = new_output_folder()
    assert a != b and not b.exists() and Path(a).parent.name == "eomotion-out"


def _still_hit(index, y_true, est_y, *, after=()):
    """A hand-made hit whose estimates the robot cannot act on: all but the last say 0, and the
    last arrives 0.5 ms before the hit, after the generator's last step (10 ms period) before
    it; ``after`` are estimates (time after the hit [s], y [m]) that come too late to count.
    The robot waits at rest at home (0), so its position at the hit is exactly 0."""
    t0 = 10.0 * index + 0.5
    t_hit = t0 + 0.3
    est_t = list(t0 + 0.01 * np.arange(30)) + [t_hit - 5e-4] + [t_hit + dt for dt, _ in after]
    ys = [0.0] * 30 + [est_y] + [y for _, y in after]
    return Hit(index, "drive", t0 - 0.5, t_hit, y_true, np.array(est_t), np.array(ys),
               np.full(len(est_t), t_hit), 10.0 * (index + 1))


def test_a_miss_is_more_than_3_cm_from_the_last_estimate_before_the_hit():
    """The paper's measure (rally.py docstring): error against y_final, not the true point,
    and more than 3 cm. Hand-made hits with errors on either side of 3 cm, which scoring
    against y_true (or another tolerance, or a later estimate) would count differently."""
    hits = [_still_hit(0, 0.0, 0.0299, after=[(0.005, 0.5)]),  # hit: 2.99 cm; 0.5 m comes late
            _still_hit(1, 0.0, 0.0301),  # missed: 3.01 cm from y_final, though at y_true
            _still_hit(2, 0.05, 0.0),    # hit: at y_final, 5 cm from y_true
            _still_hit(3, 0.0, -0.05)]   # missed
    assert [h.y_final for h in hits] == [0.0299, 0.0301, 0.0, -0.05]
    settings = RallySettings(hits=4)
    run = run_generator("PTOS", hits, settings)
    assert [r.y_robot for r in run.hits] == [0.0] * 4
    np.testing.assert_allclose([r.error_ref for r in run.hits], [0.0299, 0.0301, 0.0, 0.05],
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose([r.error_true for r in run.hits], [0.0, 0.0, 0.05, 0.0],
                               rtol=0, atol=1e-12)
    row = summary({"PTOS": run}, settings)["generators"]["PTOS"]
    assert row["missed_hits"] == 2
    assert row["max_abs_error_m"] == pytest.approx(0.05, abs=1e-12)
    assert row["max_abs_error_true_m"] == pytest.approx(0.05, abs=1e-12)


def test_drift_meters_every_energy_with_the_drifting_model():
    """A standby that doubles linearly over the rally adds exactly c0·D/2 (D its length) to
    every generator's energy and to the bound's; a drift of nothing changes nothing."""
    from eomotion.badminton.rally import bound_run
    from eomotion.core.drift import Drift

    settings = RallySettings(hits=2, seed=1)
    hits = make_scenario(settings)
    length = hits[-1].t_next
    base = run_generator("PTOS", hits, settings)
    same = run_generator("PTOS", hits, settings, RunSettings(drift=Drift((), length)))
    up = run_generator("PTOS", hits, settings, RunSettings(drift=Drift((("c0", 1.0),), length)))
    assert same.energy_kJ == pytest.approx(base.energy_kJ, rel=1e-12)
    # steps use the coefficient at their start: the left-point rule is below the integral by
    # c0·(window time)·dt/(2D), a few 1e-6 kJ
    assert up.energy_kJ - base.energy_kJ == pytest.approx(P.c0 * length / 2, abs=1e-4)
    assert up.loss_kJ == pytest.approx(base.loss_kJ, abs=1e-4)
    b0 = bound_run(hits, settings)
    b1 = bound_run(hits, settings, drift=Drift((("c0", 1.0),), length))
    assert b1.energy_kJ - b0.energy_kJ == pytest.approx(P.c0 * length / 2, rel=1e-9)
    c3 = bound_run(hits, settings, drift=Drift((("c3", 0.5),), length))
    assert c3.loss_kJ > b0.loss_kJ  # the copper loss grew: so does the least loss


def test_rally_with_drift_and_adapt_through_the_cli(capsys, tmp_path):
    out = tmp_path / "r"
    code, text, err = run_cli(capsys, "rally", "--hits", "2", "--seed", "2", "--generators",
                              "EOMPC", "--no-bound", "--drift", "c3=+50%,c1=+20%", "--adapt",
                              "--out", str(out), "--json")
    assert code == 0, err
    summary_ = json.loads((out / "summary.json").read_text())
    assert summary_["drift"] == "c3=+50%,c1=+20%" and summary_["adapt"] is True
    assert np.isfinite(json.loads(text)["generators"]["EOMPC"]["energy_kJ"])
