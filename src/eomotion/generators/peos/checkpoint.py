"""The checkpoint of a PEOS tuning run: the evolution's state after a generation, written
atomically, and read back to resume it (:func:`eomotion.generators.peos.tuning.tune`).
``settings`` is the run's ``TuneSettings``, ``archive`` its ``Archive`` (passed in: this
module sits below the tuning and imports nothing of it)."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from eomotion.core._io import read_json, write_json
from eomotion.core.errors import InputError

_POP_KEYS = ("X", "F", "G", "CV", "rank", "crowding")
"""What NSGA-II reads of its population: chromosome, costs, constraints, survival ranks."""


def save_checkpoint(path: Path, settings: Any, seed: int, gen: int, algos: list,
                     archive: Any) -> None:
    x, f = archive.arrays()
    slices = [{"population": {k: _encode(algo.pop.get(k)) for k in _POP_KEYS},
               "n_iter": int(algo.n_iter), "n_eval": int(algo.evaluator.n_eval),
               "rng_state": algo.random_state.bit_generator.state} for algo in algos]
    write_json(path, {"kind": _CHECKPOINT_KIND, "version": _CHECKPOINT_VERSION,
                      "settings": settings_dict(settings), "seed": seed, "generation": gen,
                      "slices": slices, "archive_X": x.tolist(), "archive_F": f.tolist()},
               overwrite=True, indent=None)


def restore(algo: Any, state: dict) -> None:
    """Put a slice's saved population and random state into a set-up NSGA-II."""
    from pymoo.core.population import Population

    pop = state["population"]
    restored = Population.new(X=_decode(pop["X"]))
    for key in _POP_KEYS[1:]:
        restored.set(key, _decode(pop[key]))
    for ind in restored:
        ind.evaluated = {"F", "G", "H", "CV"}
    algo._initialize()  # what pymoo's first ask() does (clock, counters), then the state
    algo.pop = restored
    algo.is_initialized = True
    algo.n_iter = int(state["n_iter"])
    algo.evaluator.n_eval = int(state["n_eval"])
    algo.random_state.bit_generator.state = state["rng_state"]
    algo._set_optimum()


def _encode(values: np.ndarray) -> list:
    """A population attribute as JSON: exact floats (repr), ints, ``None``, and the strings
    ``"inf"``, ``"-inf"``, ``"nan"`` for what JSON has no number for (crowding is ``inf`` at
    the ends of a front)."""
    def one(v: Any) -> Any:
        if v is None:
            return None
        if isinstance(v, (bool, np.bool_)):
            return bool(v)
        if isinstance(v, (int, np.integer)):
            return int(v)
        x = float(v)
        return x if np.isfinite(x) else str(x)

    arr = np.asarray(values)
    return [(one(v) if arr.ndim == 1 else [one(e) for e in v]) for v in arr]


def _decode(values: list) -> np.ndarray:
    """Inverse of :func:`_encode`, with the dtype pymoo had (int, float or object)."""
    def one(v: Any) -> Any:
        return float(v) if isinstance(v, str) else v

    data = [[one(e) for e in v] if isinstance(v, list) else one(v) for v in values]
    flat = [e for v in data for e in (v if isinstance(v, list) else [v])]
    if any(e is None for e in flat):
        return np.array(data, dtype=object)
    if all(isinstance(e, int) and not isinstance(e, bool) for e in flat):
        return np.array(data, dtype=int)
    return np.array(data, dtype=float)


_CHECKPOINT_KIND = "eomotion.tune-checkpoint"
_CHECKPOINT_VERSION = 3


def load_checkpoint(path: Path, settings: Any, seed: int, archive: Any) -> dict:
    data = read_json(path, "checkpoint")
    if (not isinstance(data, dict) or data.get("kind") != _CHECKPOINT_KIND
            or data.get("version") != _CHECKPOINT_VERSION):
        raise InputError("checkpoint", f"{str(path)!r} is not a checkpoint of this eomotion; "
                                       f"remove it to start afresh")
    if data.get("seed") != seed or data.get("settings") != settings_dict(settings):
        raise InputError("checkpoint", f"{str(path)!r} belongs to another run (settings or seed "
                                       f"differ); remove it or run with the same arguments")
    try:
        x = np.array(data["archive_X"], dtype=float).reshape(-1, 4)
        f = np.array(data["archive_F"], dtype=float).reshape(-1, 3)
        missing = [k for k in ("generation", "slices") if k not in data]
        parts = data.get("slices") or []
        if len(parts) != len(settings.slices):
            missing.append("slices")
        for i, part in enumerate(parts):
            missing += [f"slices[{i}].{k}" for k in ("n_iter", "n_eval", "rng_state",
                                                      "population") if k not in part]
            missing += [f"slices[{i}].population.{k}" for k in _POP_KEYS
                        if k not in (part.get("population") or {})]
        if missing:
            raise KeyError(", ".join(missing))
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError("checkpoint", f"{str(path)!r} is damaged ({exc}); remove it to start "
                                       f"afresh") from None
    archive.add(x, f, np.ones(len(x), dtype=bool))
    return data


def settings_dict(settings: Any) -> dict:
    return json.loads(json.dumps(asdict(settings)))
