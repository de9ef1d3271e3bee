"""``eomotion rally``: play the paper's badminton rally, write its results and report
(:mod:`eomotion.badminton.play`)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from eomotion.cli._args import _command, _finite, _finite_or_inf, _int_at_least, _path
from eomotion.cli._inputs import _power, _tables, _with_compiled
from eomotion.core.errors import InputError

OPTIONS: dict[str, str] = {
    "hits": "--hits", "seed": "--seed", "homing_time": "--homing", "jmax": "--jmax",
    "workers": "--workers", "out": "--out",
}
"""The library's argument names this command passes an option to, by the option's name (an
:class:`~eomotion.core.errors.InputError` about one is said with the option)."""


def add_parser(sub: Any) -> None:
    """Add ``rally`` to the sub-commands ``sub``."""
    from eomotion.badminton.play import default_generators, generator_names
    from eomotion.badminton.rally import RallySettings
    from eomotion.badminton.table3 import SCENARIOS
    from eomotion.badminton.vision import REGIMES

    r = _command(sub, "rally")
    r.add_argument("--seed", type=_int_at_least(0), default=0,
                   help="seed of shots and measurements (0)")
    r.add_argument("--hits", type=_int_at_least(1), default=84,
                   help="shuttles to intercept (84)")
    rally_names = generator_names()
    r.add_argument("--scenario", default="default", choices=tuple(SCENARIOS),
                   help="default: eomotion's generators under the calibrated vision; paper: "
                        "the paper's four as it ran them (" + ", ".join(
                            SCENARIOS["paper"].generators) + ") under the paper vision "
                        "regime, beside its Table 3 (docs/rally.md)")
    r.add_argument("--generators", default=None, metavar="LIST",
                   help=f"comma-separated, of {', '.join(rally_names)}, any of them with "
                        f"-ORACLE (told the final interception point and the true hit time "
                        f"from the first estimate on), and compiled:DIR (an export built in "
                        f"DIR) (default: the scenario's; for default "
                        f"{', '.join(default_generators())})")
    r.add_argument("--oracle", action="store_true",
                   help="also play each generator's -ORACLE row and split its loss above "
                        "BOUND into information and planning")
    r.add_argument("--tables", type=_path, default=None, metavar="FILE",
                   help="lookup tables of PEOS (and of PEOS-PAPER, in place of the paper's)")
    r.add_argument("--power-model", type=_path, default=None, metavar="FILE",
                   help="power model JSON for EOMPC and the energies (default: Table 1)")
    r.add_argument("--jmax", type=_finite_or_inf, default=math.inf, metavar="J",
                   help="jerk limit [m/s³] of the axis of the peers that plan on a "
                        "jerk-limited one, Ruckig (the paper's four play on the rigid axis) "
                        "(default: none)")
    r.add_argument("--drift", default=None, metavar="SPEC",
                   help="the plant's power model drifts linearly over the rally, e.g. "
                        "'c3=+50%%,c1=+20%%' (c0, c1, c3); energies use the drifting model")
    r.add_argument("--adapt", action="store_true",
                   help="EOMPC estimates its power model online from the drive's meter")
    r.add_argument("--no-bound", action="store_true", help="leave out the BOUND row")
    r.add_argument("--homing", type=_finite, default=RallySettings.homing_time, metavar="S",
                   help=f"homing time after a hit [s] (default {RallySettings.homing_time:g})")
    r.add_argument("--out", type=_path, default=None, metavar="DIR",
                   help="output folder (default: a new eomotion-out/rally-<time>)")
    r.add_argument("--force", action="store_true", help="write into a non-empty --out")
    r.add_argument("--json", action="store_true", help="print the JSON summary")
    r.add_argument("--workers", type=_int_at_least(1), default=None,
                   help="parallel processes (default: one per core)")
    r.add_argument("--vision", default=None, choices=tuple(REGIMES),
                   help="vision regime: default (benign), paper (estimates from the "
                        "opponent's hit on, as the paper describes), poor (docs/rally.md) "
                        "(default: the scenario's)")
    r.set_defaults(func=command, option_of=OPTIONS)


def command(args: argparse.Namespace) -> int:
    """Run ``eomotion rally``: check every input, play, write the results and the report."""
    from tqdm import tqdm

    from eomotion.badminton.play import (
        check_output_folder,
                new_output_folder,
        play,
        write_results,
    )
    from eomotion.badminton.rally import RallySettings
    from eomotion.badminton.table3 import SCENARIOS, format_table

    _with_compiled()
    vision = SCENARIOS[args.scenario].vision
    if args.vision is not None and args.scenario != "default" and args.vision != vision:
        raise InputError("--vision", message=(
            f"--scenario {args.scenario} plays --vision {vision}, got --vision {args.vision} "
            f"(leave --vision out, or play --scenario default)"))
    vision = args.vision or vision
    settings = RallySettings(hits=args.hits, seed=args.seed, homing_time=args.homing,
                             vision=vision)
    names = _generator_names(args)
    _check_inputs(args, names)
    out = Path(args.out) if args.out is not None else new_output_folder()
    check_output_folder(out, force=args.force)
    bar = tqdm(total=settings.hits * (1 + len(names)), desc="rally", unit="hit",
               file=sys.stderr, disable=None)

    def progress(done: int, total: int) -> None:
        bar.n = done
        bar.refresh()

    try:
        result = play(settings, names, tables=None if args.tables is None
                      else _tables(args.tables, "--tables"), power=_power(args.power_model),
                      workers=args.workers, jmax=args.jmax, with_bound=not args.no_bound,
                      progress=progress, drift=args.drift, adapt=args.adapt,
                      scenario=args.scenario if vision == SCENARIOS[args.scenario].vision
                      else None)
    except KeyboardInterrupt:
        bar.close()
        print("eomotion: interrupted; nothing was written", file=sys.stderr)
        return 130
    finally:
        bar.close()
    brief = _brief(result.summary)
    folder = write_results(result, out, force=args.force)
    if args.json:
        print(brief)
    else:
        print(format_table(result.summary, result.run_time_s))
        print(f"\nresults and report: {folder / 'report.html'}")
    return 0


def _generator_names(args: argparse.Namespace) -> list[str]:
    """The generators of ``--generators``, each once, in order (upper case, ``compiled:DIR``
    as given)."""
    from eomotion.badminton.play import default_generators, generator_names, known_generator
    from eomotion.badminton.table3 import ORACLE, oracle_base
    from eomotion.generators.registry import has_argument, info, which

    known = generator_names()
    given = ",".join(default_generators(args.scenario)) if args.generators is None \
        else args.generators
    names = list(dict.fromkeys(n.strip() if has_argument(n.strip()) else n.strip().upper()
                               for n in given.split(",") if n.strip()))
    if not names or not all(map(known_generator, names)):
        raise InputError("--generators", message=(
            f"--generators must list some of {', '.join(known)}, any with {ORACLE}, or "
            f"compiled:DIR, got {given!r}"))
    if args.oracle and args.no_bound:
        raise InputError("--oracle", message=(
            "--oracle splits each generator's loss above BOUND: it needs the BOUND row, "
            "drop --no-bound"))
    if args.oracle:
        names += [n + ORACLE for n in names
                  if oracle_base(n) is None and not has_argument(n) and n + ORACLE not in names]
    if args.adapt and not any(info(oracle_base(n) or n).adapts for n in names):
        # as move --adapt: never a flag that does nothing
        takers = " or ".join(n.upper() for n in which(lambda g: g.adapts))
        raise InputError("--adapt", message=(
            f"--adapt needs {takers} in --generators (the generator with a "
            f"power model to adapt), got --generators {args.generators}"))
    return names


def _check_inputs(args: argparse.Namespace, names: list[str]) -> None:
    """Everything a worker would read, checked here before any simulation: a bad file or
    setting fails in one line now, not in a worker process."""
    from eomotion.badminton.table3 import oracle_base
    from eomotion.generators.registry import GeneratorSpec, has_argument, info

    names = list(dict.fromkeys(oracle_base(n) or n for n in names))
    for name in names:
        if has_argument(name):  # an export that is not built fails now, not in a worker
            close = getattr(GeneratorSpec(name).build(), "close", None)
            if callable(close):
                close()
    with_tables = [n for n in names if info(n).takes("tables")]
    for name in with_tables:  # the file, and the axis
        GeneratorSpec(name, tables=_tables(args.tables, "--tables", note=True)).build()
    if not with_tables and args.tables is not None:
        _tables(args.tables, "--tables")
    _power(args.power_model).check_spends(
        "the default power model" if args.power_model is None
        else f"--power-model {args.power_model!r}")
    if args.drift is not None:
        from eomotion.core.drift import Drift

        Drift.parse(args.drift, 1.0)  # a bad spec fails before any simulation
    if args.power_model is not None:  # a model a generator's objective refuses fails now
        for name in names:
            if info(name).takes("power"):
                GeneratorSpec(name, power=_power(args.power_model)).build()


_BRIEF_KEYS = ("energy_kJ", "loss_kJ", "missed_hits", "mean_abs_error_m", "max_abs_error_m",
               "fallback_steps", "gap_to_bound", "loss_gap_to_bound", "limit_violations",
               "paper_energy_kJ", "paper_missed_hits", "information_kJ", "planning_kJ",
               "information_hit_kJ", "planning_hit_kJ", "oracle_windows", "estimate",
               "estimate_std", "true_model_end")
"""The per-generator figures ``rally --json`` prints (all of them are in summary.json)."""


def _brief(s: dict[str, Any]) -> str:
    """``rally --json``'s one line: the summary's settings and each generator's figures (NaN
    refused before anything is written)."""
    from eomotion.core._io import dumps_json

    return dumps_json({"hits": s["hits"], "seed": s["seed"], **{
        k: s.get(k) for k in ("scenario", "settings", "drift", "adapt", "power_model",
                              "paper_comparable",
                              "not_comparable")}, "generators": {
        name: {k: g.get(k) for k in _BRIEF_KEYS if k in g}
        for name, g in s["generators"].items()}}, indent=None)
