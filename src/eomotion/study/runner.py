"""Run a study on Dask and store its results as they come; resume what is left.

Layout of a study folder ``DIR``:

- ``spec.json`` — the spec (its canonical form and digest) and the numbering of its level
  combinations (``combos``, in the order they were added): a rerun with the same spec
  resumes, a spec that extends it (more samples, more levels: :meth:`StudySpec.growth_problem`)
  grows the study — its new combinations numbered after the old, nothing stored is touched —
  and any other change is refused unless ``force``;
- ``spec.toml`` — the spec's text as its user wrote it (the last run's), which the report shows;
- ``results.parquet/`` — a parquet dataset, one part file per task
  (``part-s{sample}-c{combo}.parquet``, ``combo`` the folder's number of the combination),
  each written to a hidden temporary name and renamed into place, so a part is either
  complete or absent; the tasks done are the parts present;
- ``summary.json``, ``report.html`` and the figures (:mod:`eomotion.study.report`).

Tasks run on a ``dask.distributed`` cluster: a :class:`~distributed.LocalCluster` with one
single-threaded worker process per core by default, or an existing scheduler. Results come
back to this process (:func:`~distributed.as_completed`), which alone writes the folder, so
workers need no shared file system. A killed worker's tasks are run again by the scheduler;
a lost scheduler or Ctrl-C stops the run with every finished task on disk.
"""

from __future__ import annotations

import asyncio
import logging
import os
import re
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from eomotion.core._io import dumps_json
from eomotion.core.errors import InputError, InputTypeError
from eomotion.study import require
from eomotion.study.spec import FACTORS, StudySpec, from_dict
from eomotion.study.task import COLUMNS, run_task, scenario

if TYPE_CHECKING:
    import pyarrow as pa
    from distributed import Client, LocalCluster

require()  # Dask and pyarrow come with the extra eomotion[study]: say so, in one line

RESULTS = "results.parquet"
SPEC_FILE = "spec.json"
SPEC_TEXT = "spec.toml"
"""The spec as its user wrote it (:attr:`StudySpec.text`), shown by the report; the spec that
identifies the results is :data:`SPEC_FILE`'s."""
_PART = re.compile(r"part-s(\d{6})-c(\d{5})\.parquet")
_TMP = re.compile(r"\.part-s\d{6}-c\d{5}\.parquet\.[0-9a-f]+\.tmp")
MAX_WORKERS = 4 * (os.cpu_count() or 1)
"""Most local worker processes [-]: four per core."""
OUTPUTS = ("summary.json", "report.html", "energy.png", "saving.png", "misses_vision.png",
           "run.json")
"""The files a study writes besides ``spec.json`` and the parts (``force`` removes only these)."""


@dataclass(frozen=True)
class StudyRun:
    """What one run of a study did.

    Attributes
    ----------
    folder : Path
    total, skipped, done : int
        Tasks of the study, found done before this run, completed by this run.
    wall_s : float
        Wall time of this run, cluster start-up included [s].
    workers : int
        Workers the cluster had when the run started.
    """

    folder: Path
    total: int
    skipped: int
    done: int
    wall_s: float
    workers: int


def part_name(sample: int, combo: int) -> str:
    """The part file of a task."""
    return f"part-s{sample:06d}-c{combo:05d}.parquet"


def schema() -> pa.Schema:
    """The results' pyarrow schema (:data:`eomotion.study.task.COLUMNS`)."""
    import pyarrow as pa

    types = {"int64": pa.int64(), "float64": pa.float64(), "string": pa.string()}
    return pa.schema([(name, types[t]) for name, t in COLUMNS])


def prepare(spec: StudySpec, out: str | os.PathLike, *, force: bool = False) -> Path:
    """Make ``out`` the folder of ``spec``: new, resumed (same spec), grown (a spec that
    extends the stored one) or, with ``force``, reset.

    Growing rewrites ``spec.json`` only (atomically): the stored combinations keep their
    numbers, the new ones are numbered after them, the parts stay. A folder holding the
    results of a spec this one does not extend is refused unless ``force``; then only what
    a study writes (``spec.json``, the parts, :data:`OUTPUTS`) is removed. A non-empty folder
    that is no study is refused (even with ``force``: its files are not ours to mix with).
    """
    if not isinstance(spec, StudySpec):
        raise InputTypeError("spec", f"must be a StudySpec, got {type(spec).__name__}")
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise InputError("out", message=f"--out {str(out)!r} is a file, expected a folder")
    cwd = Path.cwd().resolve()
    if p.resolve() == cwd or p.resolve() in cwd.parents:
        raise InputError("out", message=(
            f"--out {str(out)!r} is the current folder or holds it; name a folder "
            f"for the study"))
    stored = p / SPEC_FILE
    if stored.is_file():
        old = read_spec(p)
        if old.digest() == spec.digest():
            (p / RESULTS).mkdir(exist_ok=True)
            _write_spec_text(p, spec)
            return p
        why = spec.growth_problem(old)
        if why is None:  # grows: the stored combinations keep their numbers
            table = read_combos(p)
            table += [c for c in spec.combos() if c not in table]
            _write_spec(p, spec, table)
            _write_spec_text(p, spec)
            (p / RESULTS).mkdir(exist_ok=True)
            return p
        if not force:
            raise InputError("out", message=(
                f"--out {str(out)!r} holds the results of another spec ({why}; "
                f"only more samples or more levels extend a study); refusing to "
                f"mix or overwrite them (use --force to replace them, or a new "
                f"folder)"))
        _remove_ours(p)
    elif p.is_dir() and any(p.iterdir()):
        raise InputError("out", message=(
            f"--out {str(out)!r} is not empty and holds no study (no {SPEC_FILE});"
            f" name a new or empty folder"))
    (p / RESULTS).mkdir(parents=True, exist_ok=True)
    _write_spec(p, spec, spec.combos())
    _write_spec_text(p, spec)
    return p


def _write_spec(folder: Path, spec: StudySpec, table: list[dict]) -> None:
    _write_atomic(folder / SPEC_FILE, (dumps_json(
        {"spec": spec.to_dict(), "digest": spec.digest(), "combos": table},
        indent=2) + "\n").encode())


def read_combos(folder: str | os.PathLike) -> list[dict[str, float | str]]:
    """The folder's numbering of the spec's level combinations: entry ``c`` is combination
    ``c`` of the part names and the ``combo`` column. A study that never grew numbers them
    as :meth:`StudySpec.combos` (so does a ``spec.json`` written before studies could grow,
    which has no ``combos``); a grown one lists its new combinations after the old."""
    spec = read_spec(folder)
    data = _read_spec_file(folder)
    table = data.get("combos")
    if table is None:
        return spec.combos()
    want = spec.combos()
    if not isinstance(table, list) or len(table) != len(want) or \
            any(not isinstance(c, dict) or set(c) != set(want[0]) for c in table) or \
            any(c not in table for c in want):
        raise InputError("folder", message=(
            f"{str(Path(folder) / SPEC_FILE)!r}: its combos are not the level "
            f"combinations of its spec"))
    return [{k: c[k] for k in want[0]} for c in table]


def _write_spec_text(folder: Path, spec: StudySpec) -> None:
    """Store the spec's TOML text (:data:`SPEC_TEXT`): the text of this run's spec file; a spec
    built in code is written as TOML unless the folder holds a text already."""
    if spec.text is not None or not (folder / SPEC_TEXT).is_file():
        _write_atomic(folder / SPEC_TEXT, spec.to_toml().encode())


def read_spec(folder: str | os.PathLike) -> StudySpec:
    """The spec stored in a study folder."""
    data = _read_spec_file(folder)
    return from_dict(data["spec"], str(Path(folder) / SPEC_FILE))


def _read_spec_file(folder: str | os.PathLike) -> dict:
    import json

    from eomotion.core._io import read_input_text

    path = Path(folder) / SPEC_FILE
    if not path.exists():
        raise InputError("folder", message=(
            f"{str(folder)!r} is not a study folder (no {SPEC_FILE})"))
    try:  # only a regular file under the size cap (never a device, a FIFO or a folder)
        data = json.loads(read_input_text(path, "study record"))
    except json.JSONDecodeError as exc:
        raise InputError("folder", message=f"{str(path)!r} is not valid JSON ({exc})") from None
    if not isinstance(data, dict) or "spec" not in data:
        raise InputError("folder", message=f"{str(path)!r} holds no spec")
    return data


def done_tasks(folder: str | os.PathLike) -> set[tuple[int, int]]:
    """``(sample, combo)`` of every part present (it only reads: a run may be writing)."""
    res = Path(folder) / RESULTS
    done: set[tuple[int, int]] = set()
    if not res.is_dir():
        return done
    for f in res.iterdir():
        m = _PART.fullmatch(f.name)
        if m:
            done.add((int(m.group(1)), int(m.group(2))))
    return done


def _remove_leftovers(folder: Path) -> None:
    """Remove the temporary parts of an interrupted write (ours), before a run writes anew.

    Only a run does this, at its start: a reader (``done_tasks``, a report) must not, since a
    run may be writing one at that moment (found when a test polled a running study)."""
    res = folder / RESULTS
    if res.is_dir():
        for f in res.iterdir():
            if _TMP.fullmatch(f.name):
                f.unlink(missing_ok=True)


def write_part(folder: str | os.PathLike, sample: int, combo: int, rows: list[dict]) -> Path:
    """Write one task's records as a part file, atomically (temporary name, then rename)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pylist(rows, schema=schema())
    path = Path(folder) / RESULTS / part_name(sample, combo)
    tmp = path.with_name(f".{path.name}.{os.urandom(4).hex()}.tmp")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def load_results(folder: str | os.PathLike) -> pa.Table:
    """The stored results as one pyarrow Table, sorted by sample, the spec's order of the
    level combinations (:meth:`StudySpec.combos`) and its generator order."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    spec = read_spec(folder)
    res = Path(folder) / RESULTS
    parts = sorted(f for f in res.iterdir() if _PART.fullmatch(f.name)) if res.is_dir() else []
    if not parts:
        return schema().empty_table()
    table = pa.concat_tables([pq.read_table(f, schema=schema()) for f in parts])
    order = {g: i for i, g in enumerate(spec.generators)}
    gen_idx = pa.array([order.get(g, len(order)) for g in table.column("generator").to_pylist()])
    # the spec's order of the combinations, not the folder's numbers: a grown study lists
    # its rows as a study run at once with its spec
    place = {tuple(c.values()): i for i, c in enumerate(spec.combos())}
    levels = zip(*(table.column(f).to_pylist() for f in FACTORS))
    combo_idx = pa.array([place.get(tuple(v), len(place)) for v in levels])
    idx = pc.sort_indices(table.append_column("_g", gen_idx).append_column("_c", combo_idx),
                          sort_keys=[("sample", "ascending"), ("_c", "ascending"),
                                     ("_g", "ascending")])
    return table.take(idx)


def pending_tasks(spec: StudySpec, done: Iterable[tuple[int, int]],
                  combos: list[dict[str, float | str]] | None = None) -> list[tuple[int, int]]:
    """Tasks not yet done, in submission order: by sample, tasks sharing a scenario together.

    ``combos`` is the folder's numbering of the combinations (:func:`read_combos`); default
    the spec's own.
    """
    done = set(done)
    combos = spec.combos() if combos is None else combos
    vision = list(spec.levels("vision"))
    todo = [(s, c) for s in range(spec.samples) for c in range(len(combos))
            if (s, c) not in done]
    return sorted(todo, key=lambda t: (t[0], vision.index(combos[t[1]]["vision"]), t[1]))


def local_cluster(workers: int) -> LocalCluster:
    """A ``LocalCluster`` of ``workers`` single-threaded processes on free ports, quiet."""
    from distributed import LocalCluster

    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                        dashboard_address=":0", scheduler_port=0, silence_logs=logging.ERROR)


def run_study(spec: StudySpec, out: str | os.PathLike, *, scheduler: str | None = None,
              workers: int | None = None, force: bool = False, progress: bool = True,
              limit: int | None = None) -> StudyRun:
    """Run the study's tasks that are not done yet and store each as it completes.

    Parameters
    ----------
    spec : StudySpec
    out : path
        The study folder (:func:`prepare`).
    scheduler : str or None
        Address of an existing Dask scheduler (``tcp://HOST:PORT``); None starts a local
        cluster.
    workers : int or None
        Local worker processes, in [1, 4·cores]; default one per core. Not with ``scheduler``.
    force : bool
        Replace the results of another spec in ``out``.
    progress : bool
        Show a progress bar on stderr (tasks done, rate, time left).
    limit : int or None
        Stop after this many tasks of this run (a partial run; the rest resumes later).
    """
    from distributed import Client
    from tqdm import tqdm

    _check_run_arguments(scheduler, workers, limit)
    folder = prepare(spec, out, force=force)
    _remove_leftovers(folder)
    t_start = time.perf_counter()
    done = done_tasks(folder)
    todo = pending_tasks(spec, done, read_combos(folder))
    if limit is not None:
        todo = todo[:limit]
    cluster = None
    client = None
    n_done = 0
    # distributed's client logs a lost scheduler as a traceback on stderr while it tries to
    # reconnect; the study says what happened in one line instead (and how to resume)
    quiet = [logging.getLogger("distributed.client")]  # the reconnection's tracebacks
    levels = [q.level for q in quiet]
    for q in quiet:
        q.setLevel(logging.CRITICAL)
    bar = tqdm(total=spec.tasks, initial=len(done), unit="task", desc="study",
               file=sys.stderr, disable=None if progress else True, dynamic_ncols=True)
    try:
        if todo:
            cluster, client = _connect(Client, scheduler, workers)
        n_workers = 0 if client is None else \
            len(client.scheduler_info(n_workers=-1)["workers"])
        if client is not None:
            counter = [0]

            def tick(n: int) -> None:
                counter[0] += n
                bar.update(n)

            try:
                n_done = execute(client, spec, folder, todo, tick)
            except (KeyboardInterrupt, RuntimeError):
                raise
            except (Exception, asyncio.CancelledError) as exc:  # the cluster, not a task
                raise RuntimeError(
                    f"the Dask cluster failed ({type(exc).__name__}: {exc}); {counter[0]} "
                    f"tasks of this run are stored in {str(folder)!r}: rerun the same "
                    f"command to resume") from None
    finally:
        bar.close()
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
        for q, lv in zip(quiet, levels):
            q.setLevel(lv)
    return StudyRun(folder, spec.tasks, len(done), n_done, time.perf_counter() - t_start,
                    n_workers)


def _check_run_arguments(scheduler: str | None, workers: int | None, limit: int | None
                         ) -> None:
    """The checks of :func:`run_study`'s ``scheduler``, ``workers`` and ``limit``."""
    if scheduler is not None:
        if not isinstance(scheduler, str) or not re.fullmatch(r"(tcp|tls|inproc)://\S+",
                                                               scheduler):
            raise InputError("scheduler", f"must be an address like tcp://HOST:PORT, got "
                             f"{scheduler!r}")
        if workers is not None:
            raise InputError("workers", "must be None with a scheduler (the cluster has its own)")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or not 1 <= workers <= MAX_WORKERS):
        raise InputError("workers", f"must be an integer in [1, {MAX_WORKERS}], got {workers!r}")
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int)
                              or limit < 0):
        raise InputError("limit", f"must be an integer >= 0, got {limit!r}")


def _connect(client_type: Any, scheduler: str | None, workers: int | None
             ) -> tuple[Any, Any]:
    """``(cluster, client)``: a local cluster of ``workers`` processes (default one per core)
    and its client, or a client of the scheduler at ``scheduler`` (cluster None)."""
    if scheduler is None:
        cluster = local_cluster(workers or (os.cpu_count() or 1))
        return cluster, client_type(cluster)
    try:
        return None, client_type(scheduler, timeout=10)
    except OSError as exc:
        raise OSError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None


def execute(client: Client, spec: StudySpec, folder: Path, todo: list[tuple[int, int]],
            tick: Callable[[int], object] | None = None) -> int:
    """Run ``todo`` on a connected Dask ``client``, writing each part as it completes.

    Returns the tasks completed. A failing task cancels the rest and raises
    ``RuntimeError`` naming it; ``tick(1)`` is called per completed task.
    """
    from distributed import as_completed

    n_done = 0
    key = spec.digest()[:16]
    combos = read_combos(folder)
    # the tasks of a sample that share a scenario depend on one scenario task: Dask runs
    # them where it is (and recomputes it if that worker dies)
    scenarios: dict[tuple[int, str], object] = {}
    futures = []
    for s, c in todo:
        vis = str(combos[c]["vision"])
        if (s, vis) not in scenarios:
            scenarios[s, vis] = client.submit(scenario, s, spec.hits, vis, retries=1,
                                              key=f"eomotion-scenario-{spec.hits}-{vis}-{s}")
        futures.append(client.submit(run_task, spec, s, c, scenarios[s, vis],
                                     levels=combos[c], key=f"eomotion-study-{key}-{s}-{c}",
                                     retries=1))
    del scenarios  # released by the scheduler once their tasks are done
    for fut in as_completed(futures):
        s, c = (int(x) for x in str(fut.key).rsplit("-", 2)[1:])
        if fut.status == "error":
            err = fut.exception()
            for other in futures:
                other.cancel()
            raise RuntimeError(f"task sample {s} combo {c} failed: {type(err).__name__}: "
                               f"{err}")
        write_part(folder, s, c, fut.result())
        fut.release()
        n_done += 1
        if tick is not None:
            tick(1)
    return n_done


def _remove_ours(folder: Path) -> None:
    """Remove what a study wrote into ``folder`` (and nothing else)."""
    res = folder / RESULTS
    if res.is_dir():
        for f in res.iterdir():
            if _PART.fullmatch(f.name) or _TMP.fullmatch(f.name):
                f.unlink()
    for name in (*OUTPUTS, SPEC_FILE, SPEC_TEXT):
        (folder / name).unlink(missing_ok=True)


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.urandom(4).hex()}.tmp")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
