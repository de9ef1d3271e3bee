"""``eomotion identify``: fit a power model to a power log (CSV), validate it on other logs
(:mod:`eomotion.power.identify`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from eomotion.cli._args import _command, _path
from eomotion.core.errors import InputError

OPTIONS: dict[str, str] = {}
"""The library's argument names this command passes an option to, by the option's name (an
:class:`~eomotion.core.errors.InputError` about one is said with the option)."""


def add_parser(sub: Any) -> None:
    """Add ``identify`` to the sub-commands ``sub``."""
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
    idf.set_defaults(func=command, option_of=OPTIONS)


def command(args: argparse.Namespace) -> int:
    """Run ``eomotion identify``."""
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
        raise InputError("--plot", message=f"--out and --plot name the same file {args.out!r}")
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
