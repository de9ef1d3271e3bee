"""``eomotion study``: run or resume a study, redraw its report, print the example spec.

Its library imports sit inside :func:`command`, so that the study's imports
(Dask, pyarrow) load only when it is asked for; without them (the extra ``eomotion[study]``)
it says so in one line, exit 2. ``--example`` needs neither.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from typing import Any

from eomotion.cli._args import _command, _int_at_least, _path
from eomotion.core.errors import InputError

OPTIONS: dict[str, str] = {"workers": "--workers", "scheduler": "--scheduler"}
"""The library's argument names this command passes an option to, by the option's name (an
:class:`~eomotion.core.errors.InputError` about one is said with the option)."""


def add_parser(sub: Any) -> None:
    """Add ``study`` to the sub-commands ``sub``."""
    s = _command(sub, "study", description="eomotion study SPEC.toml --out DIR runs (or resumes) a "
                                   "study; eomotion study DIR --report redraws its report; "
                                   "eomotion study --example prints an example spec.")
    s.add_argument("source", nargs="?", type=_path, default=None, metavar="SPEC_OR_DIR",
                   help="the spec (TOML), or with --report the study folder")
    s.add_argument("--out", type=_path, default=None, metavar="DIR",
                   help="study folder: results.parquet, summary.json, report.html")
    s.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run on an existing Dask cluster (default: a local one)")
    s.add_argument("--workers", type=_int_at_least(1), default=None,
                   help="local worker processes (default: one per core)")
    s.add_argument("--force", action="store_true",
                   help="replace the results of another spec in --out")
    s.add_argument("--report", action="store_true",
                   help="redraw summary and report of the study folder SPEC_OR_DIR")
    s.add_argument("--example", action="store_true", help="print the example spec")
    s.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    s.set_defaults(func=command, option_of=OPTIONS)


def command(args: argparse.Namespace) -> int:
    """Run the ``study`` sub-command; bad input raises ``ValueError`` (one line, exit 2)."""
    from eomotion.core._io import dumps_json
    from eomotion.study import missing
    from eomotion.study.spec import EXAMPLE

    if args.example:
        if args.source is not None or args.out is not None or args.report:
            raise InputError("--example", message="--example takes no spec, --out or --report")
        sys.stdout.write(EXAMPLE)
        return 0
    if missing():  # Dask and pyarrow: the extra eomotion[study]
        raise InputError("study", message=missing())
    if args.source is None:
        raise InputError("source", message=(
            "study needs a spec (eomotion study SPEC.toml --out DIR), a folder "
            "with --report, or --example"))
    if args.report:
        if args.out is not None or args.scheduler is not None or args.workers is not None:
            raise InputError("--report", message=(
                "--report redraws from the stored results of SPEC_OR_DIR alone: "
                "no --out, --scheduler or --workers"))
        from eomotion.study.report import format_table, write_report
        from eomotion.study.runner import read_spec

        folder = Path(args.source)
        if not folder.is_dir():
            raise InputError("--report", message=(
                f"--report needs a study folder, got {args.source!r}"))
        read_spec(folder)  # a clear error for a folder that is no study
        summary = write_report(folder)
        print(dumps_json(summary, indent=None) if args.json else format_table(summary))
        if not args.json:
            print(f"\nreport: {folder / 'report.html'}")
        return 0
    if args.out is None:
        raise InputError("--out", message=(
            "--out DIR is required to run a study (a rerun into the same DIR "
            "resumes it)"))
    from eomotion.study.report import format_table, write_report
    from eomotion.study.runner import run_study
    from eomotion.study.spec import load

    spec = load(args.source)
    previous = signal.signal(signal.SIGTERM, _interrupt)  # a kill stops it as Ctrl-C does
    try:
        run = run_study(spec, args.out, scheduler=args.scheduler, workers=args.workers,
                        force=args.force)
    except KeyboardInterrupt:
        print(f"eomotion: interrupted; the finished tasks are in {args.out!r} (rerun the same "
              f"command to resume)", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    summary = write_report(run.folder)
    if args.json:
        print(dumps_json(summary, indent=None))
    else:
        print(format_table(summary))
        print(f"\n{run.done} tasks run, {run.skipped} found done, in {run.wall_s:.1f} s on "
              f"{run.workers} workers; report: {run.folder / 'report.html'}")
    return 0


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt
