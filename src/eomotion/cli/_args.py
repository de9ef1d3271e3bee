"""The ``eomotion`` command line's arguments: the parser class, the option types and the
commands' summaries, shared by the command modules (each adds its own parser).

Imports nothing heavy at module level (see :mod:`eomotion.cli.app`).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import Any

PERMITS = {"overwrite": "--force", "force": "--force"}
"""The library's arguments that permit replacing what exists, as every command's option."""
COMPILED_PREFIX = "compiled:"
"""``--generator compiled:DIR``: the built C of the export in DIR."""


def generator_choices() -> tuple[str, ...]:
    """``move --generator`` names: the registry's built from their name alone, sorted
    (:func:`eomotion.generators.registry.plain_names`; imported when asked: this module
    imports nothing heavy)."""
    from eomotion.generators.registry import plain_names

    return tuple(sorted(plain_names()))


def export_choices() -> tuple[str, ...]:
    """``export --generator`` names: the registry's that export to C."""
    from eomotion.generators.registry import which

    return which(lambda g: g.exports)


def __getattr__(name: str) -> Any:
    if name == "GENERATOR_CHOICES":  # the registry's, of the moment
        return generator_choices()
    if name == "EXPORT_CHOICES":
        return export_choices()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

DESCRIPTION = (
    "Time- and energy-optimal point-to-point motion of servo axes. Simulate a move with "
    "PTOS, PEOS, TOMPC, EOMPC or Ruckig on a rigid, jerk-limited or two-mass axis and see its "
    "arrival, energy and limits; tune PEOS; identify a power model from a log; play the "
    "paper's badminton rally; run Monte-Carlo studies; export a generator as C for a "
    "real-time controller.")
"""What ``eomotion --help`` says the tool is."""
EPILOG = "Run 'eomotion COMMAND --help' for a command's options (docs: README.md, docs/)."
SUMMARIES = {
    "move": "simulate one point-to-point move in closed loop",
    "machine": "move a machine's axes on one DC bus",
    "machine move": "move every axis to one deadline, meter the bus",
    "machine cycle": "compare planners of a cycle under its cycle time",
    "machine size": "size the DC-link capacitor and brake resistor",
    "tune-peos": "tune PEOS lookup tables with NSGA-II",
    "tables": "inspect PEOS lookup tables",
    "tables show": "print (and draw) a PEOS table file",
    "simulate-log": "write a synthetic power log (CSV) of moves",
    "identify": "fit a power model to a power log (CSV)",
    "bench": "time EOMPC and TOMPC steps (DAQP; qpOASES with CasADi)",
    "rally": "play the paper's badminton rally (Table 3, report)",
    "study": "run a Monte-Carlo robustness study of the rally",
    "export": "write a generator as C99 + CMake (and build it)",
}
"""Every sub-command's one-line summary: its line in ``eomotion --help`` and the first line
of its own ``--help``."""


def _command(sub: Any, name: str, **kwargs: Any) -> argparse.ArgumentParser:
    """A sub-command's parser, with its summary as help and (unless given) description."""
    summary = SUMMARIES[name]
    kwargs.setdefault("description", summary[0].upper() + summary[1:] + ".")
    return sub.add_parser(name.split()[-1], help=summary, **kwargs)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")

    def print_help(self, file: Any = None) -> None:
        # argparse swallows a failed write: a reader gone away (| head) must reach main()
        (sys.stdout if file is None else file).write(self.format_help())


def _finite(text: str) -> float:
    """argparse type: a finite float."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return x


def _path(text: str) -> str:
    """argparse type: a non-empty path (an empty string is an error, never "not given")."""
    if text == "" or text.isspace():
        raise argparse.ArgumentTypeError(f"must be a file or folder path, got the empty "
                                         f"string {text!r}")
    return text


def _generator(text: str) -> str:
    """argparse type: a generator name (any case) or ``compiled:DIR`` (DIR kept as given)."""
    if text[:len(COMPILED_PREFIX)].lower() == COMPILED_PREFIX:
        if text[len(COMPILED_PREFIX):].strip() == "":
            raise argparse.ArgumentTypeError(f"compiled:DIR needs the export's folder, got "
                                             f"{text!r}")
        return COMPILED_PREFIX + text[len(COMPILED_PREFIX):]
    choices = generator_choices()
    if text.lower() in choices:
        return text.lower()
    raise argparse.ArgumentTypeError(
        f"invalid choice: {text!r} (choose from {', '.join(choices)}, or "
        f"{COMPILED_PREFIX}DIR for an export built in DIR)")


def _int_at_least(lo: int) -> Callable[[str], int]:
    """argparse type: an integer >= ``lo``."""
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}"
                                             ) from None
        if n < lo:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}")
        return n

    parse.__name__ = f"integer >= {lo}"
    return parse


def _finite_or_inf(text: str) -> float:
    """argparse type: a positive float, ``inf`` allowed."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if math.isnan(x) or x <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0 (or inf), got {text!r}")
    return x
