"""``eomotion tune-peos`` (tune PEOS lookup tables with NSGA-II) and ``eomotion tables show``
(print and draw a table file)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from eomotion.cli._args import _command, _int_at_least, _Parser, _path
from eomotion.cli._inputs import _power, _tables

OPTIONS: dict[str, str] = {}
"""The library's argument names this command passes an option to, by the option's name (an
:class:`~eomotion.core.errors.InputError` about one is said with the option)."""


def add_parser(sub: Any) -> None:
    """Add ``tune-peos`` and ``tables`` (with ``tables show``) to the sub-commands ``sub``."""
    from eomotion.generators.peos.tuning import TuneSettings

    t = _command(sub, "tune-peos")
    t.add_argument("--generations", type=_int_at_least(1), default=TuneSettings.generations,
                   help=f"NSGA-II generations (default {TuneSettings.generations})")
    t.add_argument("--population", type=_int_at_least(4), default=TuneSettings.population,
                   help=f"individuals per generation (default {TuneSettings.population})")
    t.add_argument("--seed", type=_int_at_least(0), default=0, help="random seed (default 0)")
    t.add_argument("--out", type=_path, required=True, metavar="FILE.json", help="tables to write")
    t.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    t.add_argument("--plot", type=_path, default=None, metavar="DIR",
                   help="also draw the â and v̂ maps and the Pareto front into DIR "
                        "(created if need be)")
    t.add_argument("--power-model", type=_path, default=None, metavar="FILE",
                   help="power model JSON (default: Table 1)")
    t.add_argument("--paper", action="store_true",
                   help="the paper's tables: its grid, moves from rest only (no start-velocity "
                        "axis); seed 0 gives the shipped peos_tables_paper.json")
    t.set_defaults(func=tune, option_of=OPTIONS)

    tb = _command(sub, "tables")
    tsub = tb.add_subparsers(dest="tables_command", required=True, parser_class=_Parser)
    show = _command(tsub, "tables show")
    show.add_argument("file", nargs="?", type=_path, default=None,
                      help="table file (default: the shipped tables)")
    show.add_argument("--plot", type=_path, default=None, metavar="DIR",
                      help="draw the maps and the Pareto front into DIR (created if need be)")
    show.add_argument("--force", action="store_true", help="overwrite existing figures")
    show.add_argument("--paper", action="store_true",
                      help="the shipped paper tables (PEOS-PAPER's) instead of the default ones")
    show.set_defaults(func=show_tables, option_of=OPTIONS)


def tune(args: argparse.Namespace) -> int:
    """Run ``eomotion tune-peos``."""
    from tqdm import tqdm

    from eomotion.core._io import check_writable
    from eomotion.generators.peos import tuning

    make = tuning.TuneSettings.paper if args.paper else tuning.TuneSettings
    settings = make(generations=args.generations, population=args.population)
    check_writable(args.out, overwrite=args.force)
    if args.plot is not None:
        _check_plot_folder(args.plot, force=args.force)
    power = _power(args.power_model).check_spends(
        "the default power model" if args.power_model is None
        else f"--power-model {args.power_model!r}")
    checkpoint = Path(args.out).with_name(Path(args.out).name + ".checkpoint")
    resumed = checkpoint.exists()
    bar = tqdm(total=settings.generations, desc="NSGA-II", unit="gen", file=sys.stderr,
               disable=None)
    if resumed:
        print(f"eomotion: resuming from {checkpoint}", file=sys.stderr)

    def progress(gen: int, total: int) -> None:
        bar.n = gen
        bar.refresh()

    try:
        tables = tuning.tune(settings, power=power, rng=args.seed, checkpoint=checkpoint,
                             progress=progress)
    except KeyboardInterrupt:
        bar.close()
        if checkpoint.exists():
            print(f"eomotion: interrupted; progress kept in {checkpoint} — run the same "
                  f"command again to resume", file=sys.stderr)
        else:
            print("eomotion: interrupted before the first generation ended; nothing kept",
                  file=sys.stderr)
        return 130
    finally:
        bar.close()
    tables.save(args.out, overwrite=args.force)
    checkpoint.unlink(missing_ok=True)  # only once the tables are safe
    print(f"wrote {args.out} ({tables.pareto_points} Pareto points)")
    if args.plot is not None:
        _plot_tables(tables, args.plot, force=args.force)
    return 0


_TABLE_FIGURES = ("peos_amax.png", "peos_vmax.png", "peos_pareto.png")
"""The figures ``--plot DIR`` draws of PEOS tables (:func:`eomotion.viz.plots.plot_tables`)."""


def _check_plot_folder(path: str, *, force: bool) -> None:
    """The figures can go into ``path`` (created only when they are drawn: a run that fails
    leaves no empty folder)."""
    from eomotion.core._io import check_folder

    check_folder(path, _TABLE_FIGURES, overwrite=force, what="--plot")


def _plot_tables(tables: Any, folder: str, *, force: bool) -> None:
    from eomotion.viz.plots import plot_tables

    Path(folder).mkdir(parents=True, exist_ok=True)
    for path in plot_tables(tables, folder, overwrite=force):
        print(f"wrote {path}")


def show_tables(args: argparse.Namespace) -> int:
    """Run ``eomotion tables show``."""
    from eomotion.core.errors import InputError
    from eomotion.generators.peos.tables import PEOSTables

    if args.paper and args.file is not None:
        raise InputError("--paper", message=f"--paper shows the shipped paper tables: give "
                                            f"it or a file, not both (got {args.file!r})")
    tables = PEOSTables.paper() if args.paper else _tables(args.file, "file")
    if args.plot is not None:
        _check_plot_folder(args.plot, force=args.force)
    print(tables.format(args.file or ("shipped paper tables" if args.paper
                                      else "shipped tables")))
    if args.plot is not None:
        _plot_tables(tables, args.plot, force=args.force)
    return 0
