"""The published PEOS (``peos-paper``), the paper scenario and the oracle rows (issue 23)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from eomotion.badminton.play import (
    default_generators,
        generator_names,
    known_generator,
    play,
)
from eomotion.badminton.rally import (
    MISS_TOL,
    RallySettings,
    RunSettings,
    bound_run,
    make_scenario,
    run_generator,
)
from eomotion.badminton.table3 import (
    SCENARIOS,
    format_table,
    gap_split,
    oracle_base,
    paper_differences,
    summary,
)
from eomotion.cli import main
from eomotion.core.axis import Axis
from eomotion.generators import PEOS, GeneratorSpec
from eomotion.generators.peos.law import PAPER_LOOKUP_TOL
from eomotion.generators.peos.tables import PEOSTables
from eomotion.generators.peos.tuning import PAPER_T_GRID, PAPER_Y_GRID, TuneSettings, tune

# -- the published PEOS --------------------------------------------------------------------


def test_the_published_peos_is_the_papers_logic_on_the_papers_tables():
    gen = GeneratorSpec("peos-paper").build()
    assert isinstance(gen, PEOS)
    shipped = PEOSTables.paper()
    assert np.array_equal(gen.tables.amax, shipped.amax)
    assert np.array_equal(gen.tables.vmax, shipped.vmax)
    assert gen.tables.assumes_rest  # tuned from rest: the start velocity is ignored
    assert tuple(gen.tables.t_grid) == PAPER_T_GRID == (0.75, 1.0, 1.25, 1.5)
    assert tuple(gen.tables.y_grid) == PAPER_Y_GRID
    assert PAPER_Y_GRID == (0.4, 0.6, 0.8, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25)
    assert not gen.guard and not gen.brake_floor
    assert gen.retarget_tol == gen.retime_tol == PAPER_LOOKUP_TOL
    meta = gen.tables.meta["settings"]
    assert (meta["generations"], meta["population"], meta["neighbours"]) == (50, 200, 50)
    assert meta["v_grid"] is None and gen.tables.meta["seed"] == 0
    assert GeneratorSpec("peos-paper").label == "PEOS-PAPER"


def test_the_published_peos_looks_up_at_every_change_of_the_estimate():
    paper, ours = PEOS.paper(), PEOS()
    for gen in (paper, ours):
        gen.reset(0.0)
    for k in range(100):  # the estimate moves by 1 mm and its time by 1 ms every 10 ms
        if k % 10 == 0:
            target, t_hit = 1.0 + 1e-3 * (k // 10), 1.0 + 1e-3 * (k // 10)
        for gen in (paper, ours):
            gen.step(target, t_hit - k * 1e-3)
    assert paper.lookups == 10  # once per change, never for the time to go counting down
    assert ours.lookups == 1  # eomotion's PEOS: within 2 cm / 20 ms keeps its limits


def test_the_published_peos_holds_the_grid_edges_and_is_late_below_them():
    """Below the paper grid's 0.75 s the tables hold the 0.75-s limits and nothing guards:
    a 1 m move in 0.5 s (the axis needs 0.433 s) ends short; the guarded PEOS makes it."""
    axis = Axis()
    assert axis.min_time(0.0, 0.0, 1.0) < 0.45
    ends = {}
    for name, gen in (("paper", PEOS.paper(axis)), ("ours", PEOS(axis))):
        gen.reset(0.0)
        for k in range(500):
            sp = gen.step(1.0, 0.5 - k * 1e-3)
        ends[name] = sp.y
        assert gen.limits[0] <= axis.amax
    a_edge, v_edge = PEOSTables.paper().lookup(0.75, 1.0)
    assert PEOSTables.paper().lookup(0.5, 1.0) == (a_edge, v_edge)
    assert abs(ends["ours"] - 1.0) < MISS_TOL < abs(ends["paper"] - 1.0)


def test_the_shipped_paper_tables_are_the_papers_tuning_in_small():
    """The paper's settings with a small budget tune tables of the paper's shape (the full
    run is the slow test below)."""
    small = tune(TuneSettings.paper(generations=4, population=24, neighbours=10), rng=1)
    assert small.assumes_rest and small.amax.shape == (4, 9)
    assert TuneSettings.paper().v_grid is None
    assert TuneSettings.paper(population=10).population == 10


@pytest.mark.slow
def test_the_shipped_paper_tables_are_reproduced_by_their_tuning():
    again = tune(TuneSettings.paper(), rng=0)
    shipped = PEOSTables.paper()
    assert np.array_equal(again.amax, shipped.amax) and np.array_equal(again.vmax, shipped.vmax)


def test_tables_show_paper_prints_the_paper_grid(capsys):
    assert main(["tables", "show", "--paper"]) == 0
    out = capsys.readouterr().out
    assert "shipped paper tables" in out and "tuned on moves from rest" in out
    assert main(["tables", "show", "--paper", "x.json"]) == 2
    assert "give it or a file, not both" in capsys.readouterr().err


# -- scenarios and oracle names -------------------------------------------------------------


def test_the_paper_scenario_is_the_papers_four_under_the_paper_vision():
    paper = SCENARIOS["paper"]
    assert paper.vision == "paper"
    assert paper.generators == ("EOMPC", "PEOS-PAPER", "TOMPC", "PTOS")
    assert SCENARIOS["default"].generators == ("EOMPC", "PEOS", "TOMPC", "PTOS")
    assert default_generators("paper") == paper.generators
    assert "PEOS-PAPER" in generator_names()
    assert "PEOS-PAPER" not in default_generators()  # the default rally stays as it was
    assert default_generators()[:4] == ("EOMPC", "PEOS", "TOMPC", "PTOS")


def test_oracle_names():
    assert oracle_base("EOMPC-ORACLE") == "EOMPC"
    assert oracle_base("PEOS-PAPER-ORACLE") == "PEOS-PAPER"
    assert oracle_base("EOMPC") is None and oracle_base("-ORACLE") is None
    assert oracle_base("compiled:out-ORACLE") is None  # an export's folder, not an oracle
    assert known_generator("TOMPC-ORACLE") and not known_generator("NOPE-ORACLE")


def test_the_paper_vision_is_comparable_with_table_3():
    assert paper_differences(RallySettings(vision="paper")) == []
    assert paper_differences(RallySettings(vision="default")) == []
    assert paper_differences(RallySettings(vision="poor")) == ["vision poor"]


def test_a_scenario_with_another_vision_is_refused_by_name():
    with pytest.raises(ValueError, match=r"^scenario 'paper' plays vision 'paper', got "
                                         r"settings.vision 'default'"):
        play(RallySettings(hits=1), scenario="paper")
    with pytest.raises(ValueError, match=r"^scenario must be one of default, paper"):
        play(RallySettings(hits=1), scenario="nope")


# -- the oracle -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def short_rallies():
    out = {}
    for vision in ("default", "paper"):
        settings = RallySettings(hits=12, seed=3, vision=vision)
        hits = make_scenario(settings)
        runs = {"BOUND": bound_run(hits, settings)}
        for name in ("EOMPC", "PTOS"):
            runs[name] = run_generator(name, hits, settings)
            runs[name + "-ORACLE"] = run_generator(name, hits, settings,
                                                   RunSettings(oracle=True))
        out[vision] = (settings, hits, runs)
    return out


def test_the_oracle_is_told_the_final_reference_and_the_true_time():
    hit = make_scenario(RallySettings(hits=1, seed=2, vision="paper"))[0]
    seen = hit.oracle()
    assert np.all(seen.est_y == hit.y_final) and np.all(seen.est_t_hit == hit.t_hit)
    assert np.array_equal(seen.est_t, hit.est_t) and seen.y_final == hit.y_final
    assert np.ptp(hit.est_y) > 0.05  # the paper vision's estimates do move


def test_the_oracle_lies_between_the_bound_and_the_generator(short_rallies):
    for vision, (_settings, _hits, runs) in short_rallies.items():
        bound = runs["BOUND"]
        for name in ("EOMPC", "PTOS"):
            run, oracle = runs[name], runs[name + "-ORACLE"]
            assert oracle.limit_violations == 0
            assert bound.loss_kJ <= oracle.loss_kJ <= run.loss_kJ, (vision, name)
            assert bound.energy_kJ <= oracle.energy_kJ <= run.energy_kJ, (vision, name)
            split, windows = gap_split(run, oracle, bound)
            assert math.isclose(split["information_kJ"] + split["planning_kJ"],
                                run.loss_kJ - bound.loss_kJ, rel_tol=1e-12)
            assert windows["below_bound"] == 0  # the bound is below every window it bounds
            for o, b in zip(oracle.hits, bound.hits):
                if o.error_ref <= MISS_TOL and b.error_ref <= MISS_TOL:
                    assert b.loss_kJ <= o.loss_kJ + 1e-9
            # the oracle makes every hit the bound makes (it is told where, when)
            assert all(o.error_ref <= MISS_TOL for o, b in zip(oracle.hits, bound.hits)
                       if b.error_ref < MISS_TOL)
        # a time-optimal generator re-plans on every estimate: the estimates cost it more
        # than they cost EOMPC
        info = {n: runs[n].loss_kJ - runs[n + "-ORACLE"].loss_kJ for n in ("EOMPC", "PTOS")}
        assert info["PTOS"] > info["EOMPC"] >= 0.0, (vision, info)


def test_the_summary_splits_the_loss_above_the_bound(short_rallies):
    settings, _hits, runs = short_rallies["paper"]
    s = summary(runs, settings, scenario="paper")
    json.dumps(s, allow_nan=False)
    assert s["scenario"] == "paper"
    g, o = s["generators"]["EOMPC"], s["generators"]["EOMPC-ORACLE"]
    assert g["information_kJ"] == pytest.approx(runs["EOMPC"].loss_kJ
                                                - runs["EOMPC-ORACLE"].loss_kJ)
    assert g["planning_kJ"] == pytest.approx(runs["EOMPC-ORACLE"].loss_kJ
                                             - runs["BOUND"].loss_kJ)
    assert set(o["oracle_windows"]) == {"compared", "below_bound", "above_run"}
    assert "information_kJ" not in o  # an oracle has no oracle of its own
    text = format_table(s)
    assert "information kJ" in text and "EOMPC-ORACLE" in text


def test_rally_cli_paper_scenario_with_oracles(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["rally", "--scenario", "paper", "--hits", "2", "--oracle", "--json",
                 "--workers", "1", "--out", str(out)]) == 0
    brief = json.loads(capsys.readouterr().out)
    assert brief["scenario"] == "paper" and brief["settings"]["vision"] == "paper"
    assert list(brief["generators"]) == [
        "EOMPC", "PEOS-PAPER", "TOMPC", "PTOS", "EOMPC-ORACLE", "PEOS-PAPER-ORACLE",
        "TOMPC-ORACLE", "PTOS-ORACLE", "BOUND"]
    assert "information_kJ" in brief["generators"]["EOMPC"]
    assert 'id="split"' in (out / "report.html").read_text(encoding="utf-8")


def test_rally_cli_refuses_a_vision_the_scenario_does_not_play(tmp_path, capsys):
    assert main(["rally", "--scenario", "paper", "--vision", "poor", "--hits", "1",
                 "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--scenario paper plays --vision paper" in err[0]
    assert not (tmp_path / "r").exists()


# -- the review's findings ------------------------------------------------------------------


def test_a_comparable_paper_scenario_puts_peos_paper_beside_the_papers_peos(short_rallies):
    _settings, _hits, runs = short_rallies["paper"]
    peos_paper = runs["EOMPC"].__class__(**{**runs["EOMPC"].__dict__, "name": "PEOS-PAPER"})
    s = summary({"EOMPC": runs["EOMPC"], "PEOS-PAPER": peos_paper},
                RallySettings(hits=84, vision="paper"), scenario="paper")
    assert s["paper_comparable"]
    g = s["generators"]["PEOS-PAPER"]
    assert g["paper_row"] == "PEOS" and (g["paper_energy_kJ"], g["paper_missed_hits"]) == (
        137.0, 7)
    assert "PEOS-PAPER beside the paper's PEOS" in format_table(s)
    with pytest.raises(ValueError, match=r"^scenario must be None or one of default, paper"):
        summary({"EOMPC": runs["EOMPC"]}, RallySettings(hits=84), scenario="nope")


def test_an_oracle_row_is_drawn_in_its_generators_colour():
    from eomotion.viz.plots import ORACLE_LINESTYLE, OTHER, STYLES, style

    assert style("EOMPC-ORACLE").colour == STYLES["EOMPC"].colour
    assert style("EOMPC-ORACLE").linestyle == ORACLE_LINESTYLE
    assert style("PEOS-PAPER-ORACLE").colour == STYLES["PEOS-PAPER"].colour
    assert style("PEOS-PAPER") != style("PEOS") and style("PEOS-PAPER") != OTHER


def test_a_generator_may_not_be_registered_as_an_oracle_row():
    from eomotion.generators import registry

    with pytest.raises(ValueError, match=r"^name may not end in '-oracle'"):
        registry.register("toy-oracle", lambda model: None)


def test_bad_scenario_arguments_are_refused_by_name():
    with pytest.raises(TypeError, match=r"^settings"):
        play(None, scenario="paper")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"^scenario"):
        play(RallySettings(hits=1), scenario=["paper"])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^scenario must be one of"):
        default_generators("nope")


def test_rally_cli_oracle_needs_the_bound(tmp_path, capsys):
    assert main(["rally", "--oracle", "--no-bound", "--hits", "1",
                 "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "drop --no-bound" in err[0]


def test_rally_cli_an_oracle_row_alone(tmp_path, capsys):
    assert main(["rally", "--generators", "ptos-oracle", "--hits", "1", "--json",
                 "--workers", "1", "--out", str(tmp_path / "r")]) == 0
    brief = json.loads(capsys.readouterr().out)
    assert list(brief["generators"]) == ["PTOS-ORACLE", "BOUND"]
    assert "information_kJ" not in brief["generators"]["PTOS-ORACLE"]  # no PTOS to split
