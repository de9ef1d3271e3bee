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

from eomotion._cli_args import MAX_WINDOW_S, SETTLE_MARGIN_S, build_parser


def _generator(name: str, axis: Any, power: Any, args: argparse.Namespace) -> Any:
    """A fresh generator of ``move``."""
    from eomotion.generators import build

    tables = _tables(args.tables, "--tables") if name == "peos" else None
    return build(name, axis, power=power, tables=tables, jmax=args.jmax, backend=args.backend)


def _tables(path: str | None, option: str) -> Any:
    from eomotion.tables import PEOSTables

    return PEOSTables.load(path) if path is not None else PEOSTables.default()


def _power(path: str | None) -> Any:
    from eomotion.energy import PowerModel

    return PowerModel.load(path) if path is not None else PowerModel.table1()


def _cmd_move(args: argparse.Namespace) -> int:
    import numpy as np

    from eomotion import _checks
    from eomotion._io import dumps_json
    from eomotion.axis import Axis
    from eomotion.metrics import move_metrics
    from eomotion.sim import Loop, Plant, simulate

    axis = Axis(amax=args.amax, vmax=args.vmax, ymax=args.ymax)
    power = _power(args.power_model)
    plant = Plant(mass_ratio=args.mass_ratio, viscous=args.viscous, coulomb=args.coulomb,
                  quantisation=args.quantisation, noise=args.noise)
    loop = Loop(bandwidth_hz=args.bandwidth)
    y0 = _checks.within("--from", args.y0, -axis.ymax, axis.ymax, "m")
    y1 = _checks.within("--to", args.y1, -axis.ymax, axis.ymax, "m")
    v0 = _checks.within("--v0", args.v0, -axis.vmax, axis.vmax, "m/s")
    if args.plot is not None:
        from eomotion.plots import check_figure_path

        check_figure_path(args.plot, overwrite=args.force, option="--plot")
    gen = _generator(args.generator, axis, power, args)
    # a deadline shorter than one period of the generator is no deadline it can act on
    t_min = max(gen.dt, loop.dt)
    deadline = None if args.time is None else _checks.within(
        f"--time (at least one {gen.dt * 1e3:g} ms period of {args.generator})", args.time,
        t_min, MAX_WINDOW_S, "s")
    t_opt = axis.min_time(y0, v0, y1)
    if args.window is not None:
        window = _checks.within("--window", args.window, 1e-3, MAX_WINDOW_S, "s")
        if deadline is not None and window < deadline:
            raise ValueError(f"--window must be >= --time ({deadline:g} s) so that the error "
                             f"at the deadline is measured, got {window:g}")
    else:
        window = max(deadline or 0.0, t_opt) + SETTLE_MARGIN_S
        if window > MAX_WINDOW_S:
            raise ValueError(
                f"the time-optimal move from {y0:g} to {y1:g} m takes {t_opt:.4g} s with "
                f"--amax {axis.amax:g} m/s² and --vmax {axis.vmax:g} m/s, longer than the "
                f"{MAX_WINDOW_S:g} s a move may simulate: raise --amax or --vmax, or give "
                f"--window (<= {MAX_WINDOW_S:g} s) to simulate only its start")
    with np.errstate(all="ignore"):  # a diverging loop is reported below, in one line
        trace = simulate(gen, y1, duration=window, y0=y0, v0=v0, deadline=deadline, loop=loop,
                         plant=plant, power=power, rng=args.seed)
    if not (np.all(np.isfinite(trace.y)) and np.all(np.isfinite(trace.energy))
            and np.all(np.abs(trace.y) < 1e6)):
        raise ValueError(
            f"the closed loop diverged: --mass-ratio {args.mass_ratio:g} with --bandwidth "
            f"{args.bandwidth:g} Hz is unstable at the {1 / loop.dt:g} Hz loop rate (a light "
            f"plant needs a lower --bandwidth)")
    metrics = move_metrics(trace, axis, y1, deadline)
    if args.plot is not None:
        from eomotion.plots import plot_move

        plot_move(trace, args.plot, overwrite=args.force,
                  title=f"{args.generator.upper()}: {y0:g} → {y1:g} m")
    # a lower bound of the loss of any admissible motion that arrives by the deadline (within
    # 1 mm from then on; without a deadline: by when this generator arrived) and rests at the
    # target at the window's end; the gap only for a generator that met that itself
    # (the nominal plant only: the bound's loss is that of the reference's own motion, while a
    # heavier or lighter plant, friction or noise change what the meter sees)
    horizon = deadline if deadline is not None else metrics.arrival_s
    bound = None if horizon is None or not plant.nominal else _bound(
        axis, power, y0, v0, y1, horizon, metrics.window_s, loop.dt)
    from eomotion.bounds import REST_TOL_V

    met = metrics.arrival_s is not None and horizon is not None \
        and metrics.arrival_s <= horizon + 1e-9 and abs(float(trace.v[-1])) <= REST_TOL_V \
        and abs(float(trace.y[-1]) - y1) <= 1e-3
    out = {"generator": args.generator, "from_m": y0, "to_m": y1, "v0": v0,
           "deadline_s": deadline, **metrics.to_dict(),
           "bound_kJ": bound,
           "gap": None if bound is None or bound <= 0 or not met
           else metrics.loss_kJ / bound - 1,
           "limits": {"amax": axis.amax, "vmax": axis.vmax, "ymax": axis.ymax}}
    text = dumps_json(out, indent=None)  # refuses NaN/Infinity, naming the key
    if args.json:
        print(text)
    else:
        _print_move(out)
    return 0


def _bound(axis: Any, power: Any, y0: float, v0: float, y1: float,
           horizon: float, window: float, dt: float) -> float | None:
    """``move_bound``, or None with a one-line note on stderr if it cannot be computed."""
    from eomotion.bounds import move_bound

    try:
        bound = move_bound(axis, power, y0, v0, y1, window, horizon, sample_dt=dt)
    except (ArithmeticError, ValueError, RuntimeError) as exc:  # an overflow, a QP failure
        print(f"eomotion: note: no energy bound for this move ({type(exc).__name__}: {exc})",
              file=sys.stderr)
        return None
    if bound is not None and not math.isfinite(bound):
        print(f"eomotion: note: no energy bound for this move (it came out as {bound!r})",
              file=sys.stderr)
        return None
    return bound


def _print_move(out: dict) -> None:
    arr = out["arrival_s"]
    rows = [
        ("generator", out["generator"].upper()),
        ("move", f"{out['from_m']:g} → {out['to_m']:g} m, v0 = {out['v0']:g} m/s"),
        ("deadline", "as fast as possible" if out["deadline_s"] is None
         else f"{out['deadline_s']:.3f} s"),
        ("arrival (±1 mm)", "not within the window" if arr is None else f"{arr:.3f} s"),
        ("error at deadline", f"{out['error_at_deadline_m'] * 1e3:.2f} mm"),
        ("energy", f"{out['energy_kJ']:.4f} kJ over {out['window_s']:.3f} s"),
        ("loss (no standby)", f"{out['loss_kJ']:.4f} kJ"),
        ("least possible", "—" if out["bound_kJ"] is None else
         f"{out['bound_kJ']:.4f} kJ" + ("" if out["gap"] is None else
                                        f" (loss is {out['gap'] * 100:+.1f} % above)")),
        ("peaks", f"{out['peak_velocity']:.3f} m/s, {out['peak_acceleration']:.2f} m/s²"),
        ("limits", "respected" if out["limits_ok"] else "EXCEEDED"),
    ]
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")


def _cmd_tune(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from eomotion import tuning
    from eomotion._io import check_writable

    settings = tuning.TuneSettings(generations=args.generations, population=args.population)
    check_writable(args.out, overwrite=args.force)
    if args.plot is not None:
        _check_folder(args.plot)
        for name in ("peos_amax.png", "peos_vmax.png", "peos_pareto.png"):
            check_writable(Path(args.plot) / name, overwrite=args.force)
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
    print(f"wrote {args.out} ({len(tables.pareto)} Pareto points)")
    if args.plot is not None:
        from eomotion.plots import plot_tables

        for path in plot_tables(tables, args.plot, overwrite=args.force):
            print(f"wrote {path}")
    return 0


def _check_folder(path: str) -> None:
    p = Path(path)
    if not p.is_dir():
        raise ValueError(f"--plot folder {path!r} does not exist")


def _cmd_tables_show(args: argparse.Namespace) -> int:
    tables = _tables(args.file, "file")
    if args.plot is not None:
        _check_folder(args.plot)
    print(format_tables(tables, args.file or "shipped tables"))
    if args.plot is not None:
        from eomotion.plots import plot_tables

        for path in plot_tables(tables, args.plot, overwrite=args.force):
            print(f"wrote {path}")
    return 0


def format_tables(tables: Any, name: str) -> str:
    """The two maps as text, rows = interception time, columns = distance."""
    meta = tables.meta
    budget = meta.get("settings") or {}
    lines = [f"PEOS tables: {name}",
             (f"  seed {meta.get('seed')}, {meta.get('pareto_points')} Pareto points, "
              f"eomotion {meta.get('eomotion')}, budget "
              f"{budget.get('generations')} x {budget.get('population')}")]
    head = "  T [s] \\ d [m] " + "".join(f"{d:>7g}" for d in tables.y_grid)
    for title, data in (("â [m/s²]", tables.amax), ("v̂ [m/s]", tables.vmax)):
        lines += ["", f"  {title}", head]
        for t, row in zip(tables.t_grid, data):
            lines.append(f"  {t:>13g} " + "".join(f"{x:7.2f}" for x in row))
    return "\n".join(lines)


def _cmd_simulate_log(args: argparse.Namespace) -> int:
    from eomotion._io import check_writable
    from eomotion.simlog import make_log, write_log

    gens = tuple(g.strip().lower() for g in args.generators.split(",") if g.strip())
    check_writable(args.out, overwrite=args.force)
    log = make_log(args.duration, seed=args.seed, generators=gens)
    write_log(log, args.out, overwrite=args.force, with_va=args.with_va)
    print(f"wrote {args.out} ({log.t.size} samples, {log.t[-1]:.1f} s)")
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    import os

    from eomotion._io import check_writable, dumps_json
    from eomotion.identify import fit, model_energy, read_log

    # every output is checked before anything is read, fitted or written: all or nothing
    if args.out is not None:
        check_writable(args.out, overwrite=args.force)
    if args.plot is not None:
        from eomotion.plots import check_figure_path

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
        out["validation"] = []
        for path, vlog in zip(args.validate, validation):
            e_model, e_meas = model_energy(model, vlog)
            curves.append((Path(path).name, vlog.t, e_model, e_meas))
            out["validation"].append({"log": path, "model_kJ": float(e_model[-1]),
                                      "measured_kJ": float(e_meas[-1]),
                                      "error": _ratio_minus_one(e_model[-1], e_meas[-1])})
        if args.plot is not None and not curves:
            e_model, e_meas = model_energy(model, log)
            curves.append((Path(args.log).name, log.t, e_model, e_meas))
    text = dumps_json(out, indent=None)  # NaN refused before anything is written
    if model is not None and args.plot is not None:
        from eomotion.plots import plot_validation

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


def _ratio_minus_one(a: float, b: float) -> float | None:
    """``a / b − 1``, or None when ``b`` is 0 (no measured energy to compare with)."""
    return None if b == 0 else float(a / b - 1)


def _cmd_bench(args: argparse.Namespace) -> int:
    from eomotion import benchmark
    from eomotion._io import dumps_json

    rows = benchmark.run(n_max_list=(35,) if args.quick else (35, 70, 140),
                         with_1khz=not args.quick)
    if args.json:
        print(dumps_json(benchmark.to_dict(rows), indent=None))
    else:
        print(benchmark.format_table(rows))
    return 0


def _cmd_rally(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from eomotion._io import dumps_json
    from eomotion.axis import Axis
    from eomotion.badminton.play import (
        GENERATOR_NAMES,
        check_output_folder,
        format_table,
        new_output_folder,
        play,
        write_results,
    )
    from eomotion.badminton.rally import RallySettings
    from eomotion.generators import PEOS

    settings = RallySettings(hits=args.hits, seed=args.seed, homing_time=args.homing,
                             vision=args.vision)
    names = list(dict.fromkeys(n.strip().upper() for n in args.generators.split(",")
                               if n.strip()))
    unknown = [n for n in names if n not in GENERATOR_NAMES]
    if not names or unknown:
        raise ValueError(f"--generators must list some of {', '.join(GENERATOR_NAMES)}, "
                         f"got {args.generators!r}")
    # everything a worker would read is checked here, before any simulation
    if "PEOS" in names:
        PEOS(Axis(), tables=_tables(args.tables, "--tables"))  # the file, and the axis
    elif args.tables is not None:
        _tables(args.tables, "--tables")
    _power(args.power_model).check_spends(
        "the default power model" if args.power_model is None
        else f"--power-model {args.power_model!r}")
    if "EOMPC" in names and args.power_model is not None:
        from eomotion.generators import EOMPC

        EOMPC(Axis(), power=_power(args.power_model))  # a model EOMPC refuses fails now
    out = Path(args.out) if args.out is not None else new_output_folder()
    check_output_folder(out, force=args.force)
    bar = tqdm(total=settings.hits * (1 + len(names)), desc="rally", unit="hit",
               file=sys.stderr, disable=None)

    def progress(done: int, total: int) -> None:
        bar.n = done
        bar.refresh()

    try:
        result = play(settings, names, tables_path=args.tables, power_path=args.power_model,
                      workers=args.workers, jmax=args.jmax, with_bound=not args.no_bound,
                      progress=progress)
    except KeyboardInterrupt:
        bar.close()
        print("eomotion: interrupted; nothing was written", file=sys.stderr)
        return 130
    finally:
        bar.close()
    s = result.summary
    brief = dumps_json({"hits": s["hits"], "seed": s["seed"], "generators": {
        name: {k: g.get(k) for k in ("energy_kJ", "loss_kJ", "missed_hits", "mean_abs_error_m",
                                     "max_abs_error_m", "fallback_steps", "gap_to_bound",
                                     "loss_gap_to_bound", "limit_violations")
               if k in g}
        for name, g in s["generators"].items()}}, indent=None)
    folder = write_results(result, out, force=args.force)
    if args.json:
        print(brief)
    else:
        print(format_table(result.summary, result.run_time_s))
        print(f"\nresults and report: {folder / 'report.html'}")
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    from eomotion.study.cli import command

    return command(args)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``eomotion`` command.

    Returns the exit status: 0 done, 2 bad input or a failure explained in one line on
    stderr, 130 interrupted (Ctrl-C). The library is imported inside the guard, so an
    interrupt while it loads is one line too.
    """
    try:
        return _main(argv)
    except KeyboardInterrupt:
        return _interrupted()


_OPTIONS = {
    "_cmd_rally": {"hits": "--hits", "seed": "--seed", "homing_time": "--homing",
                   "workers": "--workers"},
    "_cmd_simulate_log": {"duration": "--duration", "seed": "--seed"},
    "_cmd_study": {"workers": "--workers", "scheduler": "--scheduler"},
}
"""Library argument names the sub-commands pass an option to, by the option's name."""


def _as_option(message: str, command: str) -> str:
    """``message`` with a leading library argument name replaced by the option the user gave."""
    for name, option in _OPTIONS.get(command, {}).items():
        if message.startswith(f"{name} must"):
            return option + message[len(name):]
    return message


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
                               "study": _cmd_study})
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
