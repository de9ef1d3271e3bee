"""Figures and reports a user reads: one style per generator everywhere, Fig. 9 as small
multiples, the rally report's step time, the study report's tables, legends and spec, the
Pareto figure's count."""

from __future__ import annotations

import json
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from eomotion.cli.app import main
from eomotion.generators.registry import NAMES, info
from eomotion.viz import plots
from eomotion.viz.plots import OKABE_ITO, STYLES, style

LABELS = [n.upper() for n in NAMES]


def _capture(monkeypatch) -> dict[str, Figure]:
    """Record every figure saved from now on, as ``{file name: Figure}``."""
    figures: dict[str, Figure] = {}
    original = Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        # written to ".NAME.XXXX.tmp" beside NAME, then renamed (eomotion.core._io.write_atomic)
        name = Path(str(fname)).name
        m = re.fullmatch(r"\.(.+)\.[^.]+\.tmp", name)
        figures[m.group(1) if m else name] = self
        return original(self, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", savefig)
    return figures


@pytest.fixture
def saved(monkeypatch):
    """Every figure saved while the test runs, as ``{file name: Figure}``."""
    return _capture(monkeypatch)


def _dashes(linestyle) -> tuple:
    """matplotlib's dash pattern of a line style (``Line2D`` resolves names and tuples; the
    pattern has no public getter)."""
    return Line2D([], [], linestyle=linestyle)._unscaled_dash_pattern


def _drawn(line: Line2D) -> tuple[str, tuple]:
    return to_hex(line.get_color()), line._unscaled_dash_pattern


def _expected(name: str) -> tuple[str, tuple]:
    s = style(name)
    return to_hex(s.colour), _dashes(s.linestyle)


# -- the style table ---------------------------------------------------------------------------

def test_every_registry_name_has_its_own_colour_and_line_style():
    """Every generator of the registry, the bound, and each generator compiled in either
    precision: a (colour, line style) pair of its own, as drawn; a colour of its own among the
    registry's names; compiled ones in their source's colour, hollow."""
    compiled = [f"{n}-C{bits}" for n in LABELS if info(n).exports for bits in ("", "32")]
    names = LABELS + ["BOUND"] + compiled
    assert set(LABELS) | {"BOUND"} == set(STYLES)
    drawn = [_expected(n) for n in names]
    assert len(set(drawn)) == len(names)
    # the palette's seven usable colours are taken: the published PEOS is drawn in PEOS's
    # hue, with a line style and a marker of its own (checked above and here)
    siblings = {"PEOS-PAPER": "PEOS"}
    colours = [style(n).colour for n in LABELS + ["BOUND"] if n not in siblings]
    assert len(set(colours)) == len(colours)
    for n, sib in siblings.items():
        assert style(n).colour == style(sib).colour
        assert style(n).linestyle != style(sib).linestyle and style(n).marker != style(sib).marker
    oracles = [f"{n}-ORACLE" for n in LABELS if n not in siblings]
    assert len({_expected(n) for n in names + oracles}) == len(names) + len(oracles)
    assert set(colours) <= set(OKABE_ITO.values())
    assert OKABE_ITO["yellow"] not in colours  # too faint on white
    assert len({style(n).marker for n in LABELS}) == len(LABELS)
    for n in LABELS:
        for c in (f"{n}-C", f"{n}-C32"):
            assert style(c).colour == style(n).colour and not style(c).filled
        assert style(n.lower()) == style(n)
    assert style("SOMETHING-ELSE") == plots.OTHER


def test_a_move_plot_is_drawn_in_its_generators_style(saved, tmp_path, capsys):
    assert main(["move", "--generator", "peos", "--to", "0.5", "--time", "0.6",
                 "--plot", str(tmp_path / "m.png")]) == 0
    capsys.readouterr()
    fig = saved["m.png"]
    plant = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("plant")]
    assert len(plant) == 1 and _drawn(plant[0]) == _expected("PEOS")
    for ax in fig.axes[1:]:
        assert [_drawn(ln) for ln in ax.get_lines()] == [_expected("PEOS")]


# -- the rally's figures and report ------------------------------------------------------------

@pytest.fixture(scope="module")
def rally(tmp_path_factory):
    """A 3-hit rally of every generator, its report drawn by the CLI: (folder, figures)."""
    out = tmp_path_factory.mktemp("rally") / "out"
    with pytest.MonkeyPatch.context() as mp:
        figures = _capture(mp)
        assert main(["rally", "--hits", "3", "--seed", "1", "--out", str(out), "--json"]) == 0
    return out, figures


def test_rally_figures_draw_each_generator_in_its_style(rally):
    rally, saved = rally
    gens = list(json.loads((rally / "summary.json").read_text())["generators"])
    energy = saved["energy.png"]
    lines = {ln.get_label(): ln for ln in energy.axes[0].get_lines()}
    assert set(lines) == set(gens)  # the bound too
    for name, line in lines.items():
        assert _drawn(line) == _expected(name), name
    for file, pair in (("zoom_mpc.png", ("EOMPC", "TOMPC")), ("zoom_peos.png", ("PEOS", "PTOS")),
                       ("zoom_ruckig.png", ("EOMPC", "RUCKIG-JIT"))):
        ax = saved[file].axes[1]
        got = {ln.get_label(): _drawn(ln) for ln in ax.get_lines() if ln.get_label() in pair}
        assert got == {n: _expected(n) for n in pair}, file


def test_fig9_is_one_panel_per_generator_on_shared_axes(rally):
    """errors.png (the paper's Fig. 9, 'Interception errors at hit moment'): a panel per
    generator, every panel on the same axes, each hit's |error| in the generator's colour
    and marker, the misses counted as hits.csv has them."""
    import csv

    rally, saved = rally
    summary = json.loads((rally / "summary.json").read_text())
    gens = [g for g in summary["generators"] if g != "BOUND"]
    with open(rally / "hits.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    fig = saved["errors.png"]
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title().split(":")[0] for ax in panels] == gens
    first = panels[0]
    for ax in panels[1:]:
        assert first.get_shared_y_axes().joined(first, ax)
        assert first.get_shared_x_axes().joined(first, ax)
    assert first.get_yscale() == "log"
    for ax, g in zip(panels, gens):
        errors = [abs(float(r["error_ref_m"])) * 100 for r in rows if r["generator"] == g]
        points = [ln for ln in ax.get_lines() if ln.get_marker() not in ("None", None, "")]
        assert len(points) == 1
        assert to_hex(points[0].get_color()) == to_hex(style(g).colour)
        assert points[0].get_marker() == style(g).marker
        np.testing.assert_allclose(points[0].get_ydata(), np.maximum(errors, 1e-3))
        missed = sum(e > summary["settings"]["miss_tolerance_m"] * 100 for e in errors)
        assert missed == summary["generators"][g]["missed_hits"]
        assert ax.get_title() == f"{g}: {missed} missed of {len(errors)}"


class _Text(HTMLParser):
    """The text of a page, and the text of each element with an ``id``."""

    def __init__(self):
        super().__init__()
        self.text, self.ids, self._open = [], {}, []

    def handle_starttag(self, tag, attrs):
        self._open.append(dict(attrs).get("id"))

    def handle_endtag(self, tag):
        self._open.pop()

    def handle_data(self, data):
        self.text.append(data)
        for i in self._open:
            if i:
                self.ids[i] = self.ids.get(i, "") + data


def test_rally_report_states_eompc_step_p99_as_this_machines_wall_clock(rally):
    rally, _ = rally
    run = json.loads((rally / "run.json").read_text())
    p99 = run["step_time_us"]["EOMPC"]["p99"]
    assert p99 > 0
    assert run["machine"]["cores"] >= 1 and run["machine"]["processor"]
    page = _Text()
    page.feed((rally / "report.html").read_text(encoding="utf-8"))
    note = " ".join(page.ids["step-time"].split())
    assert f"EOMPC step: p99 {p99:.0f} µs" in note
    assert "wall-clock time of this machine" in note
    assert f"{run['machine']['cores']} cores" in note


def test_rally_report_without_eompc_or_machine_record(tmp_path):
    from eomotion.viz.rally_report import step_time_note

    assert step_time_note({"PTOS": {"median": 1.0, "p99": 2.0}}, None) == ""
    note = step_time_note({"EOMPC": {"median": 30.0, "p99": 250.4}}, None)
    assert "p99 250 µs" in note and "machine that ran the rally" in note


# -- the study report --------------------------------------------------------------------------

SPEC = """\
# my study: does vision matter?   (a comment the report must keep)
[study]
generators = ["EOMPC", "PEOS", "PTOS"]
samples = 2      # two seeds
hits = 1

[factors]
vision = ["default", "paper"]
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A study folder filled task by task in this process (the runner's files, no cluster)."""
    from eomotion.study import report, runner
    from eomotion.study.spec import parse
    from eomotion.study.task import run_task

    folder = tmp_path_factory.mktemp("study") / "s"
    spec = parse(SPEC)
    runner.prepare(spec, folder)
    for s in range(spec.samples):
        for c in range(len(spec.combos())):
            runner.write_part(folder, s, c, run_task(spec, s, c))
    with pytest.MonkeyPatch.context() as mp:
        figures = _capture(mp)
        report.write_report(folder)
    return folder, figures


class _Tables(HTMLParser):
    """Every ``<table>`` of a page as its caption and rows of cell texts; every ``<pre>``."""

    def __init__(self):
        super().__init__()
        self.tables, self.pre, self._cell, self._in_pre = [], [], None, False

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append({"caption": "", "rows": []})
        elif tag == "tr":
            self.tables[-1]["rows"].append([])
        elif tag in ("td", "th", "caption"):
            self._cell = tag
            if tag != "caption":
                self.tables[-1]["rows"][-1].append("")
        elif tag == "pre":
            self._in_pre = True
            self.pre.append("")

    def handle_endtag(self, tag):
        if tag in ("td", "th", "caption"):
            self._cell = None
        elif tag == "pre":
            self._in_pre = False

    def handle_data(self, data):
        if self._in_pre:
            self.pre[-1] += data
        elif self._cell == "caption":
            self.tables[-1]["caption"] += data
        elif self._cell:
            self.tables[-1]["rows"][-1][-1] += data


def test_study_report_summary_is_html_tables_with_the_means(study):
    """The summary as tables (no preformatted text but the spec); the energy means are the
    mean over samples of each sample's mean over combinations, computed here from the rows."""
    from eomotion.study import runner

    study, _ = study
    page = _Tables()
    page.feed((study / "report.html").read_text(encoding="utf-8"))
    assert len(page.pre) == 1  # the spec only
    captions = [t["caption"] for t in page.tables]
    assert captions[0] == "Every sample and level combination" and "By vision" in captions
    assert any(c.startswith("Paired saving") for c in captions)
    overall = page.tables[0]["rows"]
    assert overall[0][:2] == ["generator", "energy [kJ]"]
    rows = runner.load_results(study).to_pydict()
    for line in overall[1:]:
        g = line[0]
        per_sample = [np.mean([e for e, gg, s in zip(rows["energy_kJ"], rows["generator"],
                                                     rows["sample"]) if gg == g and s == k])
                      for k in sorted(set(rows["sample"]))]
        assert float(line[1]) == pytest.approx(np.mean(per_sample), abs=0.051)
        low, high = map(float, re.fullmatch(r"\[(.+), (.+)\]", line[2]).groups())
        assert low <= float(line[1]) <= high
    assert [r[0] for r in overall[1:]] == ["EOMPC", "PEOS", "PTOS"]


def test_study_report_has_a_legend_on_every_panel_and_the_styles(study):
    _, saved = study
    assert {"energy.png", "saving.png", "misses_vision.png"} <= set(saved)
    for name in ("energy.png", "saving.png", "misses_vision.png"):
        for ax in saved[name].axes:
            assert ax.get_legend() is not None, (name, ax.get_title(), ax.get_xlabel())
    bodies = saved["energy.png"].axes[0].collections
    colours = {b.get_label(): to_hex(b.get_facecolor()[0]) for b in bodies
               if b.get_label() in ("EOMPC", "PEOS", "PTOS")}
    assert colours == {g: to_hex(style(g).colour) for g in ("EOMPC", "PEOS", "PTOS")}


def test_study_report_shows_the_spec_as_written(study):
    study, _ = study
    page = _Tables()
    page.feed((study / "report.html").read_text(encoding="utf-8"))
    assert page.pre == [SPEC]
    assert (study / "spec.toml").read_text(encoding="utf-8") == SPEC


def test_study_spec_text_follows_the_last_run_and_survives_force(tmp_path):
    from eomotion.study import runner
    from eomotion.study.spec import parse

    folder = tmp_path / "s"
    runner.prepare(parse(SPEC), folder)
    edited = SPEC.replace("# two seeds", "# two seeds, resumed")
    runner.prepare(parse(edited), folder)  # the same spec: resumed, its text kept
    assert (folder / "spec.toml").read_text() == edited
    built = parse(SPEC)
    runner.prepare(type(built)(built.generators, built.samples, built.hits, built.factors),
                   folder)  # a spec built in code leaves the user's text alone
    assert (folder / "spec.toml").read_text() == edited
    other = SPEC.replace("samples = 2", "samples = 3")
    runner.prepare(parse(other), folder, force=True)
    assert (folder / "spec.toml").read_text() == other


def test_study_folder_without_spec_text_shows_the_stored_spec_as_toml(study, tmp_path):
    """A folder from before spec.toml: the report writes spec.json's spec as TOML, says so,
    and that TOML reads back to the same spec."""
    import shutil

    from eomotion.study import report
    from eomotion.study.spec import parse

    old = tmp_path / "old"
    shutil.copytree(study[0], old)
    (old / "spec.toml").unlink()
    report.write_report(old)
    page = _Tables()
    page.feed((old / "report.html").read_text(encoding="utf-8"))
    assert parse(page.pre[0]) == parse(SPEC)
    assert "holds no spec.toml" in (old / "report.html").read_text(encoding="utf-8")


@given(mass=st.lists(st.floats(0.5, 5.0), min_size=1, max_size=3, unique=True),
       noise=st.lists(st.sampled_from([0.0, 1e-5, 2.5e-3]), min_size=1, max_size=2,
                      unique=True),
       vision=st.lists(st.sampled_from(["default", "paper", "poor"]), min_size=1,
                       max_size=3, unique=True),
       samples=st.integers(1, 50_000), hits=st.integers(1, 1000))
@settings(max_examples=30)
def test_to_toml_reads_back_to_the_same_spec(mass, noise, vision, samples, hits):
    from eomotion.study.spec import StudySpec, parse

    spec = StudySpec(("EOMPC", "RUCKIG-JIT"), samples, hits,
                     (("mass_ratio", tuple(mass)), ("vision", tuple(vision)),
                      ("encoder_noise", tuple(noise))))
    text = spec.to_toml()
    again = parse(text)
    assert again == spec and again.digest() == spec.digest() and again.text == text


# -- the Pareto figure -------------------------------------------------------------------------

def test_pareto_title_counts_what_tune_peos_prints(tmp_path, capsys, saved):
    """tune-peos prints the Pareto points of every start velocity; the figure drawn from rest
    must give that count, not the number of points it draws."""
    out, figs = tmp_path / "t.json", tmp_path / "figs"
    figs.mkdir()
    assert main(["tune-peos", "--generations", "1", "--population", "50", "--out", str(out),
                 "--plot", str(figs)]) == 0
    stdout = capsys.readouterr().out
    printed = int(re.search(r"\((\d+) Pareto points\)", stdout).group(1))
    title = saved["peos_pareto.png"].axes[0].get_title()
    assert int(re.match(r"Pareto front: (\d+) points", title).group(1)) == printed
    stored = json.loads(out.read_text())
    assert printed == len(stored["pareto"]) == stored["meta"]["pareto_points"]
    v0 = np.array(stored["pareto"])[:, 6]
    assert f"the {int(np.sum(v0 == 0.0))} from rest drawn" in title
    assert np.any(v0 != 0.0)  # else the two counts could not differ
