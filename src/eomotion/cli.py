"""The ``eomotion`` command line: thin sub-commands over the library.

Bad input prints one line on stderr and exits with status 2; tracebacks are for bugs.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path

from eomotion import _checks
from eomotion._io import check_writable
from eomotion.axis import Axis
from eomotion.energy import PowerModel
from eomotion.generators import EOMPC, PEOS, PTOS, TOMPC, RuckigGenerator
from eomotion.tables import PEOSTables
from eomotion.metrics import move_metrics
from eomotion.sim import Loop, Plant, simulate
from eomotion.tuning import TuneSettings
from eomotion.badminton.play import GENERATOR_NAMES
from eomotion.badminton.rally import RallySettings

GENERATORS: dict[str, Callable[[Axis, PowerModel, argparse.Namespace], object]] = {
    "ptos": lambda axis, power, args: PTOS(axis),
    "peos": lambda axis, power, args: PEOS(axis, tables=_tables(args.tables)),
    "tompc": lambda axis, power, args: TOMPC(axis, backend=args.backend),
    "eompc": lambda axis, power, args: EOMPC(axis, power=power, backend=args.backend),
    "ruckig": lambda axis, power, args: RuckigGenerator(axis, jmax=args.jmax),
    "ruckig-jit": lambda axis, power, args: RuckigGenerator(axis, jmax=args.jmax,
                                                            just_in_time=True),
}


def _tables(path: str | None) -> PEOSTables:
    return PEOSTables.load(path) if path else PEOSTables.default()

SETTLE_MARGIN_S = 0.5
"""Default window past the deadline (or past the time-optimal time) [s]."""
MAX_WINDOW_S = 600.0
"""Longest single move simulated [s] (600 000 loop steps)."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def _finite(text: str) -> float:
    """argparse type: a finite float."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return x


def _finite_or_inf(text: str) -> float:
    """argparse type: a positive float, ``inf`` allowed."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if math.isnan(x) or x <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0 (or inf), got {text!r}")
    return x


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="eomotion", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    m = sub.add_parser("move", help="simulate one point-to-point motion in closed loop")
    m.add_argument("--generator", default="ptos", choices=sorted(GENERATORS),
                   help="reference generator (default: ptos)")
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
    m.add_argument("--amax", type=_finite, default=Axis.amax, help="acceleration limit [m/s²]")
    m.add_argument("--vmax", type=_finite, default=Axis.vmax, help="velocity limit [m/s]")
    m.add_argument("--ymax", type=_finite, default=Axis.ymax, help="stroke limit ±[m]")
    m.add_argument("--backend", default="daqp", choices=("daqp", "qpoases"),
                   help="QP solver of tompc/eompc (qpoases needs CasADi; default daqp)")
    m.add_argument("--tables", default=None, metavar="FILE",
                   help="PEOS lookup tables (default: the shipped ones)")
    m.add_argument("--jmax", type=_finite_or_inf, default=math.inf, metavar="J",
                   help="jerk limit of the Ruckig generators [m/s³] (default: none)")
    m.add_argument("--power-model", default=None, metavar="FILE",
                   help="power model JSON (default: the paper's Table 1, in kW)")
    g = m.add_argument_group("plant (unmodelled effects; default: ideal)")
    g.add_argument("--mass-ratio", type=_finite, default=1.0, help="true / nominal mass")
    g.add_argument("--viscous", type=_finite, default=0.0, help="viscous friction [1/s]")
    g.add_argument("--coulomb", type=_finite, default=0.0, help="Coulomb friction [m/s²]")
    g.add_argument("--quantisation", type=_finite, default=0.0, help="encoder resolution [m]")
    g.add_argument("--noise", type=_finite, default=0.0, help="encoder noise std [m]")
    g.add_argument("--seed", type=int, default=None, help="seed of the encoder noise")
    g.add_argument("--bandwidth", type=_finite, default=Loop.bandwidth_hz,
                   help=f"tracking bandwidth [Hz] (default {Loop.bandwidth_hz:g})")
    m.add_argument("--json", action="store_true", help="print one JSON object")
    m.add_argument("--plot", default=None, metavar="FILE.png",
                   help="draw position, velocity, acceleration and power")
    m.add_argument("--force", action="store_true", help="overwrite an existing --plot file")
    m.set_defaults(func=_cmd_move)

    t = sub.add_parser("tune-peos", help="NSGA-II tuning of PTOS limits → PEOS lookup tables")
    t.add_argument("--generations", type=int, default=TuneSettings.generations,
                   help=f"NSGA-II generations (default {TuneSettings.generations})")
    t.add_argument("--population", type=int, default=TuneSettings.population,
                   help=f"individuals per generation (default {TuneSettings.population})")
    t.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    t.add_argument("--out", required=True, metavar="FILE.json", help="tables to write")
    t.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    t.add_argument("--plot", default=None, metavar="DIR",
                   help="also draw the â and v̂ maps and the Pareto front into DIR")
    t.add_argument("--power-model", default=None, metavar="FILE",
                   help="power model JSON (default: Table 1)")
    t.set_defaults(func=_cmd_tune)

    tb = sub.add_parser("tables", help="inspect PEOS lookup tables")
    tsub = tb.add_subparsers(dest="tables_command", required=True, parser_class=_Parser)
    show = tsub.add_parser("show", help="print a table file readably")
    show.add_argument("file", nargs="?", default=None,
                      help="table file (default: the shipped tables)")
    show.add_argument("--plot", default=None, metavar="DIR",
                      help="draw the maps and the Pareto front into DIR")
    show.add_argument("--force", action="store_true", help="overwrite existing figures")
    show.set_defaults(func=_cmd_tables_show)

    sl = sub.add_parser("simulate-log", help="a synthetic power log of point-to-point moves")
    sl.add_argument("--out", required=True, metavar="LOG.csv", help="log to write")
    sl.add_argument("--duration", type=_finite, default=500.0, help="seconds of log (500)")
    sl.add_argument("--seed", type=int, default=0, help="random seed (0)")
    sl.add_argument("--generators", default="ptos,peos", metavar="LIST",
                    help="moves made by these, in turn (ptos, peos; default both)")
    sl.add_argument("--with-va", action="store_true",
                    help="write t, v, a, P (true velocity and acceleration) instead of t, y, P")
    sl.add_argument("--force", action="store_true", help="overwrite an existing --out")
    sl.set_defaults(func=_cmd_simulate_log)

    idf = sub.add_parser("identify", help="fit a power model to a log (least squares, term "
                                          "selection)")
    idf.add_argument("log", help="CSV with t, y, P or t, v, a, P")
    idf.add_argument("--json", action="store_true", help="print one JSON object")
    idf.add_argument("--out", default=None, metavar="MODEL.json",
                     help="write the PowerModel (for --power-model)")
    idf.add_argument("--validate", nargs="+", default=(), metavar="LOG",
                     help="logs to compare model-based with measured energy on")
    idf.add_argument("--plot", default=None, metavar="FILE.png",
                     help="draw model-based against measured cumulative energy")
    idf.add_argument("--force", action="store_true", help="overwrite --out / --plot")
    idf.set_defaults(func=_cmd_identify)

    b = sub.add_parser("bench", help="per-step latency of EOMPC and TOMPC, DAQP vs qpOASES")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.add_argument("--quick", action="store_true", help="Nmax 35 only, no 1 kHz row")
    b.set_defaults(func=_cmd_bench)

    r = sub.add_parser("rally", help="the badminton rally of the paper: Table 3, figures, report")
    r.add_argument("--seed", type=int, default=0, help="seed of shots and measurements (0)")
    r.add_argument("--hits", type=int, default=84, help="shuttles to intercept (84)")
    r.add_argument("--generators", default=",".join(GENERATOR_NAMES), metavar="LIST",
                   help=f"comma-separated, of {', '.join(GENERATOR_NAMES)} "
                        f"(default: all)")
    r.add_argument("--tables", default=None, metavar="FILE", help="PEOS lookup tables")
    r.add_argument("--power-model", default=None, metavar="FILE",
                   help="power model JSON for EOMPC and the energies (default: Table 1)")
    r.add_argument("--jmax", type=_finite_or_inf, default=math.inf, metavar="J",
                   help="jerk limit of the Ruckig generators [m/s³] (default: none)")
    r.add_argument("--no-bound", action="store_true", help="leave out the BOUND row")
    r.add_argument("--homing", type=_finite, default=RallySettings.homing_time, metavar="S",
                   help=f"homing time after a hit [s] (default {RallySettings.homing_time:g})")
    r.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default: a new eomotion-out/rally-<time>)")
    r.add_argument("--force", action="store_true", help="write into a non-empty --out")
    r.add_argument("--json", action="store_true", help="print the JSON summary")
    r.add_argument("--workers", type=int, default=None,
                   help="parallel processes (default: one per core)")
    r.set_defaults(func=_cmd_rally)
    return p


def _cmd_move(args: argparse.Namespace) -> int:
    axis = Axis(amax=args.amax, vmax=args.vmax, ymax=args.ymax)
    power = PowerModel.load(args.power_model) if args.power_model else PowerModel.table1()
    plant = Plant(mass_ratio=args.mass_ratio, viscous=args.viscous, coulomb=args.coulomb,
                  quantisation=args.quantisation, noise=args.noise)
    loop = Loop(bandwidth_hz=args.bandwidth)
    y0 = _checks.within("--from", args.y0, -axis.ymax, axis.ymax, "m")
    y1 = _checks.within("--to", args.y1, -axis.ymax, axis.ymax, "m")
    v0 = _checks.within("--v0", args.v0, -axis.vmax, axis.vmax, "m/s")
    deadline = None if args.time is None else _checks.within("--time", args.time, 0.0,
                                                               MAX_WINDOW_S, "s")
    if args.window is not None:
        window = _checks.within("--window", args.window, 1e-3, MAX_WINDOW_S, "s")
        if deadline is not None and window < deadline:
            raise ValueError(f"--window must be >= --time ({deadline:g} s) so that the error "
                             f"at the deadline is measured, got {window:g}")
    else:
        window = max(deadline or 0.0, axis.min_time(y0, v0, y1)) + SETTLE_MARGIN_S
    if args.plot:
        check_writable(args.plot, overwrite=args.force)
    gen = GENERATORS[args.generator](axis, power, args)
    trace = simulate(gen, y1, duration=window, y0=y0, v0=v0, deadline=deadline, loop=loop,
                     plant=plant, power=power, rng=args.seed)
    metrics = move_metrics(trace, axis, y1, deadline)
    if args.plot:
        from eomotion.plots import plot_move

        plot_move(trace, args.plot, overwrite=args.force,
                  title=f"{args.generator.upper()}: {y0:g} → {y1:g} m")
    from eomotion.bounds import move_bound

    # a lower bound of any admissible motion's loss over this window: within 1 mm of the
    # target at the deadline (without one: when this generator arrived), at rest there at the end
    horizon = deadline if deadline is not None else metrics.arrival_s
    bound = None if horizon is None else move_bound(axis, power, y0, v0, y1, metrics.window_s,
                                                    horizon, sample_dt=loop.dt)
    out = {"generator": args.generator, "from_m": y0, "to_m": y1, "v0": v0,
           "deadline_s": deadline, **metrics.to_dict(),
           "bound_kJ": bound,
           "gap": None if bound is None or bound <= 0 else metrics.loss_kJ / bound - 1,
           "limits": {"amax": axis.amax, "vmax": axis.vmax, "ymax": axis.ymax}}
    if args.json:
        print(json.dumps(out))
    else:
        _print_move(out)
    return 0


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

    from eomotion.tuning import tune

    settings = TuneSettings(generations=args.generations, population=args.population)
    out = check_writable(args.out, overwrite=args.force)
    if args.plot:
        _check_folder(args.plot)
        for name in ("peos_amax.png", "peos_vmax.png", "peos_pareto.png"):
            check_writable(Path(args.plot) / name, overwrite=args.force)
    power = PowerModel.load(args.power_model) if args.power_model else PowerModel.table1()
    checkpoint = out.with_name(out.name + ".checkpoint")
    resumed = checkpoint.exists()
    bar = tqdm(total=settings.generations, desc="NSGA-II", unit="gen", file=sys.stderr,
               disable=None)
    if resumed:
        print(f"eomotion: resuming from {checkpoint}", file=sys.stderr)

    def progress(gen: int, total: int) -> None:
        bar.n = gen
        bar.refresh()

    try:
        tables = tune(settings, power=power, rng=args.seed, checkpoint=checkpoint,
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
    bar.close()
    tables.save(out, overwrite=args.force)
    checkpoint.unlink(missing_ok=True)  # only once the tables are safe
    print(f"wrote {out} ({len(tables.pareto)} Pareto points)")
    if args.plot:
        from eomotion.plots import plot_tables

        for path in plot_tables(tables, args.plot, overwrite=args.force):
            print(f"wrote {path}")
    return 0


def _check_folder(path: str) -> None:
    p = Path(path)
    if not p.is_dir():
        raise ValueError(f"--plot folder {path!r} does not exist")


def _cmd_tables_show(args: argparse.Namespace) -> int:
    tables = _tables(args.file)
    if args.plot:
        _check_folder(args.plot)
    print(format_tables(tables, args.file or "shipped tables"))
    if args.plot:
        from eomotion.plots import plot_tables

        for path in plot_tables(tables, args.plot, overwrite=args.force):
            print(f"wrote {path}")
    return 0


def format_tables(tables: PEOSTables, name: str) -> str:
    """The two maps as text, rows = interception time, columns = distance."""
    meta = tables.meta
    lines = [f"PEOS tables: {name}",
             f"  seed {meta.get('seed')}, {meta.get('pareto_points')} Pareto points, "
             f"eomotion {meta.get('eomotion')}, budget "
             f"{meta.get('settings', {}).get('generations')} x "
             f"{meta.get('settings', {}).get('population')}"]
    head = "  T [s] \\ d [m] " + "".join(f"{d:>7g}" for d in tables.y_grid)
    for title, data in (("â [m/s²]", tables.amax), ("v̂ [m/s]", tables.vmax)):
        lines += ["", f"  {title}", head]
        for t, row in zip(tables.t_grid, data):
            lines.append(f"  {t:>13g} " + "".join(f"{x:7.2f}" for x in row))
    return "\n".join(lines)


def _cmd_simulate_log(args: argparse.Namespace) -> int:
    from eomotion.simlog import make_log, write_log

    gens = tuple(g.strip().lower() for g in args.generators.split(",") if g.strip())
    check_writable(args.out, overwrite=args.force)
    log = make_log(args.duration, seed=args.seed, generators=gens)
    write_log(log, args.out, overwrite=args.force, with_va=args.with_va)
    print(f"wrote {args.out} ({log.t.size} samples, {log.t[-1]:.1f} s)")
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    from eomotion.identify import fit, model_energy, read_log

    if args.out:
        check_writable(args.out, overwrite=args.force)
    if args.plot:
        check_writable(args.plot, overwrite=args.force)
    log = read_log(args.log)
    validation = [read_log(p) for p in args.validate]
    result = fit(log)
    out = result.to_dict()
    curves = []
    if validation or args.plot or args.out:
        model = result.power_model()
        out["validation"] = []
        for path, vlog in zip(args.validate, validation):
            e_model, e_meas = model_energy(model, vlog)
            curves.append((Path(path).name, vlog.t, e_model, e_meas))
            out["validation"].append({"log": path, "model_kJ": float(e_model[-1]),
                                      "measured_kJ": float(e_meas[-1]),
                                      "error": float(e_model[-1] / e_meas[-1] - 1)})
        if args.out:
            model.save(args.out, overwrite=args.force)
        if args.plot:
            from eomotion.plots import plot_validation

            if not curves:
                e_model, e_meas = model_energy(model, log)
                curves.append((Path(args.log).name, log.t, e_model, e_meas))
            plot_validation(curves, args.plot, overwrite=args.force)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"identified from {args.log}: {out['samples']} samples, r² = {out['r2']:.4f}")
        for name, c in out["coefficients"].items():
            print(f"  {name:<6} {c:>10.5f}  ± {out['stderr'][name]:.2g}  "
                  f"(t = {out['t_stat'][name]:.3g})")
        for d in out["dropped"]:
            print(f"  dropped {d['term']}: {d['reason']}")
        for v in out.get("validation", []):
            print(f"  {v['log']}: model {v['model_kJ']:.2f} kJ, measured {v['measured_kJ']:.2f}"
                  f" kJ ({v['error'] * 100:+.2f} %)")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from eomotion import benchmark

    rows = benchmark.run(n_max_list=(35,) if args.quick else (35, 70, 140),
                         with_1khz=not args.quick)
    if args.json:
        print(json.dumps(benchmark.to_dict(rows)))
    else:
        print(benchmark.format_table(rows))
    return 0


def _cmd_rally(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from eomotion.badminton.play import (check_output_folder, format_table, new_output_folder,
                                         play, write_results)

    settings = RallySettings(hits=args.hits, seed=args.seed, homing_time=args.homing)
    names = list(dict.fromkeys(n.strip().upper() for n in args.generators.split(",")
                               if n.strip()))
    unknown = [n for n in names if n not in GENERATOR_NAMES]
    if not names or unknown:
        raise ValueError(f"--generators must list some of {', '.join(GENERATOR_NAMES)}, "
                         f"got {args.generators!r}")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers!r}")
    if "PEOS" in names:
        PEOS(Axis(), tables=_tables(args.tables))  # fail now (file, axis), not in a worker
    elif args.tables:
        PEOSTables.load(args.tables)
    if args.power_model:
        PowerModel.load(args.power_model)
    out = Path(args.out) if args.out else new_output_folder()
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
    bar.close()
    folder = write_results(result, out, force=args.force)
    if args.json:
        s = result.summary
        print(json.dumps({"hits": s["hits"], "seed": s["seed"], "generators": {
            name: {k: g[k] for k in ("energy_kJ", "loss_kJ", "missed_hits", "mean_abs_error_m",
                                     "max_abs_error_m", "fallback_steps", "gap_to_bound",
                                     "loss_gap_to_bound")}
            for name, g in s["generators"].items()}}))
    else:
        print(format_table(result.summary, result.run_time_s))
        print(f"\nresults and report: {folder / 'report.html'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``eomotion`` command."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already printed on one line
        return int(exc.code or 0)
    try:
        return args.func(args)
    except ValueError as exc:
        return _fail(str(exc))
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        return _fail(f"{where}{exc.strerror or exc}")
    except MemoryError:
        return _fail("out of memory (a shorter --time, --window or --duration?)")
    except RuntimeError as exc:  # a solver or a worker process failed: say so, in one line
        return _fail(f"{type(exc).__name__}: {exc}")
    except KeyboardInterrupt:
        print("eomotion: interrupted", file=sys.stderr)
        return 130


def _fail(message: str) -> int:
    print(f"eomotion: error: {' '.join(message.split())}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
