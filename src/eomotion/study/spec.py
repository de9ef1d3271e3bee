"""The study's specification: generators, samples, rally length and crossed factors.

A spec is a TOML file (:func:`parse`, :func:`load`) with a ``[study]`` table (generators,
samples, hits) and a ``[factors]`` table, each factor a list of levels; the study crosses
them (:meth:`StudySpec.combos`). A factor left out stays at the rally's default
(:data:`DEFAULTS`). Every bad key or value raises ``ValueError`` (``TypeError`` for a wrong
type) naming the key, the value and what is allowed.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import tomllib
from dataclasses import dataclass, field, replace

from eomotion.badminton.vision import REGIMES
from eomotion.core.errors import InputError, InputTypeError
from eomotion.loop.plant import PLANT_RANGES


def generators() -> tuple[str, ...]:
    """Generators a study may play: the rally's names
    (:func:`eomotion.badminton.play.generator_names`)."""
    from eomotion.badminton.play import generator_names

    return generator_names()


def __getattr__(name: str) -> object:
    if name == "GENERATORS":  # the registry's names of the moment
        return generators()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

FACTORS = ("mass_ratio", "vision", "viscous", "coulomb", "encoder_noise", "power_model_error")
"""The factors, in the order of the result columns."""
DEFAULTS: dict[str, float | str] = {"mass_ratio": 1.0, "vision": "default", "viscous": 0.0,
                                     "coulomb": 0.0, "encoder_noise": 0.0,
                                     "power_model_error": 0.0}
"""The level of a factor left out: the rally's default (ideal plant, exact power model)."""
RANGES: dict[str, tuple[float, float, str]] = {
    "mass_ratio": PLANT_RANGES["mass_ratio"],
    "viscous": PLANT_RANGES["viscous"],
    "coulomb": PLANT_RANGES["coulomb"],
    "encoder_noise": PLANT_RANGES["noise"],
    "power_model_error": (0.0, 0.9, ""),
}
"""Allowed range of each numeric factor ``(low, high, unit)``: the plant's
(:data:`eomotion.loop.plant.PLANT_RANGES`) and a relative power-model error below 90 %."""
MAX_SAMPLES = 100_000
"""Most samples (rally seeds) of one study."""
MAX_HITS = 1000
"""Longest rally of a study [hits]."""
MAX_TASKS = 1_000_000
"""Most tasks (samples × level combinations) of one study."""

EXAMPLE = """\
# eomotion study: Monte-Carlo robustness of the rally (eomotion study SPEC --out DIR)
[study]
generators = ["EOMPC", "PEOS", "TOMPC", "PTOS"]   # of EOMPC, PEOS, TOMPC, PTOS, RUCKIG, RUCKIG-JIT
samples = 200            # rally seeds 0 ... samples-1
hits = 84                # shuttles per rally

[factors]                # each a list of levels, crossed; a factor left out keeps its default
mass_ratio = [0.8, 1.0, 1.2]      # true mass / nominal [-], in [0.5, 5]   (default 1)
vision = ["default", "paper"]     # of default, paper, poor                (default "default")
# viscous = [0.0, 0.5]            # unmodelled viscous friction [1/s], in [0, 100]   (0)
# coulomb = [0.0, 0.5]            # unmodelled Coulomb friction [m/s²], in [0, 100]  (0)
# encoder_noise = [0.0, 1e-5]     # encoder noise, standard deviation [m], in [0, 0.01] (0)
# power_model_error = [0.0, 0.2]  # relative error of EOMPC's/PEOS's power model, in [0, 0.9]
#                                 # (0); the sign of each coefficient's error drawn per sample
"""
"""The example spec that ships in ``examples/study.toml`` (``eomotion study --example``)."""


@dataclass(frozen=True)
class StudySpec:
    """A study: what is played, how often, under which crossed conditions.

    Parameters
    ----------
    generators : tuple of str
        Generators to play, each once, of :func:`generators`.
    samples : int
        Rally seeds ``0 … samples − 1``, in [1, 100000].
    hits : int
        Shuttles per rally, in [1, 1000]. Default 84 (the paper's series).
    factors : tuple of (str, tuple)
        Each factor of :data:`FACTORS` with its levels (numbers in :data:`RANGES`, vision
        regimes of :data:`eomotion.badminton.vision.REGIMES`), in :data:`FACTORS` order,
        every factor present (left-out ones at their default).
    text : str or None
        The TOML text it was read from (:func:`parse`), kept to show the spec as its user
        wrote it; not part of the spec's value (:meth:`digest`, equality).
    """

    generators: tuple[str, ...]
    samples: int
    hits: int = 84
    factors: tuple[tuple[str, tuple], ...] = tuple((k, (v,)) for k, v in DEFAULTS.items())
    text: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        gens = self.generators
        if isinstance(gens, (str, bytes)) or not isinstance(gens, (tuple, list)):
            raise InputTypeError("study.generators", f"must be a list of names, got {gens!r}")
        known = generators()
        bad = [g for g in gens if not isinstance(g, str) or g not in known]
        if not gens or bad or len(set(gens)) != len(gens):
            raise InputError("study.generators", f"must name some of {', '.join(known)} "
                                                 f"once each, got {list(gens)!r}")
        object.__setattr__(self, "generators", tuple(gens))
        _integer("study.samples", self.samples, 1, MAX_SAMPLES)
        _integer("study.hits", self.hits, 1, MAX_HITS)
        given = dict(self.factors)
        unknown = [k for k in given if k not in FACTORS]
        if unknown or len(given) != len(self.factors):
            raise InputError("factors", f"must be some of {', '.join(FACTORS)}, each once, got "
                                        f"{[k for k, _ in self.factors]!r}")
        factors = tuple((k, _levels(k, given.get(k, (DEFAULTS[k],)))) for k in FACTORS)
        object.__setattr__(self, "factors", factors)
        if self.tasks > MAX_TASKS:
            raise InputError("study.samples", (
                f"× level combinations must be <= {MAX_TASKS}, "
                f"got {self.samples} × {len(self.combos())} = {self.tasks}"))

    def levels(self, factor: str) -> tuple:
        """The levels of one factor."""
        return dict(self.factors)[factor]

    def combos(self) -> list[dict[str, float | str]]:
        """Every level combination, crossed, in a fixed order (the first factor slowest)."""
        names = [k for k, _ in self.factors]
        return [dict(zip(names, c)) for c in itertools.product(*(v for _, v in self.factors))]

    @property
    def tasks(self) -> int:
        """Samples × level combinations: the study's tasks."""
        return self.samples * math.prod(len(v) for _, v in self.factors)

    def to_dict(self) -> dict:
        """The spec's TOML structure as a dict (what :func:`from_dict` reads, DIR stores)."""
        return {"study": {"generators": list(self.generators), "samples": self.samples,
                          "hits": self.hits},
                "factors": {k: list(v) for k, v in self.factors}}

    def growth_problem(self, old: StudySpec) -> str | None:
        """None if this spec *extends* ``old`` — the same generators (in order) and hits, at
        least as many samples, every factor's old levels among its levels — else what else
        it changes (a short phrase). An extension runs every task of ``old`` and more: a
        study folder may grow into it (:func:`eomotion.study.runner.prepare`)."""
        if not isinstance(old, StudySpec):
            raise InputTypeError("old", f"must be a StudySpec, got {type(old).__name__}")
        if self.generators != old.generators:
            return f"generators {list(old.generators)} -> {list(self.generators)}"
        if self.hits != old.hits:
            return f"hits {old.hits} -> {self.hits}"
        if self.samples < old.samples:
            return f"samples {old.samples} -> {self.samples} (fewer)"
        for name, levels in old.factors:
            gone = [v for v in levels if v not in self.levels(name)]
            if gone:
                return f"factors.{name} drops {gone}"
        return None

    def to_toml(self) -> str:
        """The spec as TOML text: the text it was read from, else its :meth:`to_dict` written
        as TOML (which :func:`parse` reads back to an equal spec)."""
        if self.text is not None:
            return self.text
        lines = []
        for table, values in self.to_dict().items():
            lines += [f"[{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in values.items()]
            lines.append("")
        return "\n".join(lines)

    def digest(self) -> str:
        """SHA-256 of the canonical JSON form (identifies the study's results) [hex]."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def from_dict(data: object, source: str = "spec") -> StudySpec:
    """A spec from its ``{"study": {...}, "factors": {...}}`` form (the TOML's tables)."""
    if not isinstance(data, dict):
        raise InputTypeError(source, f"must be a table, got {type(data).__name__}")
    extra = [k for k in data if k not in ("study", "factors")]
    if extra:
        raise InputError(source, f": unknown table {extra[0]!r} (allowed: study, factors)")
    study = data.get("study")
    if not isinstance(study, dict):
        raise InputError(source, ": [study] table missing (generators, samples, hits)")
    factors = data.get("factors", {})
    extra = [k for k in study if k not in ("generators", "samples", "hits")]
    if extra:
        raise InputError(source, f": unknown key study.{extra[0]} (allowed: generators, "
                                 f"samples, hits)")
    for key in ("generators", "samples"):
        if key not in study:
            raise InputError(source, f": study.{key} missing")
    if not isinstance(factors, dict):
        raise InputTypeError("factors", f"must be a table of lists, got {type(factors).__name__}")
    for k in factors:
        if k not in FACTORS:
            raise InputError(source, f": unknown factor factors.{k} (allowed: "
                                     f"{', '.join(FACTORS)})")
    gens = study["generators"]
    if isinstance(gens, list):
        gens = tuple(g.upper() if isinstance(g, str) else g for g in gens)
    return StudySpec(generators=gens, samples=study["samples"], hits=study.get("hits", 84),
                     factors=tuple((k, factors[k]) for k in FACTORS if k in factors))


def parse(text: str, source: str = "spec") -> StudySpec:
    """A spec from TOML text; a syntax error names the line."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, f": not valid TOML ({exc})") from None
    return replace(from_dict(data, source), text=text)


def _toml_value(value: object) -> str:
    """A TOML value of a spec: an integer, a float, a string or a list of them."""
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string (JSON's escapes are TOML's)
    return repr(value)  # int or finite float (the ranges exclude inf and nan)


def load(path: str | os.PathLike) -> StudySpec:
    """A spec from a TOML file."""
    from eomotion.core._io import read_input_text

    # only a regular file under the size cap (never a device, a FIFO or a folder)
    return parse(read_input_text(path, "spec"), f"spec {os.fspath(path)!r}")


def _integer(key: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputTypeError(key, f"must be an integer in [{lo}, {hi}], got "
                                  f"{type(value).__name__} {value!r}")
    if not lo <= value <= hi:
        raise InputError(key, f"must be an integer in [{lo}, {hi}], got {value!r}")
    return value


def _levels(key: str, levels: object) -> tuple:
    name = f"factors.{key}"
    if isinstance(levels, (str, bytes)) or not isinstance(levels, (list, tuple)) or not levels:
        raise InputTypeError(name, f"must be a non-empty list of levels, got {levels!r}")
    out: list = []
    for v in levels:
        if key == "vision":
            if not isinstance(v, str) or v not in REGIMES:
                raise InputError(name, f"levels must be of {', '.join(REGIMES)}, got {v!r}")
            out.append(v)
            continue
        lo, hi, unit = RANGES[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputTypeError(name, f"levels must be numbers, got {type(v).__name__} {v!r}")
        if not lo <= v <= hi:  # NaN fails too
            raise InputError(name, f"levels must be in [{lo:g}, {hi:g}]"
                                   f"{' ' + unit if unit else ''}, got {v!r}")
        out.append(float(v))
    if len(set(out)) != len(out):
        raise InputError(name, f"must list each level once, got {list(levels)!r}")
    return tuple(out)
