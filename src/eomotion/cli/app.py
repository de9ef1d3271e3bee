"""The ``eomotion`` command line: thin sub-commands over the library, one module per command
(:mod:`.move`, :mod:`.tables`, :mod:`.log`, :mod:`.identify`, :mod:`.bench`, :mod:`.rally`,
:mod:`.study`, :mod:`.export`), each with its parser and its run function; here the dispatch.

Bad input (an :class:`~eomotion.core.errors.InputError`, named by the command's option from
its table ``OPTIONS``) prints one line on stderr and exits with status 2; an internal error
(a bug) prints one line saying so and exits with status 1, its traceback with ``--debug`` or
``EOMOTION_DEBUG=1``. An
interrupt (Ctrl-C) prints one line and exits with status 130, at any moment after this module
is imported: the library is imported inside :func:`main`'s guard, not here (the command
modules import it inside their functions).
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Mapping
from typing import TYPE_CHECKING

from eomotion.cli import bench, export, identify, log, machine, move, rally, study, tables
from eomotion.cli._args import DESCRIPTION, EPILOG, PERMITS, _Parser

if TYPE_CHECKING:
    from eomotion.core.errors import InputError, InputTypeError

COMMANDS = (move, machine, tables, log, identify, bench, rally, study, export)
"""The command modules, in the order ``eomotion --help`` lists their commands."""


def build_parser() -> argparse.ArgumentParser:
    """The ``eomotion`` parser: each command module adds its sub-command(s)."""
    from eomotion.core._version import __version__

    p = _Parser(prog="eomotion", description=DESCRIPTION, epilog=EPILOG)
    p.add_argument("--version", action="version", version=f"eomotion {__version__}")
    p.add_argument("--debug", action="store_true",
                   help="print the traceback of an internal error (as EOMOTION_DEBUG=1)")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser,
                           metavar="COMMAND", title="commands")
    for command in COMMANDS:
        command.add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``eomotion`` command.

    Returns the exit status: 0 done, 1 an internal error (a bug, said in one line), 2 bad
    input or a failure explained in one line on stderr, 130 interrupted (Ctrl-C), 141 the
    output's reader went away (``| head``). The library is imported inside the guard, so an
    interrupt while it loads is one line too.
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
    from eomotion.core.errors import INPUT_ERRORS

    try:
        return int(args.func(args))
    except INPUT_ERRORS as exc:  # bad input: the message names it, by the command's option
        return _fail(said(exc, getattr(args, "option_of", {})))
    except BrokenPipeError:  # the reader went away: quietly (see main)
        raise
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        return _fail(f"{where}{exc.strerror or exc}")
    except MemoryError:
        return _fail("out of memory")
    except RuntimeError as exc:  # a solver or a worker process failed: say so, in one line
        return _fail(f"{type(exc).__name__}: {exc}")
    except Exception as exc:  # anything else is a bug of eomotion, not of the input
        return _internal(exc, debug=args.debug)


def said(error: InputError | InputTypeError, option_of: Mapping[str, str]) -> str:
    """The message of ``error`` with each library argument called by its option in
    ``option_of`` (a command's table; the argument's own name where it has none), and the
    permitting argument (``overwrite``, ``force``) as ``use --force``."""
    table = {**PERMITS, **option_of}

    def name(argument: str) -> str:
        return table.get(argument, argument)

    return error.message(name, allow=lambda option: f"use {option}")


def _debugging() -> bool:
    return os.environ.get("EOMOTION_DEBUG", "") not in ("", "0")


def _internal(exc: Exception, *, debug: bool) -> int:
    """An error no input check foresaw: a bug. One line saying so and how to see the
    traceback; the traceback itself with ``--debug`` or ``EOMOTION_DEBUG=1``. Exit status 1."""
    if debug or _debugging():
        traceback.print_exception(exc, file=sys.stderr)
    what = " ".join(f"{type(exc).__name__}: {exc}".split())
    how = "" if debug or _debugging() else (
        "; run it again with EOMOTION_DEBUG=1 (or eomotion --debug COMMAND …) for the traceback")
    print(f"eomotion: internal error of eomotion ({what}), please report it{how}",
          file=sys.stderr)
    return 1


def _fail(message: str) -> int:
    print(f"eomotion: error: {' '.join(message.split())}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
