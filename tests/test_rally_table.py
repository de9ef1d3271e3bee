"""What the rally's table and JSON say about the scenario: the paper's Table 3 only beside a
comparable rally (84 hits, the default scenario), drift and adapt named, and an adapting
generator's final estimate with its deviation."""

import json

import pytest

from eomotion import PowerModel
from eomotion.badminton.rally import RallySettings, make_scenario, run_generator
from eomotion.badminton.table3 import PAPER_TABLE3, format_table, paper_differences, summary
from eomotion.cli.app import main

P = PowerModel.table1()


@pytest.fixture(scope="module")
def ptos_run():
    settings = RallySettings(hits=2, seed=1)
    return run_generator("PTOS", make_scenario(settings), settings)


def test_only_the_84_hit_series_under_the_default_or_paper_vision_is_the_papers():
    assert paper_differences(RallySettings()) == []
    assert paper_differences(RallySettings(seed=7)) == []  # another draw of the same series
    assert paper_differences(RallySettings(hits=6)) == ["6 hits, not 84"]
    assert paper_differences(RallySettings(vision="paper")) == []  # the paper scenario's
    assert paper_differences(RallySettings(vision="poor")) == ["vision poor"]
    assert paper_differences(RallySettings(homing_time=1.5)) == ["homing 1.5 s"]
    assert paper_differences(RallySettings(), drift="c3=+50%") == ["drift c3=+50%"]
    assert paper_differences(RallySettings(), adapt=True) == ["adaptive EOMPC"]
    assert paper_differences(RallySettings(), power=P) == []
    assert paper_differences(RallySettings(), power=PowerModel(0.1, 0.08, 0.06, 0.005)) == [
        "another power model"]


def test_paper_columns_beside_a_comparable_rally_only(ptos_run):
    comparable = summary({"PTOS": ptos_run}, RallySettings(hits=84))
    assert comparable["paper_comparable"] and comparable["not_comparable"] == []
    row = comparable["generators"]["PTOS"]
    assert (row["paper_energy_kJ"], row["paper_missed_hits"]) == PAPER_TABLE3["PTOS"]
    text = format_table(comparable)
    assert "Paper (Table 3): comparable" in text
    assert "233" in text.splitlines()[-1] and " paper " in text
    for settings, drift, adapt, reason in [
            (RallySettings(hits=2, seed=1), None, False, "2 hits, not 84"),
            (RallySettings(hits=84, vision="poor"), None, False, "vision poor"),
            (RallySettings(hits=84), "c3=+50%,c1=+20%", False, "drift c3=+50%,c1=+20%"),
            (RallySettings(hits=84), None, True, "adaptive EOMPC")]:
        s = summary({"PTOS": ptos_run}, settings, drift=drift, adapt=adapt)
        assert not s["paper_comparable"] and s["not_comparable"] == [reason]
        assert "paper_energy_kJ" not in s["generators"]["PTOS"]
        text = format_table(s)
        assert f"not comparable ({reason})" in text
        assert " paper " not in text and "233" not in text  # no Table 3 column, no figure
        scenario = text.splitlines()[1]
        assert scenario.startswith("Scenario: ")
        assert ("drift c3=+50%,c1=+20%" in scenario) == (drift is not None)
        assert ("adapt on" in scenario) == adapt and ("adapt off" in scenario) != adapt


def test_adaptive_rally_json_holds_the_final_estimate_and_its_deviation(capsys, tmp_path):
    out = tmp_path / "r"
    code = main(["rally", "--hits", "2", "--seed", "2", "--generators", "EOMPC,PTOS",
                 "--no-bound", "--drift", "c3=+50%,c1=+20%", "--adapt", "--out", str(out),
                 "--json"])
    text, err = capsys.readouterr()
    assert code == 0, err
    brief = json.loads(text)
    written = json.loads((out / "summary.json").read_text())
    assert brief["adapt"] is True and brief["drift"] == "c3=+50%,c1=+20%"
    assert brief["paper_comparable"] is False
    eompc = brief["generators"]["EOMPC"]
    for key in ("estimate", "estimate_std", "true_model_end"):
        assert set(eompc[key]) == {"c0", "c1", "c2", "c3"}
        assert eompc[key] == written["generators"]["EOMPC"][key]
    assert all(0 < eompc["estimate_std"][c] < abs(getattr(P, c)) for c in eompc["estimate_std"])
    assert eompc["estimate"] != {c: getattr(P, c) for c in ("c0", "c1", "c2", "c3")}  # it moved
    # the truth at the end: the drift's, +50 % copper, +20 % viscous, the rest as Table 1
    truth = eompc["true_model_end"]
    assert truth["c3"] == pytest.approx(1.5 * P.c3, rel=1e-3)
    assert truth["c1"] == pytest.approx(1.2 * P.c1, rel=1e-3)
    assert truth["c0"] == pytest.approx(P.c0, rel=1e-3) and truth["c2"] == pytest.approx(P.c2)
    assert "estimate" not in brief["generators"]["PTOS"]  # PTOS does not adapt
