"""A/B speed: a baseline source tree against this one, alternately, in one run.

Each measurement runs in a child process with ``PYTHONPATH`` set to one tree's ``src`` (A the
baseline, B this tree), in the order A, B, A, B, … so that a machine's load drifting over the
run weighs on both alike. Cases:

1. the loop step on the rigid axis: PTOS at 1 kHz, a 1 s move (µs per loop step, the
   generator's step included; and the loop alone: the same setpoints replayed);
2. the loop step on a model plant: TOMPC planning on, and driving, the two-mass model;
3. the MPC step: EOMPC on the rigid axis, the median ``step()`` of a 0 → 1 m move in 0.8 s;
4. the wall time of ``eomotion rally --seed 0`` (the command, in its own process).

Cases 1–3 are timed in CPU time of the child (``time.process_time``: on a shared machine the
waits for a core stay out), case 4 in wall time and in CPU time of the command and its worker
processes. Medians over the rounds, and the ratios B/A (below 1: this tree is faster).

    git worktree add ../eomotion-old REV          # the baseline, e.g. the commit before a change
    python bench/bench_ab.py --baseline ../eomotion-old/src [--rounds N] [--rally-rounds N]
                             [--json] [--out PATH [--force]]

``--baseline`` defaults to the environment's ``EOMOTION_BASELINE_SRC``. The child code uses
only the public names both trees have (``eomotion.simulate``, ``eomotion.generators``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
CURRENT_SRC = HERE.parent / "src"
MICRO = ("loop_rigid_us", "loop_rigid_only_us", "loop_model_us", "loop_model_only_us",
         "mpc_step_us")


def _child(repeat: int) -> dict[str, float]:
    """The micro cases in this process (whichever ``eomotion`` ``PYTHONPATH`` gives)."""
    from time import process_time as perf_counter  # CPU time: a loaded machine's waits out

    from eomotion import Axis, AxisModel, Plant, simulate
    from eomotion.generators import EOMPC, PTOS, TOMPC

    class Recorded:
        """A generator that records its setpoints; :meth:`replay` steps them again, so that
        a run of the loop costs the loop alone."""

        def __init__(self, gen: Any) -> None:
            self._gen: Any = gen
            self.sps: list[Any] = []
            self.i = 0
            self.dt, self.axis = gen.dt, gen.axis
            for name in ("setpoint_model", "reference_model"):  # this tree's, the older one's
                if hasattr(gen, name):
                    setattr(self, name, getattr(gen, name))

        def reset(self, y0: float, v0: float = 0.0) -> None:
            self.i = 0
            if self._gen is not None:
                self._gen.reset(y0, v0)

        def step(self, target: float, time_to_go: float | None) -> Any:
            if self._gen is None:
                self.i += 1
                return self.sps[self.i - 1]
            sp = self._gen.step(target, time_to_go)
            self.sps.append(sp)
            return sp

        def replay(self) -> Recorded:
            self._gen = None
            return self

    def loop(make: Any, plant: Any, reps: int) -> tuple[float, float]:
        total, only = [], []
        for i in range(reps + 1):
            rec: Any = Recorded(make())
            t0 = perf_counter()
            tr = simulate(rec, 1.0, duration=1.0, plant=plant)
            wall = perf_counter() - t0
            rec.replay()
            t0 = perf_counter()
            simulate(rec, 1.0, duration=1.0, plant=plant)
            wall_r = perf_counter() - t0
            if i:  # the first is a warm-up
                steps = tr.t.size - 1
                total.append(wall / steps * 1e6)
                only.append(wall_r / steps * 1e6)
        return statistics.median(total), statistics.median(only)

    axis = Axis()
    two = AxisModel.two_mass()
    out: dict[str, float] = {}
    out["loop_rigid_us"], out["loop_rigid_only_us"] = loop(lambda: PTOS(axis), None, repeat)
    out["loop_model_us"], out["loop_model_only_us"] = loop(
        lambda: TOMPC(two), Plant(model=two), max(2, repeat // 4))
    steps = []
    for i in range(max(2, repeat // 4) + 1):
        gen = EOMPC(axis)
        gen.reset(0.0, 0.0)
        for k in range(80):
            t0 = perf_counter()
            gen.step(1.0, 0.8 - k * gen.dt)
            if i:
                steps.append(perf_counter() - t0)
    out["mpc_step_us"] = statistics.median(steps) * 1e6
    return out


def _run_child(src: Path, repeat: int) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=str(src))
    r = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child",
                        "--repeat", str(repeat)], env=env, capture_output=True, text=True,
                       check=False)
    if r.returncode:
        sys.exit(f"bench_ab.py: the child on {src} failed: {r.stderr.strip()[-400:]}")
    return json.loads(r.stdout)


def _rally(src: Path) -> tuple[float, float]:
    """Wall time [s] of ``eomotion rally --seed 0`` and the CPU time [s] of it and its
    workers."""
    env = dict(os.environ, PYTHONPATH=str(src))
    with tempfile.TemporaryDirectory() as tmp:
        cpu0 = _children_cpu()
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "eomotion.cli", "rally", "--seed", "0",
                            "--out", str(Path(tmp) / "rally"), "--json"], env=env,
                           capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t0
        cpu = _children_cpu() - cpu0
    if r.returncode:
        sys.exit(f"bench_ab.py: the rally on {src} failed: {r.stderr.strip()[-400:]}")
    return wall, cpu


def _children_cpu() -> float:
    """User + system CPU time [s] of the finished child processes (and theirs)."""
    import resource

    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _tree(path: str, what: str) -> Path:
    p = Path(path).resolve()
    if not (p / "eomotion" / "__init__.py").is_file():
        sys.exit(f"bench_ab.py: {what} {path!r} is not a source tree (no eomotion/__init__.py)")
    return p


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", metavar="SRC", default=os.environ.get("EOMOTION_BASELINE_SRC"),
                    help="the baseline's src directory (default: $EOMOTION_BASELINE_SRC)")
    ap.add_argument("--rounds", type=int, default=3, help="A,B rounds of the micro cases")
    ap.add_argument("--rally-rounds", type=int, default=2, help="A,B rounds of the rally")
    ap.add_argument("--repeat", type=int, default=12, help="loop runs per child")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--json", action="store_true")
    if "--child" in (sys.argv[1:] if argv is None else argv):
        args, _ = ap.parse_known_args(argv)
        print(json.dumps(_child(args.repeat)))
        return
    from _common import add_out_options, begin, finish, print_json

    add_out_options(ap)
    run = begin(ap, argv)
    args = run.args
    if args.baseline is None:
        ap.error("no baseline: give --baseline SRC or set EOMOTION_BASELINE_SRC")
    if args.rounds < 1 or args.rally_rounds < 0 or args.repeat < 1:
        ap.error("--rounds and --repeat must be >= 1, --rally-rounds >= 0")
    trees = {"A": _tree(args.baseline, "--baseline"), "B": _tree(str(CURRENT_SRC), "this tree")}
    samples: dict[str, dict[str, list[float]]] = {
        t: {k: [] for k in (*MICRO, "rally_s", "rally_cpu_s")} for t in trees}
    for _ in range(args.rounds):
        for t, src in trees.items():
            for k, v in _run_child(src, args.repeat).items():
                samples[t][k].append(v)
    for _ in range(args.rally_rounds):
        for t, src in trees.items():
            wall, cpu = _rally(src)
            samples[t]["rally_s"].append(wall)
            samples[t]["rally_cpu_s"].append(cpu)
    medians = {t: {k: statistics.median(v) for k, v in s.items() if v}
               for t, s in samples.items()}
    ratios = {k: medians["B"][k] / medians["A"][k] for k in medians["B"]}
    results = {"median": medians, "ratio_new_over_baseline": ratios, "samples": samples}
    settings: dict[str, object] = {"baseline_src": str(trees["A"]), "current_src": str(trees["B"]),
                "order": "A,B alternately per round, each in a child process",
                "cases": {"loop_rigid": "PTOS on Axis(), 1 s move 0→1 m at 1 kHz",
                          "loop_model": "TOMPC on AxisModel.two_mass(), the same as plant",
                          "mpc_step": "EOMPC on Axis(), 0→1 m in 0.8 s, median step()",
                          "rally_s": "eomotion rally --seed 0 --json, wall time",
                          "rally_cpu_s": "the same, CPU time of it and its workers"},
                "clock": "cases 1-3: process_time of the child"}
    record = finish(run, "bench_ab.py", settings, results)
    if args.json:
        print_json(record)
        return
    print(f"{'case':<22} {'baseline':>12} {'this tree':>12} {'new/base':>9}")
    for k in medians["B"]:
        unit = "s" if k.startswith("rally") else "µs"
        print(f"{k:<22} {medians['A'][k]:10.2f} {unit:<2}{medians['B'][k]:9.2f} {unit:<2} "
              f"{ratios[k]:8.3f}")


if __name__ == "__main__":
    main()
