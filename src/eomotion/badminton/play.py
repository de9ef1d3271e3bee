"""Run a rally for several generators in parallel processes and persist the results.

Run → persist → report: :func:`play` computes, :func:`write_results` writes the per-hit CSV,
the JSON summary and the curves into a new folder (atomically: a temporary folder renamed
into place), and :mod:`eomotion.viz.rally_report` draws and writes the HTML from those files only.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from eomotion.badminton.rally import (
    MISS_TOL,
    GeneratorRun,
    Hit,
    RallySettings,
    RunSettings,
    bound_run,
    make_scenario,
    run_generator,
)
from eomotion.badminton.table3 import ORACLE, SCENARIOS, oracle_base, summary
from eomotion.core import _checks
from eomotion.core._io import dumps_json, write_atomic
from eomotion.core.errors import InputError, InputTypeError
from eomotion.generators.registry import GeneratorSpec, has_argument, plain_names

if TYPE_CHECKING:
    from queue import Queue

    from eomotion.core.drift import Drift
    from eomotion.core.power import PowerModel
    from eomotion.generators.base import Generator
    from eomotion.generators.peos.tables import PEOSTables
    from eomotion.power.adaptive import MeteredEstimate

MAX_WORKERS = 4 * (os.cpu_count() or 1)
"""Most worker processes a rally starts [-]: four per core."""
PAPER_GENERATORS = ("EOMPC", "PEOS", "TOMPC", "PTOS")
"""The paper's four, in its Table 3 order."""
SCENARIO_ONLY = ("PEOS-PAPER",)
"""Generators a rally plays only when asked (by ``generators`` or a scenario): the published
PEOS is the ``paper`` scenario's."""


def generator_names() -> tuple[str, ...]:
    """Every generator the rally can play by its name: the paper's four, then the registry's
    others (the Ruckig peers, the published PEOS, and any a package registers). Each also
    plays as its oracle row, ``NAME-ORACLE`` (:func:`~eomotion.badminton.table3.oracle_base`)."""
    return PAPER_GENERATORS + tuple(
        n.upper() for n in plain_names() if n.upper() not in PAPER_GENERATORS)


def default_generators(scenario: str = "default") -> tuple[str, ...]:
    """What a rally plays unless told: the ``paper`` scenario's four, or (``default``) every
    rally name but :data:`SCENARIO_ONLY`."""
    from eomotion.badminton.table3 import scenario as scenario_of

    if scenario_of(scenario).name != "default":
        return SCENARIOS[scenario].generators
    return tuple(n for n in generator_names() if n not in SCENARIO_ONLY)


def known_generator(name: object) -> bool:
    """Whether the rally can play ``name``: a rally name, its ``-ORACLE`` row, or
    ``compiled:DIR``."""
    if not isinstance(name, str):
        return False
    base = oracle_base(name)
    return (base if base is not None else name) in generator_names() or has_argument(name)


def __getattr__(name: str) -> object:
    if name == "GENERATOR_NAMES":  # the registry's names of the moment
        return generator_names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class RallyResult:
    """A played rally: the scenario, every generator's run, the JSON summary."""

    settings: RallySettings
    hits: list[Hit]
    runs: dict[str, GeneratorRun]
    summary: dict
    zoom_hit: int
    run_time_s: float


def choose_zoom_hit(hits: list[Hit]) -> int:
    """A representative hit for the zoom figures: long enough to see, wide enough to matter."""
    for h in hits:
        if h.t_hit - h.est_t[0] >= 0.8 and abs(h.y_true) >= 0.8:
            return h.index
    return hits[0].index


_QUEUE: Queue[int] | None = None


def _init_worker(queue: Queue[int]) -> None:
    global _QUEUE
    _QUEUE = queue


def _tick() -> None:
    if _QUEUE is not None:
        _QUEUE.put(1)


RALLY_METER_LAG, RALLY_METER_RESOLUTION = 0.005, 1.0
"""The drive's meter that adaptive EOMPC reads in the rally: a 5 ms first-order lag and 1 W
resolution on top of ``simlog.Meter``'s defaults (5 W noise, 1 N Coulomb friction)."""


def rally_drift(spec: str | None, hits: Sequence[Hit]) -> Drift | None:
    """The :class:`~eomotion.core.drift.Drift` of ``spec`` over the whole rally, or None."""
    from eomotion.core.drift import Drift

    if spec is None:
        return None
    return Drift.parse(spec, hits[-1].t_next if hits else 1.0)


def adaptive_source(power: PowerModel, drift: Drift | None, seed: int) -> MeteredEstimate:
    """The model source of adaptive EOMPC in the rally: the meter read into the estimator."""
    from eomotion.power.adaptive import MeteredEstimate
    from eomotion.power.meter import Meter

    return MeteredEstimate(power, meter=Meter(lag=RALLY_METER_LAG,
                                              power_resolution=RALLY_METER_RESOLUTION),
                           drift=drift, rng=seed)


def _run_one(spec: GeneratorSpec, hits: list[Hit], settings: RallySettings,
             power: PowerModel | None, zoom_hit: int, drift_spec: str | None = None,
             adapt: bool = False, oracle: bool = False) -> GeneratorRun:
    from eomotion.core.power import PowerModel

    drift = rally_drift(drift_spec, hits)
    make = observer = None
    if adapt and spec.info.adapts:
        observer = adaptive_source(power or PowerModel.table1(), drift, settings.seed)
        source = observer
        spec = spec.with_defaults(power=power)  # the objective: the meter's by default

        def make() -> Generator:  # the model source is a live object: built here, not in the spec
            return spec.build(adapt=source)

    run = run_generator(spec, hits, settings, RunSettings(
        power=power if power is not None else PowerModel.table1(), drift=drift,
        zoom_hit=zoom_hit, oracle=oracle), make=make, observer=observer, progress=_tick)
    if oracle:
        run = dataclasses.replace(run, name=run.name + ORACLE)
    if observer is None:
        return run
    return dataclasses.replace(run, estimate=final_estimate(observer))


def rally_spec(name: str, *, power: PowerModel | None = None,
               tables: PEOSTables | None = None, jmax: float = math.inf) -> GeneratorSpec:
    """The spec of the rally's generator ``name`` (a rally name or ``compiled:DIR``; an
    oracle row's is its generator's): its options taken from the rally's
    (:meth:`GeneratorSpec.with_defaults`: EOMPC's objective, PEOS's tables); a finite ``jmax``
    makes the axis of a peer that plans on jerk-limited models jerk-limited (:func:`play`)."""
    from eomotion.core.models import AxisModel

    base = oracle_base(name)
    if base is not None:
        return rally_spec(base, power=power, tables=tables, jmax=jmax)
    spec = GeneratorSpec(name if has_argument(name) else name.lower())
    if math.isfinite(jmax) and name not in PAPER_GENERATORS and \
            spec.info.plans_on("jerk_limited") and spec.axis.is_rigid:
        ax = spec.axis
        spec = spec.replace(AxisModel.jerk_limited(ax.amax, ax.vmax, ax.ymax, jmax))
    return spec.with_defaults(power=power, tables=tables)


def final_estimate(source: MeteredEstimate) -> dict[str, dict[str, float]]:
    """An adaptive source's estimate now, its one-sigma deviation and the meter's truth, each
    ``{c0 … c3}`` (:attr:`GeneratorRun.estimate`)."""
    est, true = source.model(), source.true_model()
    names = ("c0", "c1", "c2", "c3")
    std = source.estimator.std()
    return {"estimate": {c: getattr(est, c) for c in names},
            "estimate_std": {c: float(std[c]) for c in names},
            "true_model_end": {c: getattr(true, c) for c in names}}


def check_play_arguments(settings: RallySettings, generators: Sequence[str],
                         tables: PEOSTables | None, power: PowerModel | None,
                         workers: int | None, jmax: float, with_bound: bool) -> list[str]:
    """Check :func:`play`'s arguments before any process starts; return the generator list.

    A wrong type raises ``TypeError`` naming the argument, a bad value ``ValueError``; the
    power model must spend energy (:meth:`PowerModel.check_spends`).
    """
    from eomotion.core.power import PowerModel
    from eomotion.generators.peos.tables import PEOSTables

    _checks.instance("settings", settings, RallySettings)
    if isinstance(generators, (str, bytes)) or not isinstance(generators, Iterable):
        raise InputTypeError("generators", f"must be a sequence of names, got "
                                           f"{type(generators).__name__} {generators!r}")
    names = list(generators)
    known = generator_names()
    bad = [n for n in names if not known_generator(n)]
    if not names or bad:
        raise InputError("generators", f"must be some of {', '.join(known)}, one of them "
                                       f"with {ORACLE} (its oracle row) or compiled:DIR (an "
                                       f"export built in DIR), got {names!r}")
    if len(set(names)) != len(names):
        raise InputError("generators", f"must name each generator once, got {names!r}")
    _checks.instance("tables", tables, PEOSTables, optional=True)
    _checks.instance("power", power, PowerModel, optional=True)
    if workers is not None:
        # more processes than cores only queue up (and a typo must not start thousands)
        _checks.integer("workers", workers, lo=1, hi=MAX_WORKERS)
    jmax = _checks._real("jmax", jmax)
    if not jmax > 0:
        raise InputError("jmax", f"must be > 0 (or inf) [m/s³], got {jmax!r}")
    _checks.instance("with_bound", with_bound, bool)
    (power or PowerModel.table1()).check_spends(
        "the default power model" if power is None else "power")
    return names


def play(settings: RallySettings, generators: Sequence[str] | None = None, *,
         tables: PEOSTables | None = None, power: PowerModel | None = None,
         workers: int | None = None, jmax: float = math.inf, with_bound: bool = True,
         progress: Callable[[int, int], None] | None = None, drift: str | None = None,
         adapt: bool = False, scenario: str | None = None) -> RallyResult:
    """Draw the scenario and play it with each generator, in parallel processes.

    ``drift`` (``"c3=+50%,c1=+20%"``, :meth:`eomotion.core.drift.Drift.parse`) makes the plant's
    power model drift linearly over the rally; every energy, the bound's too, is metered with
    the drifting model. ``adapt`` runs EOMPC with an online estimate of its model from the
    drive's meter (:func:`adaptive_source`).

    A generator ``compiled:DIR`` plays the built C of the export in DIR
    (:class:`eomotion.export.Compiled`, everything fixed in its export: its axis, EOMPC's
    power model, PEOS's tables), under its label (``EOMPC-C``; ``EOMPC-C32`` in single
    precision).

    With ``with_bound`` the ``BOUND`` row, a lower bound of every generator's loss in the
    windows it makes the hit, is added
    (:func:`~eomotion.badminton.rally.bound_run`).

    A generator ``NAME-ORACLE`` plays ``NAME`` told the final interception reference and the
    true hit time from each hit's first estimate on (:meth:`Hit.oracle`); beside ``NAME`` and
    the bound it splits NAME's loss above the bound (:func:`~eomotion.badminton.table3.summary`).

    ``scenario`` (a key of :data:`~eomotion.badminton.table3.SCENARIOS`) is the named rally
    played: ``settings.vision`` must be its regime; ``generators`` then defaults to its four,
    and the summary records it. ``generators`` defaults to :func:`default_generators`.
    ``jmax`` (finite) is the jerk limit of
    the axis of the peers (the generators beside the paper's four, which play on the rigid
    axis as in the paper) that plan on a jerk-limited model: they are given
    ``AxisModel.jerk_limited`` with it.

    ``progress(done, total)`` is called in this process as hits complete (scenario flights
    count as one unit each, generator hits as one each). Arguments are checked first
    (:func:`check_play_arguments`).
    """
    import multiprocessing as mp

    _checks.instance("settings", settings, RallySettings)
    if scenario is not None:
        from eomotion.badminton.table3 import scenario as scenario_of

        if scenario_of(scenario).vision != settings.vision:
            raise InputError("scenario", f"{scenario!r} plays vision "
                                         f"{SCENARIOS[scenario].vision!r}, got settings.vision "
                                         f"{settings.vision!r}")
    generators = check_play_arguments(
        settings, default_generators(scenario or "default") if generators is None
        else generators, tables, power, workers, jmax, with_bound)
    # a compiled generator has everything fixed in its export; it plays as its label
    specs = {name: rally_spec(name, power=power, tables=tables, jmax=jmax)
             for name in generators}
    labels = {name: specs[name].label + (ORACLE if oracle_base(name) is not None else "")
              for name in generators}
    if len(set(labels.values())) != len(labels):
        raise InputError("generators", f"must name each generator once, got "
                                       f"{list(labels.values())!r}")
    if drift is not None:
        from eomotion.core.drift import Drift

        Drift.parse(drift, 1.0)  # a bad spec fails here, not in a worker
    _checks.instance("adapt", adapt, bool)
    t_start = time.perf_counter()
    workers = workers or min(os.cpu_count() or 1, max(1, len(generators)))
    total = settings.hits * (1 + len(generators))
    done = 0
    manager = mp.Manager()
    queue = manager.Queue()
    try:
        with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker,
                                 initargs=(queue,)) as pool:
            hits = make_scenario(settings, executor=pool)
            done += settings.hits
            if progress is not None:
                progress(done, total)
            zoom = choose_zoom_hit(hits)
            futures = {pool.submit(_run_one, specs[name], hits, settings, power, zoom, drift,
                                   adapt, oracle_base(name) is not None): labels[name]
                       for name in generators}
            bound = None
            if with_bound:
                bound = bound_run(hits, settings, power=power, drift=rally_drift(drift, hits))
            _wait_all(pool, set(futures), queue, progress, done, total)
            runs = {futures[f]: f.result() for f in futures}
    finally:
        manager.shutdown()
    runs = {labels[name]: runs[labels[name]] for name in generators}
    if bound is not None:
        runs["BOUND"] = bound
    summ = summary(runs, settings, drift=drift, adapt=adapt, power=power, scenario=scenario)
    return RallyResult(settings, hits, runs, summ, zoom, time.perf_counter() - t_start)


def _wait_all(pool: ProcessPoolExecutor, pending: set[Future], queue: Any,
              progress: Callable[[int, int], None] | None, done: int, total: int) -> None:
    """Wait for every future in ``pending``, reporting ``progress`` as the workers' hits come
    in on ``queue`` (``done`` of ``total`` so far); the first failure stops the others at
    once and is raised."""
    while pending:
        finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
        while not queue.empty():
            queue.get_nowait()
            done += 1
        if progress is not None:
            progress(done, total)
        for f in finished:
            exc = f.exception()
            if exc is not None:  # stop the others at once, then re-raise
                for other in pending:
                    other.cancel()
                pool.shutdown(wait=False, cancel_futures=True)
                raise exc


# -- persistence ---------------------------------------------------------------------------

HITS_COLUMNS = ("generator", "hit", "kind", "t_launch_s", "t_first_estimate_s", "t_hit_s",
                "time_to_go_first_s", "y_true_m", "y_final_ref_m", "y_robot_m", "error_ref_m",
                "error_true_m", "missed", "window_energy_kJ", "window_loss_kJ", "window_s",
                "fallback_steps", "late_steps", "limit_violations", "settled")


def new_output_folder(base: str | os.PathLike = "eomotion-out") -> Path:
    """A folder name that does not exist yet: ``base/rally-YYYYmmdd-HHMMSS[-n]``."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    root = Path(base)
    candidate = root / f"rally-{stamp}"
    n = 1
    while candidate.exists():
        n += 1
        candidate = root / f"rally-{stamp}-{n}"
    return candidate


def check_output_folder(out: str | os.PathLike, *, force: bool) -> Path:
    """Raise unless ``out`` may be written: new, empty, or ``force``; checked before a run."""
    p = Path(out).resolve()
    if p.exists() and not p.is_dir():
        raise InputError("out", f"{str(out)!r} is a file, expected a folder")
    cwd = Path.cwd().resolve()
    if p == cwd or p in cwd.parents:
        raise InputError("out", f"{str(out)!r} is the current folder or holds it; name a folder "
                                f"for the results")
    if p.is_dir() and any(p.iterdir()) and not force:
        raise InputError("out", f"{str(out)!r} is not empty; refusing to overwrite earlier "
                                f"results", allow="force")
    ancestor = p.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir() or not os.access(ancestor, os.W_OK):
        raise InputError("out", message=(
            f"folder {str(ancestor)!r} is not writable: cannot create the output "
            f"folder {str(out)!r}"))
    return p


RALLY_FILES = ("hits.csv", "summary.json", "run.json", "energy.csv", "zoom.csv",
               "zoom_estimates.csv", "energy.png", "errors.png", "zoom_mpc.png",
               "zoom_peos.png", "zoom_ruckig.png", "report.html")
"""Every file a rally writes into its folder: ``force`` replaces or removes these only."""


def write_results(result: RallyResult, out: str | os.PathLike, *, force: bool = False,
                  report: bool = True) -> Path:
    """Write CSV, JSON, curves (and the report) into ``out``, all or nothing.

    Everything is written into a temporary folder first. A new ``out`` is that folder
    renamed into place. An existing one (``force``) keeps every file that is not rally
    output: the rally's own files (:data:`RALLY_FILES`) are replaced one by one, atomically
    (:func:`eomotion.core._io.write_atomic`, through symbolic links), and those this run does not
    write (e.g. a zoom figure of a generator not played) are removed.
    """
    out = check_output_folder(out, force=force)
    existing = out.is_dir()
    try:
        if existing:
            staging = Path(tempfile.mkdtemp(dir=out, prefix=".rally-tmp-"))
        else:
            out.parent.mkdir(parents=True, exist_ok=True)
            staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp-"))
    except OSError as exc:  # name the user's folder, not the temporary one
        raise OSError(exc.errno, f"cannot write the rally into {str(out)!r}: "
                                 f"{exc.strerror or exc}") from None
    try:
        _write_all(result, staging)
        if report:
            from eomotion.viz.rally_report import write_report

            write_report(staging)
        written = sorted(p.name for p in staging.iterdir())
        if not existing:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(staging, 0o777 & ~umask)  # mkdtemp's 0700 would make results private
            staging.rename(out)
            return out
        for name in written:
            write_atomic(out / name, _copier(staging / name), overwrite=True)
        for name in RALLY_FILES:
            stale = out / name
            if name not in written and (stale.is_symlink() or stale.is_file()):
                stale.unlink()
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return out


def _machine() -> dict[str, object]:
    """The machine the step times were taken on (run.json: the report names it)."""
    import platform

    cpu = platform.processor()
    try:  # Linux names the model only here (platform.processor() is often empty)
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            cpu = next((ln.split(":", 1)[1].strip() for ln in fh
                        if ln.startswith("model name")), cpu)
    except OSError:
        pass
    return {"processor": cpu or platform.machine(), "machine": platform.machine(),
            "cores": os.cpu_count(), "python": platform.python_version(),
            "system": platform.system()}


def _copier(src: Path) -> Callable[[str], None]:
    """``write(tmp)`` copying ``src`` into ``tmp``."""
    def write(tmp: str) -> None:
        shutil.copyfile(src, tmp)

    return write


def _write_all(result: RallyResult, folder: Path) -> None:
    by_index = {h.index: h for h in result.hits}
    with open(folder / "hits.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(HITS_COLUMNS)
        for name, run in result.runs.items():
            for r in run.hits:
                h = by_index[r.index]
                w.writerow([name, r.index, h.kind, f"{h.t_launch:.6f}", f"{h.est_t[0]:.6f}",
                            f"{h.t_hit:.6f}", f"{h.t_hit - h.est_t[0]:.6f}", f"{h.y_true:.6f}",
                            f"{h.y_final:.6f}", f"{r.y_robot:.6f}", f"{r.error_ref:.6f}",
                            f"{r.error_true:.6f}", int(r.error_ref > MISS_TOL),
                            f"{r.energy_kJ:.9f}", f"{r.loss_kJ:.9f}", f"{r.window_s:.6f}",
                            r.fallback_steps, r.late_steps, r.limit_violations,
                            int(r.settled)])
    # NaN/Infinity are not JSON: refused with the key named, before anything is installed
    (folder / "summary.json").write_text(dumps_json(result.summary, indent=2) + "\n",
                                         encoding="utf-8")
    from eomotion.core._version import __version__

    (folder / "run.json").write_text(dumps_json(
        {"run_time_s": result.run_time_s, "eomotion": __version__,
         "zoom_hit": result.zoom_hit,
         "step_time_us": {name: {"median": run.step_us[0], "p99": run.step_us[1]}
                          for name, run in result.runs.items() if name != "BOUND"},
         "machine": _machine()},
        indent=2) + "\n", encoding="utf-8")
    with open(folder / "energy.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(("generator", "t_s", "energy_kJ"))
        for name, run in result.runs.items():
            for t, e in zip(run.curve_t, run.curve_e):
                w.writerow([name, f"{t:.4f}", f"{e:.6f}"])
    with open(folder / "zoom.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        keys = ("t", "y", "y_ref", "v", "a", "power", "target")
        w.writerow(("generator",) + tuple(f"{k}" for k in keys))
        for name, run in result.runs.items():
            z = run.zoom
            if not z:
                continue
            for i in range(0, len(z["t"]), 2):
                w.writerow([name] + [f"{float(z[k][i]):.6f}" for k in keys])
    hit = by_index[result.zoom_hit]
    with open(folder / "zoom_estimates.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(("t_s", "y_estimate_m", "time_to_go_estimate_s", "y_true_m", "t_hit_s"))
        for t, y, th in zip(hit.est_t, hit.est_y, hit.est_t_hit):
            w.writerow([f"{t:.4f}", f"{y:.6f}", f"{th - t:.6f}", f"{hit.y_true:.6f}",
                        f"{hit.t_hit:.6f}"])
