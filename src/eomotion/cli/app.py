"""The ``eomotion`` command line: thin sub-commands over the library.

Bad input prints one line on stderr and exits with status 2; tracebacks are for bugs. An
interrupt (Ctrl-C) prints one line and exits with status 130, at any moment after this module
is imported: the library is imported inside :func:`main`'s guard, not here.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from eomotion.cli._args import build_parser


def _tables(path: str | None, option: str, *, note: bool = False) -> Any:
    from eomotion.generators.peos.tables import REST_NOTE, PEOSTables

    tables = PEOSTables.load(path) if path is not None else PEOSTables.default()
    if note and tables.assumes_rest:
        print(f"eomotion: note: {option} {path}: {REST_NOTE}", file=sys.stderr)
    return tables


def _power(path: str | None) -> Any:
    from eomotion.core.power import PowerModel

    return PowerModel.load(path) if path is not None else PowerModel.table1()


def _with_compiled() -> None:
    """Register ``compiled:DIR`` (:mod:`eomotion.export.compiled`): the registry's entry point
    does it in an installed eomotion; this keeps a source tree on ``PYTHONPATH`` working."""
    import eomotion.export.compiled  # noqa: F401


def _cmd_move(args: argparse.Namespace) -> int:
    from eomotion.analysis.moves import run_move
    from eomotion.core._io import dumps_json
    from eomotion.generators.registry import GeneratorSpec, info, which
    from eomotion.loop.sim import Loop, Plant

    compiled = _compiled_spec(args)
    model = compiled.axis if compiled is not None else _move_model(args)
    plant_model = None if args.plant is None else _model_file(args.plant, "--plant")
    if args.plot is not None:
        from eomotion.viz.plots import check_figure_path

        check_figure_path(args.plot, overwrite=args.force, option="--plot")
    power = _power(args.power_model)
    entry = info(args.generator)
    tables = _tables(args.tables, "--tables", note=True) if entry.takes("tables") else None
    spec = compiled if compiled is not None else GeneratorSpec(args.generator, model) \
        .with_defaults(power=power, tables=tables, backend=args.backend)
    plant = Plant(mass_ratio=args.mass_ratio, viscous=args.viscous, coulomb=args.coulomb,
                  quantisation=args.quantisation, noise=args.noise, model=plant_model)
    source = None
    if args.adapt:
        if not entry.adapts:
            raise ValueError(f"--adapt needs --generator {' or '.join(which(lambda g: g.adapts))}"
                             f" (the generator with a power model to adapt), got --generator "
                             f"{args.generator}")
        from eomotion.badminton.play import adaptive_source

        source = adaptive_source(power, None, args.seed)
    report, trace = run_move(spec, args.y1, y0=args.y0, v0=args.v0, deadline=args.time,
                             window=args.window, plant=plant,
                             loop=Loop(bandwidth_hz=args.bandwidth), power=power,
                             rng=args.seed, adapt=source)
    for note in report.notes:
        print(f"eomotion: note: {note}", file=sys.stderr)
    for warning in report.warnings:
        print(f"eomotion: warning: {warning}", file=sys.stderr)
    if args.plot is not None:
        from eomotion.viz.plots import plot_move

        plot_move(trace, args.plot, overwrite=args.force, generator=spec.label,
                  title=f"{spec.label}: {args.y0:g} → {args.y1:g} m")
    out = report.to_dict()
    text = dumps_json(out, indent=None)  # refuses NaN/Infinity, naming the key
    if args.json:
        print(text)
    else:
        _print_move(out)
    return 0


def _compiled_spec(args: argparse.Namespace) -> Any:
    """The spec of ``--generator compiled:DIR`` (None for the others); the options that shape
    a generator are fixed in the export and refused beside it."""
    from eomotion.generators.registry import GeneratorSpec, has_argument

    _with_compiled()
    if not has_argument(args.generator):
        return None
    given = [o for o, v in (("--axis", args.axis), ("--amax", args.amax), ("--vmax", args.vmax),
                            ("--ymax", args.ymax), ("--tables", args.tables))
             if v is not None] + (["--jmax"] if not math.isinf(args.jmax) else []) + (
        ["--backend"] if args.backend != "daqp" else []) + (["--adapt"] if args.adapt else [])
    if given:
        raise ValueError(f"{', '.join(given)}: the compiled generator has its axis and "
                         f"settings fixed in its export (export again to change them)")
    return GeneratorSpec(args.generator)


def _model_file(path: str, option: str) -> Any:
    from eomotion.core.models import AxisModel

    try:
        return AxisModel.load(path)
    except ValueError as exc:
        raise ValueError(f"{option}: {exc}") from None


def _move_model(args: argparse.Namespace) -> Any:
    """The model ``move`` plans on: ``--axis``, or the rigid axis of ``--amax/--vmax/--ymax``
    (jerk-limited with ``--jmax`` for TOMPC and EOMPC)."""
    from eomotion.core.axis import Axis
    from eomotion.core.models import AxisModel
    from eomotion.generators.registry import info, which

    entry = info(args.generator)
    given = [o for o, v in (("--amax", args.amax), ("--vmax", args.vmax), ("--ymax", args.ymax))
             if v is not None]
    if args.axis is not None:
        if given:
            raise ValueError(f"{', '.join(given)}: give the limits in the --axis file, "
                             f"not beside it")
        model = _model_file(args.axis, "--axis")
    else:
        model = AxisModel.rigid(Axis.amax if args.amax is None else args.amax,
                                Axis.vmax if args.vmax is None else args.vmax,
                                Axis.ymax if args.ymax is None else args.ymax)
    if not math.isinf(args.jmax):  # the jerk limit is the model's
        if not entry.plans_on("jerk_limited"):
            takers = ", ".join(which(lambda g: g.plans_on("jerk_limited")))
            raise ValueError(f"--jmax: {entry.label} plans on {' or '.join(entry.kinds)} "
                             f"models, without a jerk limit ({takers} take one)")
        if not model.is_rigid:
            raise ValueError(f"--jmax: the --axis file is a {model.kind} model; a "
                             f"jerk-limited axis is its own kind of file")
        model = AxisModel.jerk_limited(model.amax, model.vmax, model.ymax, args.jmax)
    plans_on = entry.kinds
    if model.kind not in plans_on:  # never a quiet switch to another model than the file's
        name = entry.label
        how = (f"; to drive a {model.kind} plant with {name}, give the file as --plant ("
               f"{name} then plans on the rigid axis of --amax/--vmax/--ymax, the plant's "
               f"limits)" if model.acceleration is None else
               " (TOMPC and EOMPC plan on any model)")
        raise ValueError(f"--axis: {name} plans on {' or '.join(plans_on)} models only, got a "
                         f"{model.kind} model{how}")
    return model


def _print_move(out: dict) -> None:
    arr, deadline = out["arrival_s"], out["deadline_s"]
    earliest = out["earliest_arrival_s"]

    def kj(value: float | None, gap: float | None, none: str) -> str:
        if value is None:
            return none
        return f"{value:.4f} kJ" + ("" if gap is None else f" (loss is {gap * 100:+.2f} % above)")

    if deadline is None:
        when = "as fast as possible"
    else:
        when = f"{deadline:.3f} s" + ("" if out["deadline_met"] else
                                      " — cannot be met" if earliest is not None
                                      and deadline < earliest else " — missed")
    rows = [
        ("generator", out["generator"].upper()),
        ("move", f"{out['from_m']:g} → {out['to_m']:g} m, v0 = {out['v0']:g} m/s"),
        ("deadline", when),
        ("time-optimal", "—" if earliest is None else f"{earliest:.3f} s (at rest at the target)"),
        ("arrival (±1 mm)", "not within the window" if arr is None else f"{arr:.3f} s"),
        ("error at deadline", f"{out['error_at_deadline_m'] * 1e3:.2f} mm")
        if deadline is not None else ("final error", f"{out['final_error_m'] * 1e3:.2f} mm"),
        ("energy", f"{out['energy_kJ']:.4f} kJ over {out['window_s']:.3f} s"),
        ("loss (no standby)", f"{out['loss_kJ']:.4f} kJ"),
        ("optimum", kj(out["optimum_kJ"], out["gap_to_optimum"],
                       "— (none without a deadline: a slower move always costs less)"
                       if deadline is None else "—")),
        ("relaxed lower bound", kj(out["bound_kJ"], out["gap"], "—")),
        ("peaks", f"{out['peak_velocity']:.3f} m/s, {out['peak_acceleration']:.2f} m/s², "
                  f"{out['peak_jerk']:.4g} m/s³"),
        ("residual vibration", "—" if out["residual_vibration_m"] is None
         else f"{out['residual_vibration_m'] * 1e3:.4f} mm peak to peak"),
        ("limits", "respected" if out["limits_ok"] else "EXCEEDED"),
    ]
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    if out["bound_kJ"] is not None:
        print(f"{'':<{width}}  (the bound: within 1 mm at any speed from the "
              f"{'arrival' if deadline is None else 'deadline'} on, at rest at the end)")


def _cmd_tune(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from eomotion.core._io import check_writable
    from eomotion.generators.peos import tuning

    settings = tuning.TuneSettings(generations=args.generations, population=args.population)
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


def _cmd_tables_show(args: argparse.Namespace) -> int:
    tables = _tables(args.file, "file")
    if args.plot is not None:
        _check_plot_folder(args.plot, force=args.force)
    print(tables.format(args.file or "shipped tables"))
    if args.plot is not None:
        _plot_tables(tables, args.plot, force=args.force)
    return 0


def _cmd_simulate_log(args: argparse.Namespace) -> int:
    from eomotion.core._io import check_writable
    from eomotion.power.synthetic import make_log, write_log

    gens = tuple(g.strip().lower() for g in args.generators.split(",") if g.strip())
    check_writable(args.out, overwrite=args.force)
    log = make_log(args.duration, seed=args.seed, generators=gens)
    write_log(log, args.out, overwrite=args.force, with_va=args.with_va)
    print(f"wrote {args.out} ({log.t.size} samples, {log.t[-1]:.1f} s)")
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    import os

    from eomotion.core._io import check_writable, dumps_json
    from eomotion.power.identify import fit, read_log, validate

    # every output is checked before anything is read, fitted or written: all or nothing
    if args.out is not None:
        check_writable(args.out, overwrite=args.force)
    if args.plot is not None:
        from eomotion.viz.plots import check_figure_path

        check_figure_path(args.plot, overwrite=args.force, option="--plot")
    if (args.out is not None and args.plot is not None
            and os.path.realpath(args.out) == os.path.realpath(args.plot)):
        raise ValueError(f"--out and --plot name the same file {args.out!r}")
    log = read_log(args.log)
    validation = [read_log(p) for p in args.validate]
    result = fit(log)
    out = result.to_dict()
    curves = []
    model = None
    if validation or args.plot is not None or args.out is not None:
        model = result.power_model()
        checks = validate(model, list(zip(args.validate, validation)))
        out["validation"] = [c.to_dict() for c in checks]
        if args.plot is not None and not checks:
            checks = validate(model, [(args.log, log)])
        curves = [(Path(c.name).name, c.t, c.model_kJ, c.measured_kJ) for c in checks]
    text = dumps_json(out, indent=None)  # NaN refused before anything is written
    if model is not None and args.plot is not None:
        from eomotion.viz.plots import plot_validation

        plot_validation(curves, args.plot, overwrite=args.force)
    if model is not None and args.out is not None:
        model.save(args.out, overwrite=args.force)
    if args.json:
        print(text)
    else:
        print(f"identified from {args.log}: {out['samples']} samples, r² = {out['r2']:.4f}")
        for name, c in out["coefficients"].items():
            print(f"  {name:<6} {c:>10.5f}  ± {out['stderr'][name]:.2g}  "
                  f"(t = {out['t_stat'][name]:.3g})")
        for d in out["dropped"]:
            print(f"  dropped {d['term']}: {d['reason']}")
        for v in out.get("validation", []):
            err = "" if v["error"] is None else f" ({v['error'] * 100:+.2f} %)"
            print(f"  {v['log']}: model {v['model_kJ']:.2f} kJ, measured "
                  f"{v['measured_kJ']:.2f} kJ{err}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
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


def _cmd_rally(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from eomotion.badminton.play import (
        check_output_folder,
        format_table,
        generator_names,
        new_output_folder,
        play,
        write_results,
    )
    from eomotion.badminton.rally import RallySettings
    from eomotion.core._io import dumps_json
    from eomotion.generators.registry import GeneratorSpec, has_argument, info, which

    _with_compiled()
    settings = RallySettings(hits=args.hits, seed=args.seed, homing_time=args.homing,
                             vision=args.vision)
    known = generator_names()
    names = list(dict.fromkeys(n.strip() if has_argument(n.strip()) else n.strip().upper()
                               for n in args.generators.split(",") if n.strip()))
    unknown = [n for n in names if n not in known and not has_argument(n)]
    if not names or unknown:
        raise ValueError(f"--generators must list some of {', '.join(known)} or "
                         f"compiled:DIR, got {args.generators!r}")
    adapting = [n for n in names if info(n).adapts]
    if args.adapt and not adapting:  # as move --adapt: never a flag that does nothing
        takers = " or ".join(n.upper() for n in which(lambda g: g.adapts))
        raise ValueError(f"--adapt needs {takers} in --generators (the generator with a "
                         f"power model to adapt), got --generators {args.generators}")
    for name in names:
        if has_argument(name):  # an export that is not built fails now, not in a worker
            close = getattr(GeneratorSpec(name).build(), "close", None)
            if callable(close):
                close()
    # everything a worker would read is checked here, before any simulation
    with_tables = [n for n in names if info(n).takes("tables")]
    for name in with_tables:  # the file, and the axis
        GeneratorSpec(name.lower(), tables=_tables(args.tables, "--tables", note=True)).build()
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
                GeneratorSpec(name.lower(), power=_power(args.power_model)).build()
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
                      progress=progress, drift=args.drift, adapt=args.adapt)
    except KeyboardInterrupt:
        bar.close()
        print("eomotion: interrupted; nothing was written", file=sys.stderr)
        return 130
    finally:
        bar.close()
    s = result.summary
    brief = dumps_json({"hits": s["hits"], "seed": s["seed"], **{
        k: s.get(k) for k in ("settings", "drift", "adapt", "power_model", "paper_comparable",
                              "not_comparable")}, "generators": {
        name: {k: g.get(k) for k in ("energy_kJ", "loss_kJ", "missed_hits", "mean_abs_error_m",
                                     "max_abs_error_m", "fallback_steps", "gap_to_bound",
                                     "loss_gap_to_bound", "limit_violations",
                                     "paper_energy_kJ", "paper_missed_hits", "estimate",
                                     "estimate_std", "true_model_end")
               if k in g}
        for name, g in s["generators"].items()}}, indent=None)
    folder = write_results(result, out, force=args.force)
    if args.json:
        print(brief)
    else:
        print(format_table(result.summary, result.run_time_s))
        print(f"\nresults and report: {folder / 'report.html'}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from eomotion.cli.export import command

    return command(args)


def _cmd_study(args: argparse.Namespace) -> int:
    from eomotion.cli.study import command

    return command(args)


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
    "_cmd_move": {"y0": "--from", "target": "--to", "v0": "--v0", "deadline": "--time",
                  "window": "--window", "mass_ratio": "--mass-ratio",
                  "bandwidth_hz": "--bandwidth", "viscous": "--viscous", "coulomb": "--coulomb",
                  "quantisation": "--quantisation", "noise": "--noise", "amax": "--amax",
                  "vmax": "--vmax", "ymax": "--ymax", "axis": "--axis", "model": "--plant",
                  "plant": "--plant", "adapt": "--adapt", "jmax": "--jmax"},
    "_cmd_rally": {"hits": "--hits", "seed": "--seed", "homing_time": "--homing", "jmax": "--jmax",
                   "workers": "--workers", "out": "--out"},
    "_cmd_simulate_log": {"duration": "--duration", "seed": "--seed"},
    "_cmd_study": {"workers": "--workers", "scheduler": "--scheduler"},
    "_cmd_export": {"out": "--out", "daqp_src": "--daqp-src", "precision": "--precision",
                    "power": "--power-model", "tables": "--tables", "axis": "--axis",
                    "n_max": "--n-max"},
}
"""Library argument names the sub-commands pass an option to, by the option's name."""
_FLAGS = (("(pass overwrite=True)", "(use --force)"), ("(pass force=True)", "(use --force)"))
"""What the library's messages tell a caller to pass, as the command line's options."""
_PHRASES = {"_cmd_move": (("with amax", "with --amax"), ("and vmax", "and --vmax"),
                          ("raise amax or vmax", "raise --amax or --vmax"),
                          ("give a window", "give --window"),
                          ("mass_ratio ", "--mass-ratio "), ("bandwidth_hz ", "--bandwidth ")),
            "_cmd_export": (("daqp_src (--daqp-src)", "--daqp-src"),)}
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
        parser = build_parser({"move": _cmd_move, "tune": _cmd_tune,
                               "tables_show": _cmd_tables_show,
                               "simulate_log": _cmd_simulate_log, "identify": _cmd_identify,
                               "bench": _cmd_bench, "rally": _cmd_rally,
                               "study": _cmd_study, "export": _cmd_export})
    except ImportError as exc:  # an installation problem, not an input one
        return _fail(f"cannot load eomotion: {exc}")
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already printed on one line
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        return int(args.func(args))
    except (ValueError, TypeError) as exc:  # bad input: the message names it
        return _fail(_as_option(str(exc), getattr(args.func, "__name__", "")))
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
