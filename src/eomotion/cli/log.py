"""``eomotion simulate-log``: write a synthetic power log (CSV) of moves
(:mod:`eomotion.power.synthetic`)."""

from __future__ import annotations

import argparse
from typing import Any

from eomotion.cli._args import _command, _finite, _int_at_least, _path

OPTIONS: dict[str, str] = {"duration": "--duration", "seed": "--seed"}
"""The library's argument names this command passes an option to, by the option's name (an
:class:`~eomotion.core.errors.InputError` about one is said with the option)."""


def add_parser(sub: Any) -> None:
    """Add ``simulate-log`` to the sub-commands ``sub``."""
    sl = _command(sub, "simulate-log")
    sl.add_argument("--out", type=_path, required=True, metavar="LOG.csv", help="log to write")
    sl.add_argument("--duration", type=_finite, default=500.0, help="seconds of log (500)")
    sl.add_argument("--seed", type=_int_at_least(0), default=0, help="random seed (0)")
    sl.add_argument("--generators", default="ptos,peos", metavar="LIST",
                    help="moves made by these, in turn (ptos, peos; default both)")
    sl.add_argument("--with-va", action="store_true",
                    help="write t, v, a, P (true velocity and acceleration) instead of t, y, P")
    sl.add_argument("--force", action="store_true", help="overwrite an existing --out")
    sl.set_defaults(func=command, option_of=OPTIONS)


def command(args: argparse.Namespace) -> int:
    """Run ``eomotion simulate-log``."""
    from eomotion.core._io import check_writable
    from eomotion.power.synthetic import make_log, write_log

    gens = tuple(g.strip().lower() for g in args.generators.split(",") if g.strip())
    check_writable(args.out, overwrite=args.force)
    log = make_log(args.duration, seed=args.seed, generators=gens)
    write_log(log, args.out, overwrite=args.force, with_va=args.with_va)
    print(f"wrote {args.out} ({log.t.size} samples, {log.t[-1]:.1f} s)")
    return 0
