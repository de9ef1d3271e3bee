"""``eomotion move``: simulate one point-to-point move in closed loop and report its arrival,
energy and limits (:func:`eomotion.analysis.moves.run_move`)."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from eomotion.cli._args import (
    COMPILED_PREFIX,
    _command,
    _finite,
    _finite_or_inf,
    _generator,
    _int_at_least,
    _path,
    generator_choices,
)
from eomotion.cli._inputs import _model_file, _power, _tables, _with_compiled
from eomotion.core.errors import InputError

OPTIONS: dict[str, str] = {
    "y0": "--from", "target": "--to", "v0": "--v0", "deadline": "--time", "window": "--window",
    "mass_ratio": "--mass-ratio", "bandwidth_hz": "--bandwidth", "viscous": "--viscous",
    "coulomb": "--coulomb", "quantisation": "--quantisation", "noise": "--noise",
    "amax": "--amax", "vmax": "--vmax", "ymax": "--ymax", "axis": "--axis", "model": "--plant",
    "plant": "--plant", "adapt": "--adapt", "jmax": "--jmax",
}
"""The library's argument names this command passes an option to, by the option's name (an
:class:`~eomotion.core.errors.InputError` about one is said with the option)."""


def add_parser(sub: Any) -> None:
    """Add ``move`` to the sub-commands ``sub``."""
    from eomotion.analysis.moves import SETTLE_MARGIN_S
    from eomotion.core.axis import Axis
    from eomotion.loop.sim import Loop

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
    m.set_defaults(func=command, option_of=OPTIONS)


def command(args: argparse.Namespace) -> int:
    """Run ``eomotion move``."""
    from eomotion.analysis.moves import run_move
    from eomotion.core._io import dumps_json
    from eomotion.generators.registry import GeneratorSpec, info, which
    from eomotion.loop.plant import Plant
    from eomotion.loop.sim import Loop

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
            raise InputError("--adapt", message=
                f"--adapt needs --generator {' or '.join(which(lambda g: g.adapts))}"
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
        raise InputError(given[0], message=(
            f"{', '.join(given)}: the compiled generator has its axis and "
            f"settings fixed in its export (export again to change them)"))
    return GeneratorSpec(args.generator)


def _move_model(args: argparse.Namespace) -> Any:
    """The model ``move`` plans on: ``--axis``, or the rigid axis of ``--amax/--vmax/--ymax``
    (jerk-limited with ``--jmax``, for a generator that plans on such a model)."""
    from eomotion.core.axis import Axis
    from eomotion.core.models import AxisModel
    from eomotion.generators.registry import info, which

    entry = info(args.generator)

    given = [o for o, v in (("--amax", args.amax), ("--vmax", args.vmax), ("--ymax", args.ymax))
             if v is not None]
    if args.axis is not None:
        if given:
            raise InputError(given[0], message=(
                f"{', '.join(given)}: give the limits in the --axis file, "
                f"not beside it"))
        model = _model_file(args.axis, "--axis")
    else:
        model = AxisModel.rigid(Axis.amax if args.amax is None else args.amax,
                                Axis.vmax if args.vmax is None else args.vmax,
                                Axis.ymax if args.ymax is None else args.ymax)
    if not math.isinf(args.jmax):  # the jerk limit is the model's
        if not entry.plans_on("jerk_limited"):
            takers = ", ".join(which(lambda g: g.plans_on("jerk_limited")))
            raise InputError("--jmax", message=
                f"--jmax: {entry.label} plans on {' or '.join(entry.kinds)} "
                f"models, without a jerk limit ({takers} take one)")
        if not model.is_rigid:
            raise InputError("--jmax", message=
                f"--jmax: the --axis file is a {model.kind} model; a "
                f"jerk-limited axis is its own kind of file")
        model = AxisModel.jerk_limited(model.amax, model.vmax, model.ymax, args.jmax)
    plans_on = entry.kinds
    if model.kind not in plans_on:  # never a quiet switch to another model than the file's
        name = entry.label
        how = (f"; to drive a {model.kind} plant with {name}, give the file as --plant ("
               f"{name} then plans on the rigid axis of --amax/--vmax/--ymax, the plant's "
               f"limits)" if model.acceleration is None else
               " (TOMPC and EOMPC plan on any model)")
        raise InputError("--axis", message=(
            f"--axis: {name} plans on {' or '.join(plans_on)} models only, got a "
            f"{model.kind} model{how}"))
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
