"""Throughput of a study on Dask: 1 and 2 local workers, the Dask overhead, resume.

    python bench/bench_study.py [--samples N] [--hits H] [--repeat R] [--out PATH [--force]]

A small study (4 generators, ``--samples`` rallies of ``--hits`` hits, one level combination,
so every task has its own scenario) is run

- serially in this process (``run_task`` then ``write_part`` per task: the same work without
  Dask);
- on a ``LocalCluster`` of 1 and of 2 worker processes, started beforehand (start-up is
  reported apart, not in the rate); every process is warmed first (imports, generator set-up:
  one 1-hit task), the serial one too;
- interrupted at half (``limit``) and resumed, with 2 workers through ``run_study`` (start-up
  included in both halves, as a user sees it).

Prints the medians of ``--repeat`` runs and the ratios: 2 workers over 1 (target >= 1.8), the
overhead of 1 worker over serial (target <= 10 %), the resume's second half over a whole run
(about 0.5).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from _common import add_out_options, begin, finish, median
from eomotion.study import runner
from eomotion.study.spec import StudySpec
from eomotion.study.task import run_task, scenario


def _spec(samples: int, hits: int) -> StudySpec:
    return StudySpec(generators=("EOMPC", "PEOS", "TOMPC", "PTOS"), samples=samples, hits=hits)


def _warm() -> None:
    """Imports and first-call set-up of every generator, as a worker's first task pays them."""
    run_task(_spec(1, 1), 0, 0)
    scenario.cache_clear()


def _serial(spec: StudySpec, folder: Path) -> float:
    _warm()
    runner.prepare(spec, folder)
    t0 = time.perf_counter()
    for s in range(spec.samples):
        runner.write_part(folder, s, 0, run_task(spec, s, 0))
    return time.perf_counter() - t0


def _on_cluster(spec: StudySpec, folder: Path, workers: int) -> tuple[float, float]:
    from distributed import Client

    t0 = time.perf_counter()
    with runner.local_cluster(workers) as cluster, Client(cluster) as client:
        client.wait_for_workers(workers)
        start = time.perf_counter() - t0
        client.run(_warm)  # the same warm start as the serial run
        runner.prepare(spec, folder)
        t1 = time.perf_counter()
        n = runner.execute(client, spec, folder, runner.pending_tasks(spec, set()))
        elapsed = time.perf_counter() - t1
    assert n == spec.tasks
    return elapsed, start


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=16, help="tasks of the study (16)")
    ap.add_argument("--hits", type=int, default=12, help="hits per rally (12)")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each (1)")
    add_out_options(ap)
    run = begin(ap, argv)
    spec = _spec(run.args.samples, run.args.hits)
    tmp = Path(tempfile.mkdtemp(prefix="bench-study-"))
    serial, one, two, starts, whole, halves = [], [], [], [], [], []
    try:
        for i in range(run.args.repeat):
            serial.append(_serial(spec, tmp / f"serial{i}"))
            t1, s1 = _on_cluster(spec, tmp / f"one{i}", 1)
            t2, s2 = _on_cluster(spec, tmp / f"two{i}", 2)
            one.append(t1)
            two.append(t2)
            starts += [s1, s2]
            w = runner.run_study(spec, tmp / f"whole{i}", workers=2, progress=False)
            whole.append(w.wall_s)
            a = runner.run_study(spec, tmp / f"resume{i}", workers=2, progress=False,
                                 limit=spec.tasks // 2)
            b = runner.run_study(spec, tmp / f"resume{i}", workers=2, progress=False)
            assert a.done + b.done == spec.tasks and b.skipped == a.done
            halves.append((a.wall_s, b.wall_s))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    n = spec.tasks
    ser, t1, t2 = median(serial), median(one), median(two)
    first, second = median([h[0] for h in halves]), median([h[1] for h in halves])
    results = {
        "tasks": n, "serial_s": serial, "one_worker_s": one, "two_workers_s": two,
        "cluster_start_s": starts, "whole_run_s": whole, "resume_halves_s": halves,
        "tasks_per_s": {"serial": n / ser, "one_worker": n / t1, "two_workers": n / t2},
        "ratio_two_over_one": t1 / t2, "dask_overhead": t1 / ser - 1,
        "resume_second_half_over_whole": second / median(whole)}
    finish(run, "bench_study.py", {"spec": spec.to_dict()}, results)
    print(f"study of {n} tasks (4 generators, {spec.hits} hits each), median of "
          f"{run.args.repeat}")
    print(f"  serial, one process       {ser:7.2f} s  {n / ser:6.3f} tasks/s")
    print(f"  LocalCluster, 1 worker    {t1:7.2f} s  {n / t1:6.3f} tasks/s  "
          f"overhead {100 * (t1 / ser - 1):+.1f} % (target <= 10 %)")
    print(f"  LocalCluster, 2 workers   {t2:7.2f} s  {n / t2:6.3f} tasks/s  "
          f"{t1 / t2:.2f}x of 1 worker (target >= 1.8)")
    print(f"  cluster start-up          {median(starts):7.2f} s (not in the rates)")
    print(f"  run_study, 2 workers      {median(whole):7.2f} s whole; interrupted at half "
          f"{first:.2f} s, resumed {second:.2f} s = {second / median(whole):.2f} of the whole")


if __name__ == "__main__":
    main()
