"""The ``eomotion`` command line's arguments: the parser and the option types.

Imports nothing heavy at module level (see :mod:`eomotion.cli.app`); the commands themselves are
passed in by the caller.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import Any

COMPILED_PREFIX = "compiled:"
"""``--generator compiled:DIR``: the built C of the export in DIR."""


def generator_choices() -> tuple[str, ...]:
    """``move --generator`` names: the registry's built from their name alone, sorted
    (imported when asked: this module imports nothing heavy)."""
    from eomotion.generators.registry import plain_names

    return tuple(sorted(plain_names()))


def export_choices() -> tuple[str, ...]:
    """``export --generator`` names: the registry's that export to C."""
    from eomotion.generators.registry import which

    return which(lambda g: g.exports)


def __getattr__(name: str) -> Any:
    if name == "GENERATOR_CHOICES":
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


def build_parser(commands: dict[str, Callable[[argparse.Namespace], int]]
                 ) -> argparse.ArgumentParser:
    from eomotion.analysis.moves import SETTLE_MARGIN_S
    from eomotion.badminton.play import generator_names
    from eomotion.badminton.rally import RallySettings
    from eomotion.badminton.vision import REGIMES
    from eomotion.core._version import __version__
    from eomotion.core.axis import Axis
    from eomotion.generators.peos.tuning import TuneSettings
    from eomotion.loop.sim import Loop

    p = _Parser(prog="eomotion", description=DESCRIPTION, epilog=EPILOG)
    p.add_argument("--version", action="version", version=f"eomotion {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser,
                           metavar="COMMAND", title="commands")

    m = _command(sub, "move")
    m.add_argument("--generator", default="ptos", type=_generator,
                   metavar="{" + ",".join(generator_choices()) + f",{COMPILED_PREFIX}DIR}}",
                   help="reference generator (default: ptos); compiled:DIR runs the built C "
                        "of the export in DIR (eomotion export)")
    m.add_argument("--from", dest="y0", type=_finite, default=0.0, metavar="Y0",
                   help="start position [m] (default 0)")
    m.add_argument("--to", dest="y1", type=_finite, required=True, metavar="Y1",
                   help="target position [m]")
    m.add_argument("--v0", type=_finite, default=0.0, help="start velocity [m/s] (default 0)")
    m.add_argument("--time", type=_finite, default=None, metavar="T",
                   help="interception time (deadline) [s]; default: as fast as possible")
    m.add_argument("--window", type=_finite, default=None, metavar="S",
                   help=f"simulated window [s] (default: deadline or time-optimal time "
                        f"+ {SETTLE_MARGIN_S} s)")
    m.add_argument("--amax", type=_finite, default=None,
                   help=f"acceleration limit [m/s²] (default {Axis.amax:g})")
    m.add_argument("--vmax", type=_finite, default=None,
                   help=f"velocity limit [m/s] (default {Axis.vmax:g})")
    m.add_argument("--ymax", type=_finite, default=None,
                   help=f"stroke limit ±[m] (default {Axis.ymax:g})")
    m.add_argument("--axis", type=_path, default=None, metavar="FILE.json",
                   help='the model the generator plans on, e.g. {"kind": "jerk_limited", '
                        '"amax": 30, "vmax": 3, "ymax": 1.9, "jmax": 2000} or {"kind": '
                        '"two_mass", …, "frequency_hz": 8, "damping": 0.02, "load_share": '
                        '0.3} (default: the rigid axis of --amax/--vmax/--ymax)')
    m.add_argument("--plant", type=_path, default=None, metavar="FILE.json",
                   help="the model it drives (default: the --axis model; a jerk-limited "
                        "one drives its rigid axis)")
    m.add_argument("--backend", default="daqp", choices=("daqp", "qpoases"),
                   help="QP solver of tompc/eompc (qpoases needs CasADi; default daqp)")
    m.add_argument("--tables", type=_path, default=None, metavar="FILE",
                   help="PEOS lookup tables (default: the shipped ones)")
    m.add_argument("--jmax", type=_finite_or_inf, default=math.inf, metavar="J",
                   help="jerk limit [m/s³]: Ruckig's, or a jerk-limited axis for tompc and "
                        "eompc (default: none)")
    m.add_argument("--power-model", type=_path, default=None, metavar="FILE",
                   help="power model JSON (default: the paper's Table 1, in kW)")
    m.add_argument("--adapt", action="store_true",
                   help="eompc: estimate the power model online from the drive's simulated "
                        "meter, starting from --power-model")
    g = m.add_argument_group("plant (unmodelled effects; default: ideal)")
    g.add_argument("--mass-ratio", type=_finite, default=1.0, help="true / nominal mass")
    g.add_argument("--viscous", type=_finite, default=0.0, help="viscous friction [1/s]")
    g.add_argument("--coulomb", type=_finite, default=0.0, help="Coulomb friction [m/s²]")
    g.add_argument("--quantisation", type=_finite, default=0.0, help="encoder resolution [m]")
    g.add_argument("--noise", type=_finite, default=0.0, help="encoder noise std [m]")
    g.add_argument("--seed", type=_int_at_least(0), default=None,
                   help="seed of the encoder noise (an integer >= 0)")
    g.add_argument("--bandwidth", type=_finite, default=Loop.bandwidth_hz,
                   help=f"tracking bandwidth [Hz] (default {Loop.bandwidth_hz:g})")
    m.add_argument("--json", action="store_true", help="print one JSON object")
    m.add_argument("--plot", type=_path, default=None, metavar="FILE.png",
                   help="draw position, velocity, acceleration and power")
    m.add_argument("--force", action="store_true", help="overwrite an existing --plot file")
    m.set_defaults(func=commands["move"])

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
    t.set_defaults(func=commands["tune"])

    tb = _command(sub, "tables")
    tsub = tb.add_subparsers(dest="tables_command", required=True, parser_class=_Parser)
    show = _command(tsub, "tables show")
    show.add_argument("file", nargs="?", type=_path, default=None,
                      help="table file (default: the shipped tables)")
    show.add_argument("--plot", type=_path, default=None, metavar="DIR",
                      help="draw the maps and the Pareto front into DIR (created if need be)")
    show.add_argument("--force", action="store_true", help="overwrite existing figures")
    show.set_defaults(func=commands["tables_show"])

    sl = _command(sub, "simulate-log")
    sl.add_argument("--out", type=_path, required=True, metavar="LOG.csv", help="log to write")
    sl.add_argument("--duration", type=_finite, default=500.0, help="seconds of log (500)")
    sl.add_argument("--seed", type=_int_at_least(0), default=0, help="random seed (0)")
    sl.add_argument("--generators", default="ptos,peos", metavar="LIST",
                    help="moves made by these, in turn (ptos, peos; default both)")
    sl.add_argument("--with-va", action="store_true",
                    help="write t, v, a, P (true velocity and acceleration) instead of t, y, P")
    sl.add_argument("--force", action="store_true", help="overwrite an existing --out")
    sl.set_defaults(func=commands["simulate_log"])

    idf = _command(sub, "identify")
    idf.add_argument("log", type=_path, help="CSV with t, y, P or t, v, a, P")
    idf.add_argument("--json", action="store_true", help="print one JSON object")
    idf.add_argument("--out", type=_path, default=None, metavar="MODEL.json",
                     help="write the PowerModel (for --power-model)")
    idf.add_argument("--validate", type=_path, nargs="+", default=(), metavar="LOG",
                     help="logs to compare model-based with measured energy on")
    idf.add_argument("--plot", type=_path, default=None, metavar="FILE.png",
                     help="draw model-based against measured cumulative energy")
    idf.add_argument("--force", action="store_true", help="overwrite --out / --plot")
    idf.set_defaults(func=commands["identify"])

    b = _command(sub, "bench", description="Time EOMPC's and TOMPC's steps with DAQP, and with "
                 "qpOASES when CasADi is installed (pip install 'eomotion[qpoases]').")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.add_argument("--quick", action="store_true", help="Nmax 35 only, no 1 kHz row")
    b.set_defaults(func=commands["bench"])

    r = _command(sub, "rally")
    r.add_argument("--seed", type=_int_at_least(0), default=0,
                   help="seed of shots and measurements (0)")
    r.add_argument("--hits", type=_int_at_least(1), default=84,
                   help="shuttles to intercept (84)")
    rally_names = generator_names()
    r.add_argument("--generators", default=",".join(rally_names), metavar="LIST",
                   help=f"comma-separated, of {', '.join(rally_names)} and "
                        f"compiled:DIR (an export built in DIR) (default: the named ones)")
    r.add_argument("--tables", type=_path, default=None, metavar="FILE",
                   help="PEOS lookup tables")
    r.add_argument("--power-model", type=_path, default=None, metavar="FILE",
                   help="power model JSON for EOMPC and the energies (default: Table 1)")
    r.add_argument("--jmax", type=_finite_or_inf, default=math.inf, metavar="J",
                   help="jerk limit of the Ruckig generators [m/s³] (default: none)")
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
    r.add_argument("--vision", default="default", choices=tuple(REGIMES),
                   help="vision regime: default (benign), paper (estimates from the "
                        "opponent's hit on, as the paper describes), poor (docs/rally.md)")
    r.set_defaults(func=commands["rally"])
    if "study" in commands:
        _study_parser(sub, commands["study"])
    if "export" in commands:
        _export_parser(sub, commands["export"])
    return p


def _export_parser(sub: Any, command: Callable[[argparse.Namespace], int]) -> None:
    e = _command(sub, "export")
    e.add_argument("--generator", required=True, type=str.lower, choices=export_choices(),
                   help="the generator to export")
    e.add_argument("--out", type=_path, required=True, metavar="DIR",
                   help="folder to write (refused if it exists, unless --force)")
    e.add_argument("--axis", type=_path, default=None, metavar="FILE.json",
                   help='the rigid axis, e.g. {"kind": "rigid", "amax": 30, "vmax": 3, '
                        '"ymax": 1.9} (default: the default axis)')
    e.add_argument("--power-model", type=_path, default=None, metavar="FILE",
                   help="eompc: power model JSON of its objective (default: Table 1)")
    e.add_argument("--tables", type=_path, default=None, metavar="FILE",
                   help="peos: lookup tables (default: the shipped ones)")
    e.add_argument("--precision", default="double", choices=("double", "single"),
                   help="double (default: the Python generator's arithmetic) or single "
                        "(float, no heap at all)")
    e.add_argument("--n-max", type=int, default=None, metavar="N",
                   help="tompc, eompc: at most N blocks per horizon, in [2, 200] (default 35; "
                        "30 keeps a single-precision EOMPC within 32 kB of RAM)")
    e.add_argument("--daqp-src", type=_path, default=None, metavar="DIR",
                   help="DAQP's C sources of the installed version (a folder, or "
                        "daqp-<version>.tar.gz; default: $EOMOTION_DAQP_SRC, the cache, "
                        "pip download)")
    e.add_argument("--force", action="store_true",
                   help="replace an earlier export in --out (what it did not write is kept)")
    e.add_argument("--build", action="store_true",
                   help="also build it with CMake into DIR/build")
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.set_defaults(func=command)


def _study_parser(sub: Any, command: Callable[[argparse.Namespace], int]) -> None:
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
    s.set_defaults(func=command)
