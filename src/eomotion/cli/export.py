"""``eomotion export``: the generator as C99 with a CMake build (:mod:`eomotion.export`);
parse, call, print."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from eomotion.cli._args import _command, _path, export_choices
from eomotion.cli._inputs import _model_file, _power, _tables
from eomotion.core.errors import InputError

OPTIONS: dict[str, str] = {
    "out": "--out", "daqp_src": "--daqp-src", "precision": "--precision",
    "power": "--power-model", "tables": "--tables", "axis": "--axis", "n_max": "--n-max",
    "setup_cap": "--setup-cap", "linuxcnc": "--linuxcnc",
}
"""The library's argument names this command passes an option to, by the option's name (an
:class:`~eomotion.core.errors.InputError` about one is said with the option)."""


def add_parser(sub: Any) -> None:
    """Add ``export`` to the sub-commands ``sub``."""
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
                        "single precision: 30, the most that fits 32 KiB of RAM)")
    e.add_argument("--daqp-src", type=_path, default=None, metavar="DIR",
                   help="DAQP's C sources of the installed version (a folder, or "
                        "daqp-<version>.tar.gz; default: $EOMOTION_DAQP_SRC, the cache, "
                        "pip download)")
    e.add_argument("--force", action="store_true",
                   help="replace an earlier export in --out (what it did not write is kept)")
    e.add_argument("--build", action="store_true",
                   help="also build it with CMake into DIR/build")
    e.add_argument("--setup-cap", type=int, default=None, metavar="N",
                   help="single precision, tompc, eompc: QPs a step may set up (default 2; "
                        "0: no cap)")
    e.add_argument("--linuxcnc", action="store_true",
                   help="also write linuxcnc/: a HAL component for halcompile and a demo .hal "
                        "(docs/export.md)")
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.set_defaults(func=command, option_of=OPTIONS)


def command(args: argparse.Namespace) -> int:
    """Run ``eomotion export``: write (and, with ``--build``, build) the generator as C."""
    import os
    import time

    from eomotion.core._io import dumps_json
    from eomotion.core.models import AxisModel
    from eomotion.export import BUILD_DIR, build_export, export, read_record
    from eomotion.export.compiled import library_name
    from eomotion.generators.registry import GeneratorSpec, info, which

    gen = args.generator
    entry = info(gen)

    def only(option: str) -> str:
        return " and ".join(which(lambda g: g.exports and g.takes(option)))

    if args.power_model is not None and not entry.takes("power"):
        raise InputError("--power-model", message=
            f"--power-model: only {only('power')} has a power model, got "
            f"--generator {gen}")
    if args.tables is not None and not entry.takes("tables"):
        raise InputError("--tables", message=
            f"--tables: only {only('tables')} has lookup tables, got "
            f"--generator {gen}")
    model = AxisModel.rigid() if args.axis is None else _model_file(args.axis, "--axis")
    if not model.is_rigid and not entry.takes("blocking"):
        raise InputError("--axis", message=(
            f"--axis: export writes {gen} on the rigid axis only (TOMPC and EOMPC on any "
            f"model), got a {model.kind} model"))
    power = None if args.power_model is None else _power(args.power_model)
    tables = _tables(args.tables, "--tables", note=True) if entry.takes("tables") else None
    spec = GeneratorSpec(gen, model).with_defaults(power=power, tables=tables)
    t0 = time.perf_counter()
    if args.n_max is not None and not entry.takes("blocking"):
        raise InputError("--n-max", message=
            f"--n-max: only {only('blocking')} have horizons of blocks, got "
            f"--generator {gen}")
    out = export(spec, args.out, precision=args.precision, daqp_src=args.daqp_src,
                 force=args.force, n_max=args.n_max, linuxcnc=args.linuxcnc,
                 setup_cap=args.setup_cap)
    export_s = time.perf_counter() - t0
    build_s = None if not args.build else build_export(out)
    record = read_record(out)
    libs = []
    if build_s is not None:
        build = Path(out) / BUILD_DIR
        libs = [str(build / n) for n in (f"libeomotion_{gen}.a", library_name(gen))
                if (build / n).is_file()]
    summary = {"out": os.fspath(out), "generator": gen, "precision": args.precision,
               "files": record["files"] + ["eomotion_export.json"], "daqp": record["daqp"],
               "daqp_origin": record["daqp_origin"], "state_bytes": record["state_bytes"],
               "export_s": round(export_s, 3),
               "build_s": None if build_s is None else round(build_s, 3), "libraries": libs}
    if args.json:
        print(dumps_json(summary, indent=None))
        return 0
    tops: dict[str, list[str]] = {}
    for f in summary["files"]:
        tops.setdefault(f.split("/")[0], []).append(f)
    print(f"wrote {os.fspath(out)} ({gen.upper()}, {args.precision} precision, "
          f"{len(summary['files'])} files, in {export_s:.1f} s):")
    print("  " + ", ".join(f"{t}/ ({len(fs)} files)" if len(fs) > 1 else fs[0]
                           for t, fs in tops.items()))
    print(f"  DAQP {record['daqp']} from {record['daqp_origin']}")
    if build_s is not None:
        print(f"built {', '.join(libs)} in {build_s:.1f} s")
        print(f"run it: eomotion move --generator compiled:{os.fspath(out)} --to 1")
    else:
        print(f"build it: cmake -S {os.fspath(out)} -B {os.fspath(out)}/build && cmake --build "
              f"{os.fspath(out)}/build  (or add --build)")
    return 0
