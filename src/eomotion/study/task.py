"""One study task: a rally sample under one level combination, every generator, as records.

:func:`run_task` is a pure function of ``(spec, sample, combo)``: the rally seed is the sample
index, the encoder noise of hit window ``k`` is drawn from ``default_rng([sample, k])`` and the
signs of the power-model errors from ``default_rng([sample, POWER_SIGN_STREAM])``, so a task
gives the same records on any worker, in any order, any number of times (only ``wall_time_s``
differs). Scenarios and re-tuned PEOS tables are cached per process, keyed by what they are a
function of: a cache hit changes the speed, never the result.
"""

from __future__ import annotations

import functools
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from eomotion.badminton.rally import (
    MISS_TOL,
    Hit,
    RallySettings,
    RunSettings,
    make_scenario,
    run_generator,
)
from eomotion.core.errors import InputError, InputTypeError
from eomotion.core.power import PowerModel
from eomotion.generators.registry import info
from eomotion.loop.plant import Plant
from eomotion.study.spec import FACTORS, MAX_TASKS, StudySpec

if TYPE_CHECKING:
    from eomotion.generators.peos.tables import PEOSTables

POWER_SIGN_STREAM = 0x5EED
"""Second entry of the seed of the power-model error signs (``[sample, POWER_SIGN_STREAM]``)."""

COLUMNS: tuple[tuple[str, str], ...] = (
    ("sample", "int64"), ("combo", "int64"),
    ("mass_ratio", "float64"), ("vision", "string"), ("viscous", "float64"),
    ("coulomb", "float64"), ("encoder_noise", "float64"), ("power_model_error", "float64"),
    ("power_model_signs", "string"), ("generator", "string"), ("hits", "int64"),
    ("energy_kJ", "float64"), ("loss_kJ", "float64"), ("misses", "int64"),
    ("mean_error_m", "float64"), ("max_error_m", "float64"),
    ("mean_error_true_m", "float64"), ("fallback_steps", "int64"), ("late_steps", "int64"),
    ("limit_violations", "int64"), ("unsettled_windows", "int64"), ("wall_time_s", "float64"),
)
"""The result columns and their types. ``wall_time_s`` (the generator's rally, in the worker)
is the only column that differs between runs of the same spec."""
COLUMN_NAMES = tuple(c for c, _ in COLUMNS)


def power_signs(sample: int) -> tuple[int, int, int]:
    """Signs of the errors of ``c1``, ``c2``, ``c3`` for a sample (each ±1, from its seed)."""
    draw = np.random.default_rng([sample, POWER_SIGN_STREAM]).integers(0, 2, 3)
    return tuple(int(2 * d - 1) for d in draw)  # type: ignore[return-value]


def model_power(true: PowerModel, error: float, signs: tuple[int, int, int]) -> PowerModel:
    """The generator's power model: each of ``c1, c2, c3`` off by ``error`` relative, signed.

    A common factor on all three would leave every optimum where it is (the objective only
    scales), so each coefficient has its own sign; ``c0`` (standby) is left exact, it does
    not shape a motion.
    """
    s1, s2, s3 = signs
    return PowerModel(true.c0, true.c1 * (1 + s1 * error), true.c2 * (1 + s2 * error),
                      true.c3 * (1 + s3 * error))


@functools.lru_cache(maxsize=8)
def scenario(sample: int, hits: int, vision: str) -> tuple[Hit, ...]:
    """The rally of a sample: seed ``sample``, ``hits`` shuttles, a vision regime.

    Shared by the tasks of a sample that differ only in the plant or the power model (the
    runner submits it as a Dask task of its own, on which they depend).
    """
    return tuple(make_scenario(RallySettings(hits=hits, seed=sample, vision=vision)))


@functools.lru_cache(maxsize=16)
def _peos_tables(model: PowerModel) -> PEOSTables:
    """PEOS's tables re-tuned on a (wrong) power model, the shipped tables' seed and settings.

    On Table 1 itself this gives the shipped tables exactly (tested, slow).
    """
    from eomotion.generators.peos.tables import PEOSTables
    from eomotion.generators.peos.tuning import TuneSettings, tune

    meta = PEOSTables.default().meta
    fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                              for k, v in meta["settings"].items()}
    settings = TuneSettings(**fields)
    return tune(settings, power=model, rng=int(meta["seed"]))


def run_task(spec: StudySpec, sample: int, combo: int,
             hits: tuple[Hit, ...] | None = None, *,
             levels: dict[str, float | str] | None = None) -> list[dict]:
    """Play sample ``sample`` under level combination ``combo`` with every generator.

    Parameters
    ----------
    spec : StudySpec
        The study.
    sample : int
        Rally seed, in ``[0, spec.samples)``.
    combo : int
        Index into ``spec.combos()``; with ``levels``, the combination's number in its study
        folder (which a grown study keeps: :func:`eomotion.study.runner.read_combos`), an
        integer >= 0 recorded as ``combo``.
    hits : tuple of Hit or None
        The sample's scenario, ``scenario(sample, spec.hits, vision)`` (computed when None).
    levels : dict or None
        The combination's levels, one of ``spec.combos()``; default ``spec.combos()[combo]``.

    Returns
    -------
    list of dict
        One record per generator, in ``spec.generators`` order, with :data:`COLUMN_NAMES`.
    """
    if not isinstance(spec, StudySpec):
        raise InputTypeError("spec", f"must be a StudySpec, got {type(spec).__name__}")
    combos = spec.combos()
    if isinstance(sample, bool) or not isinstance(sample, int) or \
            not 0 <= sample < spec.samples:
        raise InputError("sample", f"must be an integer in [0, {spec.samples - 1}], got {sample!r}")
    top = len(combos) - 1 if levels is None else 10 * MAX_TASKS
    if isinstance(combo, bool) or not isinstance(combo, int) or not 0 <= combo <= top:
        raise InputError("combo", f"must be an integer in [0, {top}], got {combo!r}")
    if levels is None:
        levels = combos[combo]
    elif levels not in combos:
        raise InputError("levels", f"must be one of the spec's level combinations, got {levels!r}")
    settings = RallySettings(hits=spec.hits, seed=sample, vision=str(levels["vision"]))
    hits_ = list(hits if hits is not None else scenario(sample, spec.hits, settings.vision))
    plant = Plant(mass_ratio=float(levels["mass_ratio"]), viscous=float(levels["viscous"]),
                  coulomb=float(levels["coulomb"]), noise=float(levels["encoder_noise"]))
    true = PowerModel.table1()
    error = float(levels["power_model_error"])
    signs = power_signs(sample)
    model = model_power(true, error, signs) if error > 0.0 else None
    rows = []
    for name in spec.generators:
        takes_tables = info(name).takes("tables")  # PEOS's, re-tuned on the wrong model
        tables = _peos_tables(model) if takes_tables and model is not None else None
        t0 = time.perf_counter()
        run = run_generator(name, hits_, settings, RunSettings(
            power=true, model_power=model, tables=tables,
            plant=None if plant.nominal else plant, noise_seed=sample))
        wall = time.perf_counter() - t0
        err = np.array([h.error_ref for h in run.hits])
        row: dict = {"sample": sample, "combo": combo}
        row.update({k: levels[k] for k in FACTORS})
        row.update({
            "power_model_signs": "".join("+" if s > 0 else "-" for s in signs),
            "generator": name, "hits": len(run.hits), "energy_kJ": float(run.energy_kJ),
            "loss_kJ": float(run.loss_kJ), "misses": int(np.sum(err > MISS_TOL)),
            "mean_error_m": float(err.mean()), "max_error_m": float(err.max()),
            "mean_error_true_m": float(np.mean([h.error_true for h in run.hits])),
            "fallback_steps": int(sum(h.fallback_steps for h in run.hits)),
            "late_steps": int(sum(h.late_steps for h in run.hits)),
            "limit_violations": run.limit_violations,
            "unsettled_windows": int(sum(not h.settled for h in run.hits)),
            "wall_time_s": wall})
        rows.append(row)
    return rows
