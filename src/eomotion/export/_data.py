"""The numbers of an export, read from the Python generator itself, and the C that holds them.

:func:`collect` reads every number the C runtime needs from a built generator (so the C is
that generator, not a re-derivation of its defaults); :func:`data_source`,
:func:`config_header` and :func:`api_header` write them as C99. Every real is written with
``repr(float(x))``, which reads back to the same double.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eomotion.core.errors import InputError


def generators() -> tuple[str, ...]:
    """The generators an export writes: the registry's that export
    (:attr:`eomotion.generators.registry.GeneratorInfo.exports`)."""
    from eomotion.generators.registry import which

    return which(lambda g: g.exports)

PRECISIONS = ("double", "single")
"""The precisions of an export's numbers."""
PRIMAL_TOL = 1e-7
"""DAQP's primal tolerance in the Python generators (``generators/mpc/condensed.py``), used
when a built QP's own settings cannot be read (its iteration limit per solve is
``condensed.ITER_LIMIT``)."""

FIELDS: tuple[tuple[str, str], ...] = (
    ("dt", "real"), ("amax", "real"), ("vmax", "real"), ("ymax", "real"),
    ("settle_tol", "real"), ("y_l", "real"), ("xi", "real"), ("alpha", "real"),
    ("retarget_tol", "real"), ("retime_tol", "real"), ("guard", "int"),
    ("brake_floor", "int"), ("nt", "int"), ("ny", "int"), ("nv", "int"),
    ("t_grid", "ptr"), ("y_grid", "ptr"), ("v_grid", "ptr"), ("a_tab", "ptr"),
    ("v_tab", "ptr"), ("n_horizons", "int"), ("n_max", "int"), ("n_blocks", "ptr"),
    ("offset", "ptr"), ("blocks", "ptr"), ("samples", "ptr"), ("c1", "real"), ("c3", "real"),
    ("fast_effort", "real"), ("primal_tol", "real"), ("iter_limit", "int"),
    ("iter_cap", "int"), ("setup_cap", "int"),
    ("model_n", "int"), ("model_kind", "int"), ("m_pos", "int"), ("m_vel", "int"),
    ("m_acc", "int"), ("m_kinetic", "int"), ("m_in_samples", "int"), ("m_in_points", "int"),
    ("m_n_sub", "int"), ("c2", "real"), ("m_umax", "real"), ("m_share", "real"),
    ("m_brake", "real"), ("m_margin", "real"), ("m_powers", "ptr"), ("m_prefix", "ptr"),
    ("m_in_powers", "ptr"), ("m_in_prefix", "ptr"), ("m_rest", "ptr"), ("m_glide", "ptr"),
    ("m_box", "ptr"), ("m_rate", "ptr"), ("m_boxed", "ptr"), ("m_affine", "ptr"),
    ("m_is_pos", "ptr"), ("m_cost", "ptr"), ("m_perp", "ptr"), ("m_sub_x", "ptr"),
    ("m_sub_u", "ptr"), ("m_sub_box", "ptr"), ("m_sub_pos", "ptr"))
"""The fields of ``eo_data`` (``c/eomotion_rt.h``) in order, with their kind (a test holds
this list to the header)."""


@dataclass(frozen=True)
class Array:
    """One constant array of the data file."""

    field: str
    ctype: str  # "eo_real", "int" or "short"
    values: tuple[float, ...] | tuple[int, ...]


@dataclass(frozen=True)
class ExportData:
    """Everything an export fixes, as read from one generator.

    Attributes
    ----------
    gen : str
        The generator's name (``ptos`` … ``eompc``).
    precision : str
        ``double`` or ``single``.
    values : dict
        Every scalar field of ``eo_data`` by name (reals as float, the rest int).
    arrays : tuple of Array
        The arrays the pointer fields point at (the others are NULL).
    """

    gen: str
    precision: str
    values: dict[str, float | int]
    arrays: tuple[Array, ...] = field(default=())

    @property
    def n_max(self) -> int:
        """Most blocks in a horizon (0 without QPs)."""
        return int(self.values["n_max"])

    @property
    def model_n(self) -> int:
        """The model's states (0: the rigid axis, the runtime's closed form)."""
        return int(self.values["model_n"])

    @property
    def rows_max(self) -> int:
        """A model's most constraints (bounds and rows) of a QP (0 on the rigid axis)."""
        return int(self.values.get("_rows_max", 0))

    @property
    def real(self) -> str:
        """The C type of the API's numbers."""
        return "double" if self.precision == "double" else "float"


def collect(name: str, gen: Any, precision: str, setup_cap: int = 0) -> ExportData:
    """The numbers of ``gen`` (a built PTOS, PEOS, TOMPC or EOMPC on the rigid axis);
    ``setup_cap``: the QP set-ups a single-precision step may do (0: no cap)."""
    from eomotion.generators.mpc import condensed as qp
    from eomotion.generators.registry import info

    entry = info(name)
    ax = gen.axis
    values: dict[str, float | int] = {f: 0 for f, _ in FIELDS if _ != "ptr"}
    values.update(dt=gen.dt, amax=ax.amax, vmax=ax.vmax, ymax=ax.ymax,
                  settle_tol=gen.settle_tol)
    arrays: list[Array] = []
    if not entry.takes("blocking"):  # the PTOS law
        law = gen.law
        values.update(y_l=law.y_l, xi=law.xi, alpha=law.alpha)
    if entry.takes("tables"):
        tables = gen.tables
        values.update(retarget_tol=gen.retarget_tol, retime_tol=gen.retime_tol,
                      guard=int(bool(gen.guard)), brake_floor=int(bool(gen.brake_floor)),
                      nt=tables.t_grid.size, ny=tables.y_grid.size,
                      nv=0 if tables.v_grid is None else tables.v_grid.size)
        arrays += [Array("t_grid", "eo_real", _reals(tables.t_grid)),
                   Array("y_grid", "eo_real", _reals(tables.y_grid))]
        if tables.v_grid is not None:
            arrays.append(Array("v_grid", "eo_real", _reals(tables.v_grid)))
        arrays += [Array("a_tab", "eo_real", _reals(tables.amax)),
                   Array("v_tab", "eo_real", _reals(tables.vmax))]
    if entry.takes("blocking"):  # horizons of blocks, and the fallback law
        law = gen._fallback
        values.update(y_l=law.y_l, xi=law.xi, alpha=law.alpha)
        horizons = [np.asarray(h, dtype=int) for h in gen.blocking.horizons()]
        if not gen.model.is_rigid:  # (a model's family leaves out horizons too short)
            horizons = [h for h in horizons if h.size >= gen.model.n]
        samples = [int(h.sum()) for h in horizons]
        if samples != [int(s) for s in gen._fast.samples]:
            raise InputError(name, f": the blocking's horizons are not the family the "
                                   f"generator solves (settling times {samples[:3]} … against "
                                   f"{list(gen._fast.samples)[:3]} …)")
        if any(int(b) > 32767 or int(b) < 1 for h in horizons for b in h):
            raise InputError(name, ": a block of the blocking is longer than 32767 samples "
                                   "(the export stores them as short)")
        n_blocks = [h.size for h in horizons]
        offset = np.concatenate([[0], np.cumsum(n_blocks)[:-1]]).astype(int).tolist()
        settings = _daqp_settings(gen)
        values.update(n_horizons=len(horizons), n_max=max(n_blocks),
                      c1=gen.power.c1 if entry.takes("power") else 0.0,
                      c3=gen.power.c3 if entry.takes("power") else 0.0,
                      fast_effort=qp.FAST_EFFORT_WEIGHT,
                      primal_tol=settings.get("primal_tol", PRIMAL_TOL),
                      # (a step's cap lowers a solve's limit for that solve only)
                      iter_limit=qp.ITER_LIMIT,
                      iter_cap=gen.iteration_cap or 0,
                      setup_cap=setup_cap if precision == "single" else 0)
        arrays += [Array("n_blocks", "int", tuple(n_blocks)),
                   Array("offset", "int", tuple(offset)),
                   Array("blocks", "short", tuple(int(b) for h in horizons for b in h)),
                   Array("samples", "int", tuple(samples))]
        if not gen.model.is_rigid:
            model_values, model_arrays = _model_data(gen, horizons, entry.takes("power"))
            values.update(model_values)
            arrays += model_arrays
    rows_max = values.pop("_rows_max", 0)
    kinds = dict(FIELDS)
    for key, value in values.items():
        if kinds[key] == "real":
            x = float(value)
            if not math.isfinite(x):
                raise InputError(name, f": {key} = {x!r} is not finite; an export holds "
                                       f"finite numbers only")
            values[key] = x
        else:
            values[key] = int(value)
    for arr in arrays:
        if arr.ctype == "eo_real" and not all(math.isfinite(x) for x in arr.values):
            raise InputError(name, f": {arr.field} holds a value that is not finite")
    if rows_max:
        values["_rows_max"] = rows_max
    return ExportData(name, precision, values, tuple(arrays))


MODEL_KINDS = {"rigid": 1, "jerk_limited": 1, "two_mass": 2}
"""How the C bounds a model's time to rest from below (``AxisModel.min_time_bound``): 1 the
rigid axis' time from ``(y, v)``, 2 the two-mass axis' centre of mass; any other model 0."""


def _model_data(gen: Any, horizons: list[np.ndarray], energy: bool
                ) -> tuple[dict[str, float | int], list[Array]]:
    """The numbers of an MPC on a model other than the rigid axis, read from its built QPs
    and its step (:mod:`eomotion.generators.mpc.model_qp`, :mod:`.steps`): the sample maps'
    powers and prefix sums (the same recursion as ``AxisModel.sample_maps``: the C condenses
    from the very numbers the Python did), the boxes, the step costs, the maps inside a step.
    ``_rows_max`` is the most constraints of a QP (the C's state keeps the last solve's)."""
    from scipy.linalg import null_space

    from eomotion.generators.mpc import model_qp

    model, ts = gen.model, gen.dt
    n = model.n
    k_all = max(int(h.sum()) for h in horizons)
    phi, gam = model.sample_maps(ts, [k_all])  # one block: gam[s] is the prefix sum itself
    powers = np.concatenate([np.eye(n)[None], phi])
    prefix = np.concatenate([np.zeros((1, n)), gam[:, :, 0]])
    points = model_qp.INNER_SAMPLES * model_qp.INNER_POINTS
    in_phi, in_gam = model.sample_maps(ts / model_qp.INNER_POINTS, [points])
    in_powers = np.concatenate([np.eye(n)[None], in_phi])
    in_prefix = np.concatenate([np.zeros((1, n)), in_gam[:, :, 0]])
    box = np.asarray(model.state_max, dtype=float)
    boxed = np.isfinite(box)
    longest = max(int(b) for h in horizons for b in h)
    cost = np.zeros((longest if energy else 1, 3, n + 1, n + 1))  # (TOMPC: not read)
    if energy:
        from eomotion.core.power import PowerModel

        for b in range(1, longest + 1):
            for part, c in enumerate(((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))):
                cost[b - 1, part] = model.step_cost(PowerModel(0.0, *c), float(b * ts))
    step = gen._step
    qps = list(gen._fast.qps) + ([] if gen._energy is None else list(gen._energy.qps))
    rows_max = max(len(qp.sense) for qp in [*qps, step._approach])
    jerk = model.jmax
    values: dict[str, float | int] = dict(
        model_n=n, model_kind=MODEL_KINDS.get(model.kind, 0), m_pos=model.position,
        m_vel=model.velocity, m_acc=-1 if model.acceleration is None else model.acceleration,
        m_kinetic=int(bool(model.work_is_kinetic)), m_in_samples=model_qp.INNER_SAMPLES,
        m_in_points=model_qp.INNER_POINTS, m_n_sub=int(step._sub_u.size),
        c2=gen.power.c2 if energy else 0.0, m_umax=model.input_max,
        m_share=model._load_share if model.kind == "two_mass" else 0.0,
        m_brake=model.amax / jerk if math.isfinite(jerk) else 0.0,
        m_margin=model_qp.BOX_MARGIN, _rows_max=rows_max)

    def ints(name: str, a: Any) -> Array:
        return Array(name, "int", tuple(int(x) for x in np.asarray(a).ravel()))

    arrays = [Array("m_powers", "eo_real", _reals(powers)),
              Array("m_prefix", "eo_real", _reals(prefix)),
              Array("m_in_powers", "eo_real", _reals(in_powers)),
              Array("m_in_prefix", "eo_real", _reals(in_prefix)),
              Array("m_rest", "eo_real", _reals(model.rest)),
              Array("m_glide", "eo_real", _reals(model.glide)),
              Array("m_box", "eo_real", _reals(np.where(boxed, box, 0.0))),
              Array("m_rate", "eo_real", _reals(step._rate)),
              ints("m_boxed", boxed), ints("m_affine", model.affine_states()),
              ints("m_is_pos", model.position_states()),
              Array("m_cost", "eo_real", _reals(cost)),
              Array("m_perp", "eo_real", _reals(null_space(model.rest[None, :]).T)),
              Array("m_sub_x", "eo_real", _reals(step._sub_x)),
              Array("m_sub_u", "eo_real", _reals(step._sub_u)),
              Array("m_sub_box", "eo_real", _reals(step._sub_box)),
              ints("m_sub_pos", step._sub_pos)]
    return values, arrays


def _reals(a: Any) -> tuple[float, ...]:
    """The values of ``a`` flattened row-major, as floats."""
    return tuple(float(x) for x in np.asarray(a, dtype=float).ravel(order="C"))


def _daqp_settings(gen: Any) -> dict[str, Any]:
    """DAQP's settings of the generator's first QP, as set by ``generators/qp.py``."""
    try:
        settings = gen._fast.qps[0]._solver.model.settings
    except (AttributeError, IndexError):
        return {}
    return dict(settings) if isinstance(settings, dict) else {}


def _literal(x: float | int, ctype: str) -> str:
    return repr(float(x)) if ctype in ("eo_real", "real") else str(int(x))


def _wrapped(items: Sequence[str], indent: str = "    ", width: int = 99) -> str:
    lines, line = [], indent
    for item in items:
        piece = item + ","
        if len(line) + len(piece) + 1 > width and line.strip():
            lines.append(line.rstrip())
            line = indent
        line += piece + " "
    if line.strip():
        lines.append(line.rstrip())
    return "\n".join(lines)


def data_source(data: ExportData, version: str) -> str:
    """``src/eomotion_<gen>_data.c``: the arrays, then ``const eo_data EO_DATA_NAME``."""
    gen = data.gen
    out = [f"/* eomotion export: the data of {gen.upper()} ({data.precision} precision), "
           f"generated by eomotion {version}.",
           " * Every number is the Python generator's own (reals round-trip exactly in double",
           " * precision). Do not edit: export again. */",
           '#include "eomotion_rt.h"', "", "#include <stddef.h>", ""]
    names = {}
    for arr in data.arrays:
        cname = f"eo_{gen}_{arr.field}"
        names[arr.field] = cname
        out.append(f"static const {arr.ctype} {cname}[{len(arr.values)}] = {{")
        out.append(_wrapped([_literal(x, arr.ctype) for x in arr.values]))
        out.append("};")
        out.append("")
    out.append("const eo_data EO_DATA_NAME = {")
    for name, kind in FIELDS:
        if kind == "ptr":
            text = names.get(name, "NULL")
        else:
            text = _literal(data.values[name], kind)
        out.append(f"    .{name} = {text},")
    out.append("};")
    return "\n".join(out) + "\n"


def config_header(data: ExportData, version: str, arena_bytes: int) -> str:
    """``src/eomotion_config.h``: which generator, which names, which precision."""
    g, gu = data.gen, data.gen.upper()
    single = int(data.precision == "single")
    return "\n".join([
        f"/* eomotion export: the configuration of {gu} ({data.precision} precision), "
        f"generated by eomotion {version}. */",
        "#ifndef EOMOTION_CONFIG_H",
        "#define EOMOTION_CONFIG_H",
        "",
        f"#define EOMOTION_GENERATOR EO_GEN_{gu} /* defined in eomotion_rt.h */",
        f"#define EO_NAME(x) eomotion_{g}_##x",
        f"#define EO_DATA_NAME eomotion_{g}_data",
        f'#define EO_PUBLIC_HEADER "eomotion_{g}.h"',
        f"#define EO_STATE_TYPE eomotion_{g}",
        f"#define EO_SETPOINT eomotion_{g}_setpoint",
        f"#define EO_INFO eomotion_{g}_info",
        f"#define EO_STATE_BYTES EOMOTION_{gu}_STATE_BYTES",
        f"#define EOMOTION_ARENA_BYTES {int(arena_bytes)}",
        f"#define EOMOTION_CONDENSE_ON_TARGET {single}",
        f"#define EOMOTION_SINGLE {single}",
        f"#define EOMOTION_N_MAX {max(data.n_max, 1)} /* most blocks in a horizon */",
        f"#define EOMOTION_MODEL {int(data.model_n > 0)} /* an MPC on a model: "
        f"eomotion_model.inc */",
        f"#define EOMOTION_MODEL_N {max(data.model_n, 1)} /* the model's states */",
        f"#define EOMOTION_ROWS_MAX {max(data.rows_max, 1)} /* a model QP's most constraints */",
        f"#define EOMOTION_N_SUB {max(int(data.values['m_n_sub']), 1)} "
        f"/* a model's rows inside a step */",
        "",
        "#endif",
        ""])


def api_header(template: str, data: ExportData, version: str, state_bytes: int) -> str:
    """``include/eomotion_<gen>.h`` from ``eomotion_api.h.in``."""
    subs = {"@GENU@": data.gen.upper(), "@GEN@": data.gen, "@REAL@": data.real,
            "@PRECISION@": data.precision, "@VERSION@": version,
            "@STATE_BYTES@": str(int(state_bytes))}
    text = template
    for key, value in subs.items():
        text = text.replace(key, value)
    left = sorted(set(re.findall(r"@[A-Z_]+@", text)))
    if left:
        raise ValueError(f"the API header template has placeholders this eomotion does not "
                         f"fill: {', '.join(left)}")
    return text
