"""``eomotion bench``: time EOMPC's and TOMPC's steps (:mod:`eomotion.analysis.benchmark`)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from eomotion.cli._args import _command

OPTIONS: dict[str, str] = {}
"""The library's argument names this command passes an option to, by the option's name (an
:class:`~eomotion.core.errors.InputError` about one is said with the option)."""


def add_parser(sub: Any) -> None:
    """Add ``bench`` to the sub-commands ``sub``."""
    b = _command(sub, "bench", description="Time EOMPC's and TOMPC's steps with DAQP, and with "
                 "qpOASES when CasADi is installed (pip install 'eomotion[qpoases]').")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.add_argument("--quick", action="store_true", help="Nmax 35 only, no 1 kHz row")
    b.set_defaults(func=command, option_of=OPTIONS)


def command(args: argparse.Namespace) -> int:
    """Run ``eomotion bench``."""
    from eomotion.analysis import benchmark
    from eomotion.core._io import dumps_json

    backends = benchmark.available_backends()
    if "qpoases" not in backends:
        print("eomotion: note: CasADi is not installed, so the qpOASES rows are left out "
              "(DAQP only); pip install 'eomotion[qpoases]' brings them", file=sys.stderr)
    rows = benchmark.run(n_max_list=(35,) if args.quick else (35, 70, 140),
                         with_1khz=not args.quick, backends=backends)
    if args.json:
        print(dumps_json(benchmark.to_dict(rows), indent=None))
    else:
        print(benchmark.format_table(rows))
    return 0
