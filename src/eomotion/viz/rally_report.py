"""The rally's report: figures and a self-contained HTML page, from the written files only.

Reads ``summary.json``, ``run.json``, ``hits.csv``, ``energy.csv``, ``zoom.csv`` and
``zoom_estimates.csv`` of a rally folder (:mod:`eomotion.badminton.play`) and writes
``energy.png`` (Fig. 2), ``zoom_mpc.png``, ``zoom_peos.png`` and ``zoom_ruckig.png``
(Fig. 8/10), ``errors.png`` (Fig. 9) and ``report.html`` beside them. The page links nothing
outside the folder. Figures are drawn on ``matplotlib.figure.Figure`` (no global backend
switch) and every file is written atomically (:mod:`eomotion.core._io`).
"""

from __future__ import annotations

import csv
import html
import json
import os
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from eomotion.core._io import write_atomic, write_text
from eomotion.core.errors import InputError
from eomotion.viz.plots import style


def _read_csv(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """Columns of a CSV grouped by its first column (the generator)."""
    groups: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        if not reader.fieldnames:
            raise InputError("path", message=f"{str(path)!r} has no header")
        key = reader.fieldnames[0]
        for row in reader:
            g = groups[row[key]]
            for k, v in row.items():
                if k != key:
                    g[k].append(v)
    out: dict[str, dict[str, np.ndarray]] = {}
    for name, cols in groups.items():
        out[name] = {}
        for k, v in cols.items():
            try:
                out[name][k] = np.array(v, dtype=float)
            except ValueError:
                out[name][k] = np.array(v)
    return out


def _figure(**kw: Any) -> Any:
    """A ``matplotlib.figure.Figure``: no pyplot, no global backend switch."""
    from matplotlib.figure import Figure

    return Figure(layout="constrained", **kw)


def _save(fig: Any, path: Path) -> str:
    write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=100), overwrite=True)
    return path.name


def energy_figure(folder: Path) -> str:
    """Fig. 2: cumulative energy against time, per generator."""
    curves = _read_csv(folder / "energy.csv")
    fig = _figure(figsize=(8, 4.5))
    ax = fig.subplots()
    for name, c in curves.items():
        ax.plot(c["t_s"], c["energy_kJ"], label=name, lw=1.6, **style(name).line())
    ax.set_xlabel("time [s]")
    ax.set_ylabel("energy [kJ]")
    ax.set_title("Cumulative energy over the rally (plant, standby included)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, folder / "energy.png")


def errors_figure(folder: Path, tol: float) -> str:
    """Fig. 9: position error at the hit time per hit, one panel per generator (shared axes).

    Each panel draws every hit's ``|error|`` against the final interception reference on a
    log axis and the miss line at ``tol`` [m], numbers each missed hit, and counts the misses
    in its title (the name is the title: a legend per panel would hide points).
    """
    hits = {n: h for n, h in _read_csv(folder / "hits.csv").items() if n != "BOUND"}
    # BOUND is at the true point by construction
    n = max(1, len(hits))
    cols = 1 if n == 1 else 2
    rows = -(-n // cols)
    fig = _figure(figsize=(4.6 * cols, 1.2 + 2.1 * rows))
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False))
    floor = 1e-3  # [cm]: a log axis needs a floor; errors below it are drawn on it
    for ax, (name, h) in zip(axes.flat, hits.items()):
        err = np.abs(h["error_ref_m"]) * 100
        missed = err > tol * 100
        ax.plot(h["hit"], np.maximum(err, floor), ms=4, **style(name).points())
        ax.axhline(tol * 100, color="k", ls="--", lw=1)
        for k, e in zip(h["hit"][missed], err[missed]):
            ax.annotate(f"{k:.0f}", (k, e), textcoords="offset points", xytext=(3, 3),
                        fontsize="x-small")
        ax.set_title(f"{name}: {int(missed.sum())} missed of {len(err)}", fontsize="medium")
        ax.grid(True, alpha=0.3)
    for ax in axes.flat[len(hits):]:
        ax.set_visible(False)
    axes.flat[0].set_yscale("log")
    top = max([tol * 100] + [float(np.max(np.abs(h["error_ref_m"]))) * 100
                             for h in hits.values() if h["error_ref_m"].size])
    axes.flat[0].set_ylim(floor / 2, top * 4)  # room for the numbers of the misses
    for ax in axes[:, 0]:
        ax.set_ylabel("|error| [cm]")
    for ax in axes[-1, :]:
        ax.set_xlabel("hit")
    for ax in axes.flat[max(0, len(hits) - cols):len(hits)]:
        ax.xaxis.set_tick_params(labelbottom=True)  # the last row may be short
        ax.set_xlabel("hit")
    fig.suptitle(f"Position error at the hit time against the final interception reference\n"
                 f"dashed: {tol * 100:g} cm, a miss above it (numbered); errors below "
                 f"{floor:g} cm drawn at {floor:g}", fontsize="medium")
    return _save(fig, folder / "errors.png")


def zoom_figure(folder: Path, names: tuple[str, str], filename: str) -> str | None:
    """Fig. 8/10: one hit — time to go, positions, velocity, acceleration, power."""
    zoom = _read_csv(folder / "zoom.csv")
    if not all(n in zoom for n in names):
        return None
    est: dict[str, list[float]] = {}
    with open(folder / "zoom_estimates.csv", newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            for k, v in row.items():
                est.setdefault(k, []).append(float(v))
    fig = _figure(figsize=(8, 10))
    axes = fig.subplots(5, 1, sharex=True)
    axes[0].plot(est["t_s"], est["time_to_go_estimate_s"], color="0.3")
    axes[0].set_ylabel("time to go [s]")
    axes[1].plot(est["t_s"], est["y_estimate_m"], ".", color="0.4", ms=2,
                 label="estimate")  # dots: dotted is PTOS's line style
    axes[1].axhline(est["y_true_m"][0], color="0.6", lw=0.8, label="true interception")
    for name in names:
        z = zoom[name]
        line = style(name).line()
        axes[1].plot(z["t"], z["y"], label=name, **line)
        axes[2].plot(z["t"], z["v"], **line)
        axes[3].plot(z["t"], z["a"], **line)
        axes[4].plot(z["t"], z["power"], **line)
    for ax in axes:
        ax.axvline(est["t_hit_s"][0], color="k", lw=0.8, ls="--")
        ax.grid(True, alpha=0.3)
    axes[1].set_ylabel("position [m]")
    axes[1].legend(fontsize="small")
    axes[2].set_ylabel("velocity [m/s]")
    axes[3].set_ylabel("acceleration [m/s²]")
    axes[4].set_ylabel("power [kW]")
    axes[4].set_xlabel("time [s] (dashed: the hit)")
    fig.suptitle(f"{names[0]} against {names[1]}, one hit")
    return _save(fig, folder / filename)


def step_time_note(steps: dict, machine: dict | None, name: str = "EOMPC") -> str:
    """The HTML paragraph stating ``name``'s step p99 and median [µs] from ``run.json``.

    Empty when the rally did not play ``name``. The times are wall-clock times of the machine
    that ran the rally (named from ``machine``, ``run.json``'s record of it).
    """
    if name not in steps:
        return ""
    t = steps[name]
    where = ("this machine (" + ", ".join(
        str(x) for x in (machine.get("processor"), f"{machine.get('cores')} cores",
                         machine.get("system"), f"Python {machine.get('python')}")) + ")"
             if machine else "the machine that ran the rally (not recorded in run.json)")
    return (f'<p id="step-time"><strong>{html.escape(name)} step: p99 {t["p99"]:.0f} µs'
            f'</strong> (median {t["median"]:.1f} µs) per <code>step()</code> call over the '
            f'rally. This is a wall-clock time of {html.escape(where)}, taken '
            f'with <code>perf_counter</code> in the rally\'s worker process while the other '
            f'generators ran beside it: it changes with the machine and its load, it is no '
            f'real-time guarantee, and it is kept out of the deterministic '
            f'<code>summary.json</code> (it is in <code>run.json</code>).</p>')


def scenario_line(summary: dict) -> str:
    """The scenario in words: what differs from the default, drift and adapt included."""
    settings = summary.get("settings", {})
    named = summary.get("scenario") not in (None, "default")  # the default goes unsaid
    words = ([f"scenario {summary['scenario']}"] if named else []) + [
        f"vision {settings.get('vision', 'default')}"]
    words.append(f"drift {summary['drift']} (the plant's losses, over the rally)"
                 if summary.get("drift") else "no drift")
    words.append("adapt on (EOMPC estimates its power model online)" if summary.get("adapt")
                 else "adapt off")
    if summary.get("power_model", "table1") != "table1":
        words.append("power model from --power-model")
    return "Scenario: " + ", ".join(words)


def _table_row(name: str, g: dict, steps: dict, with_violations: bool) -> str:
    """The report table's row of generator ``name`` (its summary ``g``, its step times)."""
    pe = g.get("paper_energy_kJ")
    pm = g.get("paper_missed_hits")
    sv = g.get("saving_vs_ptos")
    cells = [name, f"{g['energy_kJ']:.1f}", "" if pe is None else f"{pe:.0f}",
             str(g["missed_hits"]), "" if pm is None else str(pm),
             f"{g['loss_kJ']:.1f}", f"{g['mean_abs_error_m'] * 1e3:.1f}",
             f"{g['max_abs_error_m'] * 1e3:.1f}", "" if sv is None else f"{sv * 100:.0f} %",
             "" if g.get("loss_gap_to_bound") is None
             else f"{g['loss_gap_to_bound'] + 1:.2f}",
             str(g["fallback_steps"]),
             f"{steps[name]['median']:.1f} / {steps[name]['p99']:.0f}" if name in steps
             else ""]
    if with_violations:
        lv = g.get("limit_violations")
        cells.append("" if lv is None else str(lv))
    return "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>"


def _playing(summary: dict, row: str) -> str:
    """The generator played as the paper's row ``row`` (its own name first, e.g. PEOS before
    PEOS-PAPER), or ``row`` itself."""
    if row in summary["generators"]:
        return row
    return next((name for name, g in summary["generators"].items()
                 if g.get("paper_row") == row), row)


def _split_table(summary: dict) -> str:
    """The loss above BOUND split into information and planning, for the rows played beside
    their oracle (empty without one)."""
    gens = summary["generators"]
    rows = []
    for name, g in gens.items():
        if "information_kJ" not in g:
            continue
        w = gens.get(name + "-ORACLE", {}).get("oracle_windows", {})
        info, plan = g["information_hit_kJ"], g["planning_hit_kJ"]
        cells = [name, f"{info + plan:.2f}", f"{info:.2f}", f"{plan:.2f}",
                 f"{w.get('below_bound', 0)} / {w.get('above_run', 0)} of "
                 f"{w.get('compared', 0)}"]
        rows.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
    if not rows:
        return ""
    head = ["generator", "loss above BOUND [kJ]", "information [kJ]", "planning [kJ]",
            "oracle windows below BOUND / above the generator"]
    return ('<h2 id="split">Loss above the bound: information and planning</h2>\n'
            "<p>NAME-ORACLE is NAME told the final interception reference and the true hit "
            "time from the first estimate on, in the same loop, limits and scoring. "
            "Information = NAME − NAME-ORACLE (what not knowing the future costs), planning = "
            "NAME-ORACLE − BOUND, over the windows NAME, its oracle and BOUND all hit (a "
            "missed hit saves energy). The last column counts the windows, among those where "
            "both runs also start and end at rest at home, where the oracle's loss is under "
            "BOUND's or over NAME's.</p>\n<table>\n<tr>"
            + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>\n"
            + "\n".join(rows) + "\n</table>")


def write_report(folder: str | os.PathLike) -> Path:
    """Draw the figures and write ``report.html`` in a rally folder."""
    folder = Path(folder)
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    run = json.loads((folder / "run.json").read_text(encoding="utf-8"))
    tol = summary["settings"]["miss_tolerance_m"]
    figures = [("Cumulative energy (Fig. 2)", energy_figure(folder)),
               ("Error per hit (Fig. 9)", errors_figure(folder, tol)),
               ("EOMPC and TOMPC, one hit (Fig. 8/10)",
                zoom_figure(folder, ("EOMPC", "TOMPC"), "zoom_mpc.png")),
               ("PEOS and PTOS, one hit (Fig. 8/10)",
                zoom_figure(folder, (_playing(summary, "PEOS"), "PTOS"), "zoom_peos.png")),
               ("EOMPC and Ruckig stretched to the deadline, one hit",
                zoom_figure(folder, ("EOMPC", "RUCKIG-JIT"), "zoom_ruckig.png"))]
    steps = run.get("step_time_us", {})
    # the rally's per-step limit check (every setpoint against â, v̂, ŷ): shown when written
    with_violations = any("limit_violations" in g for g in summary["generators"].values())
    rows = [_table_row(name, g, steps, with_violations)
            for name, g in summary["generators"].items()]
    head = ["generator", "energy [kJ]", "paper [kJ]", "missed", "paper missed", "loss [kJ]",
            "mean |error| [mm]", "max |error| [mm]", "saving vs PTOS", "loss / bound",
            "fallback steps", "step median / p99 [µs, wall clock]"]
    if with_violations:
        head.append("limit violations")
    violations_note = (" Limit violations: setpoints of the generator outside â, v̂ or ŷ "
                       "(every step is checked; must be 0)." if with_violations else "")
    timing = step_time_note(steps, run.get("machine"))
    if summary.get("paper_comparable", False):
        beside = [f"; {name} beside the paper's {g['paper_row']}"
                  for name, g in summary["generators"].items()
                  if g.get("paper_row", name) != name]
        paper_note = (f"The paper's Table 3 is comparable: 84 hits, vision "
                      f"{summary['settings'].get('vision', 'default')}" + "".join(beside) + ".")
    else:
        why = "; ".join(summary.get("not_comparable", [])) or "an older summary"
        paper_note = (f"The paper's Table 3 (84 hits, the default or the paper's vision) is not "
                      f"comparable ({why}): its columns are left empty.")
    scenario = (f'<p id="scenario">{html.escape(scenario_line(summary))}. '
                f'{html.escape(paper_note)}</p>')
    figs = "\n".join(f'<h2>{html.escape(t)}</h2>\n'
                     f'<img src="{html.escape(f)}" alt="{html.escape(t)}">'
                     for t, f in figures if f)
    page = f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>eomotion rally report</title>
<style>
body {{ font-family: sans-serif; margin: 2em; max-width: 60em; }}
table {{ border-collapse: collapse; }}
td, th {{ border: 1px solid #999; padding: 0.3em 0.6em; text-align: right; }}
td:first-child {{ text-align: left; }}
img {{ max-width: 100%; }}
#step-time {{ border-left: 4px solid #0072B2; padding-left: 0.6em; }}
</style>
</head>
<body>
<h1>Badminton rally: energy and missed hits</h1>
<p>{summary['hits']} hits, seed {summary['seed']}, {summary['duration_s'] / 60:.1f} minutes
of play, simulated in {run['run_time_s']:.1f} s (eomotion {html.escape(str(run['eomotion']))}).
Energy is integrated from the plant over the whole rally, standby included (kJ; the paper's
Table 1 read in kW). A hit is missed when the position error at the hit time, against the
final interception reference, exceeds {tol * 100:g} cm. BOUND is a lower bound of the loss
of any motion within the same limits in each window, as the rally scores it (within
{tol * 100:g} cm of that reference at the hit time, at any speed; at rest at home at the
window's end), plus standby; it misses only the hits no motion can make.{violations_note}</p>
{scenario}
<table>
<tr>{''.join(f'<th>{html.escape(h)}</th>' for h in head)}</tr>
{chr(10).join(rows)}
</table>
{_split_table(summary)}
{timing}
{figs}
<p>Files: <a href="summary.json">summary.json</a>, <a href="hits.csv">hits.csv</a>,
<a href="energy.csv">energy.csv</a>, <a href="zoom.csv">zoom.csv</a>.</p>
</body>
</html>
"""
    path = folder / "report.html"
    write_text(path, page, overwrite=True)
    return path
