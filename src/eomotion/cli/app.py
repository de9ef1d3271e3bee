"""The ``eomotion`` command line: thin sub-commands over the library, one module per command
(:mod:`.move`, :mod:`.tables`, :mod:`.log`, :mod:`.identify`, :mod:`.bench`, :mod:`.rally`,
:mod:`.study`, :mod:`.export`), each with its parser and its run function; here the dispatch.

Bad input prints one line on stderr and exits with status 2; tracebacks are for bugs. An
interrupt (Ctrl-C) prints one line and exits with status 130, at any moment after this module
is imported: the library is imported inside :func:`main`'s guard, not here (the command
modules import it inside their functions).
"""

from __future__ import annotations

import argparse
import sys

from eomotion.cli import bench, export, identify, log, move, rally, study, tables
from eomotion.cli._args import DESCRIPTION, EPILOG, _Parser

COMMANDS = (move, tables, log, identify, bench, rally, study, export)
"""The command modules, in the order ``eomotion --help`` lists their commands."""


def build_parser() -> argparse.ArgumentParser:
    """The ``eomotion`` parser: each command module adds its sub-command(s)."""
    from eomotion.core._version import __version__

    p = _Parser(prog="eomotion", description=DESCRIPTION, epilog=EPILOG)
    p.add_argument("--version", action="version", version=f"eomotion {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser,
                           metavar="COMMAND", title="commands")
    for command in COMMANDS:
        command.add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``eomotion`` command.

    Returns the exit status: 0 done, 2 bad input or a failure explained in one line on
    stderr, 130 interrupted (Ctrl-C), 141 the output's reader went away (``| head``). The
    library is imported inside the guard, so an interrupt while it loads is one line too.
    """
    try:
        code = _main(argv)
        if sys.stdout is not None:  # None when the shell closed it (``>&-``)
            sys.stdout.flush()  # a reader gone away shows here, inside the guard, not at exit
        return code
    except KeyboardInterrupt:
        return _interrupted()
    except BrokenPipeError:
        return _broken_pipe()


_OPTIONS = {
    "move": {"y0": "--from", "target": "--to", "v0": "--v0", "deadline": "--time",
                  "window": "--window", "mass_ratio": "--mass-ratio",
                  "bandwidth_hz": "--bandwidth", "viscous": "--viscous", "coulomb": "--coulomb",
                  "quantisation": "--quantisation", "noise": "--noise", "amax": "--amax",
                  "vmax": "--vmax", "ymax": "--ymax", "axis": "--axis", "model": "--plant",
                  "plant": "--plant", "adapt": "--adapt", "jmax": "--jmax"},
    "rally": {"hits": "--hits", "seed": "--seed", "homing_time": "--homing", "jmax": "--jmax",
                   "workers": "--workers", "out": "--out"},
    "simulate-log": {"duration": "--duration", "seed": "--seed"},
    "study": {"workers": "--workers", "scheduler": "--scheduler"},
    "export": {"out": "--out", "daqp_src": "--daqp-src", "precision": "--precision",
                    "power": "--power-model", "tables": "--tables", "axis": "--axis",
                    "n_max": "--n-max"},
}
"""Library argument names the sub-commands pass an option to, by the option's name."""
_FLAGS = (("(pass overwrite=True)", "(use --force)"), ("(pass force=True)", "(use --force)"))
"""What the library's messages tell a caller to pass, as the command line's options."""
_PHRASES = {"move": (("with amax", "with --amax"), ("and vmax", "and --vmax"),
                          ("raise amax or vmax", "raise --amax or --vmax"),
                          ("give a window", "give --window"),
                          ("mass_ratio ", "--mass-ratio "), ("bandwidth_hz ", "--bandwidth ")),
            "export": (("daqp_src (--daqp-src)", "--daqp-src"),)}
"""Library words inside a sub-command's messages, as its options."""


def _as_option(message: str, command: str) -> str:
    """``message`` with a leading library argument name replaced by the option the user gave."""
    for lib, cli in _FLAGS + _PHRASES.get(command, ()):
        message = message.replace(lib, cli)
    for name, option in _OPTIONS.get(command, {}).items():
        if message.startswith((f"{name} must", f"{name} (", f"{name} '", f"{name}:")):
            return option + message[len(name):]
    return message


def _broken_pipe() -> int:
    """The reader of the output went away (``eomotion … | head``): stop quietly, as Unix tools
    do, with the status a shell shows for one that SIGPIPE ended, 141 = 128 + 13 (so that
    ``set -o pipefail`` still tells a cut output from a whole one). A broken pipe that is not
    the output's (a worker's) is a failure, said in one line."""
    from eomotion.core._io import discard_stdout, stdout_reader_gone

    if not stdout_reader_gone():
        try:
            return _fail("Broken pipe (a pipe to another process closed)")
        except BrokenPipeError:  # stderr's reader went away
            return 141
    discard_stdout()  # what is still buffered goes nowhere, not into an error at exit
    return 141


def _interrupted() -> int:
    try:
        print("eomotion: interrupted", file=sys.stderr)
    except KeyboardInterrupt:  # a second Ctrl-C while saying so
        pass
    return 130


def _main(argv: list[str] | None) -> int:
    try:
        parser = build_parser()
    except ImportError as exc:  # an installation problem, not an input one
        return _fail(f"cannot load eomotion: {exc}")
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already printed on one line
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        return int(args.func(args))
    except (ValueError, TypeError) as exc:  # bad input: the message names it
        return _fail(_as_option(str(exc), args.command))
    except BrokenPipeError:  # the reader went away: quietly (see main)
        raise
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        return _fail(f"{where}{exc.strerror or exc}")
    except MemoryError:
        return _fail("out of memory")
    except ArithmeticError as exc:  # an overflow the input checks did not foresee: say so
        return _fail(f"numerical failure ({type(exc).__name__}: {exc}); please report the "
                     f"command that caused it")
    except RuntimeError as exc:  # a solver or a worker process failed: say so, in one line
        return _fail(f"{type(exc).__name__}: {exc}")


def _fail(message: str) -> int:
    print(f"eomotion: error: {' '.join(message.split())}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
