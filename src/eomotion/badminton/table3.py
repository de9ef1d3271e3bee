"""The rally's comparison with the paper: its Table 3, the named scenarios, the oracle rows'
names and the JSON summary of a played rally (with the split of a generator's loss above the
bound into information and planning)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from eomotion.badminton.rally import MISS_TOL, GeneratorRun, RallySettings
from eomotion.core import _checks
from eomotion.core.errors import InputError
from eomotion.core.power import PowerModel
from eomotion.viz.rally_report import scenario_line

PAPER_TABLE3 = {"EOMPC": (130.0, 2), "PEOS": (137.0, 7), "TOMPC": (238.0, 2),
                "PTOS": (233.0, 2)}
"""The paper's Table 3: energy [kJ], missed hits of 84."""
PAPER_ROWS = {**{name: name for name in PAPER_TABLE3}, "PEOS-PAPER": "PEOS"}
"""Which row of Table 3 a rally row is compared with: the paper's four by their names, the
published PEOS (``PEOS-PAPER``) with the paper's PEOS."""
PAPER_VISION = ("default", "paper")
"""The vision regimes under which a rally is compared with Table 3: the calibrated one and the
one that follows the paper's description of its vision (``docs/rally.md``)."""
ORACLE = "-ORACLE"
"""The suffix of a generator's oracle row: the generator told the final interception
reference and the true hit time from the first estimate on
(:meth:`~eomotion.badminton.schedule.Hit.oracle`)."""
PAPER_HITS = 84
"""Hits of the paper's series (Sect. 4)."""


@dataclass(frozen=True)
class Scenario:
    """A named rally: its vision regime and the generators of its Table 3, in the paper's
    order (``eomotion rally --scenario NAME``)."""

    name: str
    vision: str
    generators: tuple[str, ...]


SCENARIOS = {
    "default": Scenario("default", "default", ("EOMPC", "PEOS", "TOMPC", "PTOS")),
    "paper": Scenario("paper", "paper", ("EOMPC", "PEOS-PAPER", "TOMPC", "PTOS")),
}
"""The rally's scenarios: ``default`` (eomotion's PEOS, the calibrated vision) and ``paper``
(the paper's four as it ran them: the published PEOS, estimates from the opponent's hit on)."""


def scenario(name: str) -> Scenario:
    """The scenario of a name; ``TypeError`` for a name that is no string, ``ValueError``
    naming the allowed ones for an unknown one."""
    _checks.instance("scenario", name, str)
    if name not in SCENARIOS:
        raise InputError("scenario", f"must be one of {', '.join(SCENARIOS)}, got {name!r}")
    return SCENARIOS[name]


def oracle_base(name: str) -> str | None:
    """The generator an oracle row's name stands for (``EOMPC-ORACLE`` → ``EOMPC``), or
    None for a name that is not an oracle's (``compiled:DIR`` never is)."""
    if isinstance(name, str) and name.endswith(ORACLE) and len(name) > len(ORACLE) \
            and ":" not in name:  # compiled:DIR plays as its export, never as an oracle
        return name[:-len(ORACLE)]
    return None


def paper_differences(settings: RallySettings, *, drift: str | None = None,
                      adapt: bool = False, power: PowerModel | None = None) -> list[str]:
    """How a rally differs from the paper's series (84 hits, a vision regime of
    :data:`PAPER_VISION`, Table 1 power model, no drift, nothing adapting), in words; empty:
    its Table 3 is comparable."""
    default = RallySettings(hits=settings.hits, seed=settings.seed)
    return [why for differs, why in (
        (settings.hits != PAPER_HITS, f"{settings.hits} hits, not {PAPER_HITS}"),
        (settings.vision not in PAPER_VISION, f"vision {settings.vision}"),
        (settings.homing_time != default.homing_time, f"homing {settings.homing_time:g} s"),
        (tuple(settings.pause) != default.pause,
         f"pauses {settings.pause[0]:g}–{settings.pause[1]:g} s"),
        (settings.home != default.home, f"home {settings.home:g} m"),
        (drift is not None, f"drift {drift}"),
        (adapt, "adaptive EOMPC"),
        (power is not None and power != PowerModel.table1(), "another power model"))
        if differs]


def summary(runs: dict[str, GeneratorRun], settings: RallySettings, *,
            drift: str | None = None, adapt: bool = False,
            power: PowerModel | None = None, scenario: str | None = None) -> dict:
    """The rally's JSON summary (deterministic for a seed: no timings).

    ``drift``, ``adapt`` and ``power`` are how the rally was played (:func:`play`'s); they
    decide whether the paper's Table 3 is comparable (:func:`paper_differences`): only then do
    the rows carry its figures (``paper_energy_kJ``, ``paper_missed_hits``), the paper's
    row named by ``paper_row`` (:data:`PAPER_ROWS`: ``PEOS-PAPER`` beside the paper's PEOS);
    ``not_comparable`` says why not. ``scenario`` is the name of
    the :data:`SCENARIOS` entry played (None: none named).

    A generator ``G`` played beside its oracle row ``G-ORACLE`` and ``BOUND`` has its loss
    above the bound split (:func:`gap_split`): ``information_kJ`` (G − G-ORACLE: what not
    knowing the future costs) and ``planning_kJ`` (G-ORACLE − BOUND); the oracle's row counts
    the windows where it does not lie between the two (``oracle_windows``).
    """
    ptos = runs.get("PTOS")
    bound = runs.get("BOUND")
    generators: dict[str, dict] = {}
    differences = paper_differences(settings, drift=drift, adapt=adapt, power=power)
    if scenario is not None and scenario not in SCENARIOS:
        raise InputError("scenario", f"must be None or one of {', '.join(SCENARIOS)}, got "
                                     f"{scenario!r}")
    out = {"hits": settings.hits, "seed": settings.seed,
           "duration_s": round(next(iter(runs.values())).duration_s, 6) if runs else 0.0,
           "settings": {"homing_time_s": settings.homing_time, "pause_s": list(settings.pause),
                        "home_m": settings.home, "miss_tolerance_m": MISS_TOL,
                        "vision": settings.vision},
           "scenario": scenario, "drift": drift, "adapt": adapt,
           "power_model": "table1" if power is None or power == PowerModel.table1()
           else dataclasses.asdict(power),
           "paper_comparable": not differences, "not_comparable": differences,
           "generators": generators}
    for name, run in runs.items():
        err = np.array([h.error_ref for h in run.hits])
        err_true = np.array([h.error_true for h in run.hits])
        row: dict[str, Any] = {"energy_kJ": run.energy_kJ, "loss_kJ": run.loss_kJ,
               "missed_hits": int(np.sum(err > MISS_TOL)),
               "mean_abs_error_m": float(err.mean()), "max_abs_error_m": float(err.max()),
               "mean_abs_error_true_m": float(err_true.mean()),
               "max_abs_error_true_m": float(err_true.max()),
               "fallback_steps": int(sum(h.fallback_steps for h in run.hits)),
               "late_steps": int(sum(h.late_steps for h in run.hits)),
               "unsettled_windows": int(sum(not h.settled for h in run.hits)),
               "limit_violations": run.limit_violations,
               "saving_vs_ptos": None if ptos is None else 1.0 - run.energy_kJ / ptos.energy_kJ,
               "gap_to_bound": None if bound is None else run.energy_kJ / bound.energy_kJ - 1,
               "loss_gap_to_bound": None if bound is None or bound.loss_kJ <= 0 else
               run.loss_kJ / bound.loss_kJ - 1}
        if name in PAPER_ROWS:
            row["paper_row"] = PAPER_ROWS[name]
            if not differences:
                row["paper_energy_kJ"], row["paper_missed_hits"] = \
                    PAPER_TABLE3[PAPER_ROWS[name]]
        if run.estimate is not None:
            row.update(run.estimate)
        generators[name] = row
    if bound is not None:
        for name, run in runs.items():
            oracle = runs.get(name + ORACLE)
            if oracle is not None and oracle_base(name) is None:
                split, windows = gap_split(run, oracle, bound)
                generators[name].update(split)
                generators[name + ORACLE]["oracle_windows"] = windows
    return out


def gap_split(run: GeneratorRun, oracle: GeneratorRun, bound: GeneratorRun
              ) -> tuple[dict[str, float], dict[str, int]]:
    """A run's loss above the bound, split into information and planning, and the windows
    where its oracle does not lie between the bound and the run.

    Returns
    -------
    (dict, dict)
        ``information_kJ`` = loss(run) − loss(oracle), ``planning_kJ`` = loss(oracle) −
        loss(bound) (together the loss above the bound) [kJ], the same over the windows where
        the run, its oracle and the bound all make the hit (``information_hit_kJ``,
        ``planning_hit_kJ``: a missed hit saves energy, so the rally's totals can make
        information look free); and, over those windows where both runs also start and end
        at rest at home (as the bound's window does): ``compared`` (their number),
        ``below_bound`` (the oracle's window loss under the bound's by more than 1e-9 kJ: a
        bound that is not one) and ``above_run`` (the oracle's loss over the run's: knowing
        the future cost energy there).
    """
    compared = below = above = 0
    info = plan = 0.0
    at_home = True  # both runs start the window at rest at home
    if not len(run.hits) == len(oracle.hits) == len(bound.hits):
        raise InputError("oracle", f"must have played the run's {len(run.hits)} hits (bound "
                                   f"{len(bound.hits)}), got {len(oracle.hits)}")
    for r, o, b in zip(run.hits, oracle.hits, bound.hits, strict=True):
        hit, home = max(r.error_ref, o.error_ref, b.error_ref) <= MISS_TOL, at_home
        at_home = r.settled and o.settled
        if not hit:
            continue
        info += r.loss_kJ - o.loss_kJ
        plan += o.loss_kJ - b.loss_kJ
        if home and at_home:
            compared += 1
            below += o.loss_kJ < b.loss_kJ - 1e-9
            above += o.loss_kJ > r.loss_kJ + 1e-9
    return ({"information_kJ": run.loss_kJ - oracle.loss_kJ,
             "planning_kJ": oracle.loss_kJ - bound.loss_kJ,
             "information_hit_kJ": info, "planning_hit_kJ": plan},
            {"compared": compared, "below_bound": below, "above_run": above})


def format_table(summary: dict, run_time_s: float | None = None) -> str:
    """The rally's table, beside the paper's Table 3 where it is comparable (84 hits, the
    default or the paper vision, Table 1, nothing drifting or adapting); else the paper's
    columns are left out and the reason is said. Rows with an oracle beside them get the
    split of their loss above the bound."""
    comparable = summary.get("paper_comparable", False)
    lines = [(f"Rally: {summary['hits']} hits, seed {summary['seed']}, "
             f"{summary['duration_s'] / 60:.1f} min"), scenario_line(summary)]
    if comparable:
        beside = [f"; {name} beside the paper's {g['paper_row']}"
                  for name, g in summary["generators"].items()
                  if g.get("paper_row", name) != name]
        lines.append(f"Paper (Table 3): comparable — 84 hits, vision "
                     f"{summary['settings'].get('vision', 'default')}" + "".join(beside))
    else:
        why = "; ".join(summary.get("not_comparable", [])) or "an older summary"
        lines.append(f"Paper (Table 3, 84 hits, the default or the paper's vision): not "
                     f"comparable "
                     f"({why}); its columns are left out")

    def paper(text: object, width: int) -> str:  # a paper column, or none
        return f" {text:>{width}}" if comparable else ""

    width = max([10] + [len(n) for n in summary["generators"]])
    lines += ["", (f"{'generator':<{width}} {'energy kJ':>10}{paper('paper', 7)} {'missed':>7}"
                   f"{paper('paper', 6)} {'mean err mm':>12} {'max err mm':>11} "
                   f"{'saving vs PTOS':>15} {'loss vs bound':>14}")]
    with_violations = any("limit_violations" in g for g in summary["generators"].values())
    if with_violations:
        lines[-1] += f" {'limit violations':>17}"
    for name, g in summary["generators"].items():
        pe = g.get("paper_energy_kJ")
        pm = g.get("paper_missed_hits")
        saving = g.get("saving_vs_ptos")
        lines.append(
            f"{name:<{width}} {g['energy_kJ']:>10.1f}{paper('' if pe is None else f'{pe:.0f}', 7)}"
            f" {g['missed_hits']:>7d}{paper('' if pm is None else pm, 6)}"
            f" {g['mean_abs_error_m'] * 1e3:>12.1f} {g['max_abs_error_m'] * 1e3:>11.1f}"
            f" {'' if saving is None else f'{saving * 100:.0f} %':>15}"
            f" {_ratio(g.get('loss_gap_to_bound')):>14}")
        if with_violations:
            lv = g.get("limit_violations")
            lines[-1] += f" {'' if lv is None else lv:>17}"
    split = {name: g for name, g in summary["generators"].items() if "information_kJ" in g}
    if split:
        lines += ["", "Loss above BOUND, split by the oracle rows (NAME-ORACLE: told the final "
                      "interception point and the true hit time from the first estimate on), "
                      "over the windows NAME, its oracle and BOUND all hit:",
                  f"{'generator':<{width}} {'above bound kJ':>15} {'information kJ':>15} "
                  f"{'planning kJ':>12} {'below bound':>12} {'above NAME':>11}"]
        for name, g in split.items():
            w = summary["generators"][name + ORACLE].get("oracle_windows", {})
            n = w.get("compared", 0)
            lines.append(f"{name:<{width}} "
                         f"{g['information_hit_kJ'] + g['planning_hit_kJ']:>15.2f} "
                         f"{g['information_hit_kJ']:>15.2f} {g['planning_hit_kJ']:>12.2f} "
                         f"{w.get('below_bound', 0):>5d} of {n:<4d} "
                         f"{w.get('above_run', 0):>4d} of {n:<4d}")
        lines.append("below bound / above NAME: windows (all three hit, both runs from and to "
                     "rest at home) where the oracle's loss is under BOUND's (never, for a true "
                     "bound) or over the generator's (docs/rally.md says why).")
    for name, g in summary["generators"].items():
        if "estimate" in g:
            est, std, true = g["estimate"], g["estimate_std"], g["true_model_end"]
            lines += ["", f"{name}'s power model at the end (estimate ± one sigma; the meter's "
                          f"truth then):"]
            lines += [f"  {c} = {est[c]:.5g} ± {std[c]:.2g} {unit}   (truth {true[c]:.5g})"
                      for c, unit in (("c0", "kW"), ("c1", "kW s²/m²"), ("c2", "kW s³/m²"),
                                      ("c3", "kW s⁴/m²"))]
    if run_time_s is not None:
        lines += ["", f"run time {run_time_s:.1f} s"]
    if "BOUND" in summary["generators"]:
        lines += [("BOUND: a lower bound of the loss of any motion within the limits, per window "
                   "as scored (within 3 cm at the hit time, at any speed); it misses only the "
                   "hits no motion can make. loss vs bound = loss / bound loss.")]
    return "\n".join(lines)


def _ratio(gap: float | None) -> str:
    return "" if gap is None else f"{gap + 1:.2f}x"
