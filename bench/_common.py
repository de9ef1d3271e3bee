"""What the bench scripts share: timing, the record of the machine, the JSON result file.

Each script builds its ``argparse`` parser, adds :func:`add_out_options` and calls
:func:`begin` (which refuses an existing ``--out`` before anything is timed), measures, then
calls :func:`finish` (which writes the JSON, atomically, NaN refused) before it prints.
The scripts run as ``python bench/<name>.py``: this folder is then first on ``sys.path``.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

import eomotion
from eomotion.core._io import check_writable, dumps_json, write_json

_NOT_SETTINGS = ("out", "force", "json")
T = TypeVar("T")


def times(fn: Callable[[], object], repeat: int, *, warmup: bool = False) -> list[float]:
    """Wall times [s] of ``repeat`` calls of ``fn``, after one untimed call with ``warmup``."""
    if warmup:
        fn()
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def timed(fn: Callable[[], T]) -> tuple[T, float]:
    """``fn()`` and its wall time [s], one call."""
    t0 = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - t0


def median(samples: Sequence[float], scale: float = 1.0) -> float:
    """Median of ``samples`` times ``scale`` (1e3 for ms, 1e6 for µs)."""
    return statistics.median(samples) * scale


def step_times(gen, y0: float, target: float, deadline: float, v0: float = 0.0) -> list[float]:
    """Wall time [s] of every ``gen.step`` of one fixed-target move, up to its deadline
    (the generator alone, no plant)."""
    gen.reset(y0, v0)
    out = []
    for k in range(int(round(deadline / gen.dt))):
        t0 = time.perf_counter()
        gen.step(target, deadline - k * gen.dt)
        out.append(time.perf_counter() - t0)
    return out


def latency_us(samples: Sequence[float]) -> dict[str, float | int]:
    """Steps, median and p99 [µs] of per-step wall times [s]."""
    return {"steps": len(samples), "median_us": median(samples, 1e6),
            "p99_us": float(np.percentile(samples, 99)) * 1e6}


def add_out_options(ap: argparse.ArgumentParser) -> None:
    """``--out PATH`` and ``--force``."""
    ap.add_argument("--out", metavar="PATH",
                    help="write the results as JSON to PATH (refused if it exists)")
    ap.add_argument("--force", action="store_true", help="with --out, replace an existing file")


@dataclass(frozen=True)
class Run:
    """A bench run under way: its options and the state of the machine when it started."""

    args: argparse.Namespace
    started: str
    load_start: list[float] | None
    t0: float


def _load() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):  # not on every platform
        return None


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def begin(ap: argparse.ArgumentParser, argv: Sequence[str] | None) -> Run:
    """Parse ``argv``; an ``--out`` that cannot be written stops here, before any timing."""
    args = ap.parse_args(argv)
    if args.out is not None:
        try:
            check_writable(args.out, overwrite=args.force)
        except (TypeError, ValueError) as exc:
            ap.error(str(exc))
    return Run(args, _now(), _load(), time.perf_counter())


def environment(run: Run) -> dict[str, object]:
    """Versions, cores and the load average at the start and the end of the run."""
    return {"eomotion": eomotion.__version__, "python": platform.python_version(),
            "numpy": np.__version__, "platform": platform.platform(),
            "cpu_count": os.cpu_count(), "loadavg_start": run.load_start,
            "loadavg_end": _load()}


def finish(run: Run, script: str, settings: dict[str, object],
           results: dict[str, object]) -> dict[str, object]:
    """The whole record; written to ``--out`` first if given (atomically, NaN refused)."""
    options = {k: v for k, v in vars(run.args).items() if k not in _NOT_SETTINGS}
    record = {"script": f"bench/{script}", "started": run.started, "finished": _now(),
              "wall_s": time.perf_counter() - run.t0,
              "settings": {"options": options, **settings},
              "environment": environment(run), "results": results}
    if run.args.out is not None:
        try:
            write_json(run.args.out, record, overwrite=run.args.force)
        except (OSError, ValueError) as exc:
            sys.exit(f"{script}: {exc}")
        print(f"wrote {run.args.out}", file=sys.stderr)
    return record


def print_json(record: dict[str, object]) -> None:
    """The record on standard output (``--json``), NaN refused as in the file."""
    print(dumps_json(record))


def seeds_of(text: str) -> list[int]:
    """Seeds of ``'0-9'`` or ``'0,3,5'``; an ``argparse`` error otherwise."""
    try:
        if "-" in text:
            lo, hi = text.split("-")
            seeds = list(range(int(lo), int(hi) + 1))
        else:
            seeds = [int(s) for s in text.split(",")]
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"seeds must be 'A-B' or 'A,B,...' of integers >= 0, "
                                         f"got {text!r}")
    return seeds


def add_rally_options(ap: argparse.ArgumentParser, *, workers: bool = True) -> None:
    """``--seeds`` (0-9), ``--hits`` (84), ``--workers`` (2) and ``--json``: the options of
    the scripts that play rallies over seeds."""
    ap.add_argument("--seeds", type=seeds_of, default="0-9",
                    help="seeds, '0-9' or '0,3,5' (0-9)")
    ap.add_argument("--hits", type=int, default=84, help="hits per rally (84)")
    if workers:
        ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true", help="print the JSON record")
