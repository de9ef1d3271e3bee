"""Adaptive EOMPC on a drifting rally: estimation accuracy and energy against oracle and fixed.

For each seed, the rally's scenario with the plant's power model drifting linearly over the
rally (``--drift``, default the issue's ``c3=+50%,c1=+20%``), every energy metered with the
true drifting model, and four rows:

- EOMPC with the fixed Table 1 model (what it does today);
- EOMPC given the true model at every step (oracle: :class:`eomotion.power.adaptive.TrueModel`);
- adaptive EOMPC: the drive's meter (5 ms lag, 1 W resolution, 5 W noise, Coulomb friction)
  read into the online estimator (:func:`eomotion.badminton.play.adaptive_source`);
- BOUND, the lower bound with the drifting model.

Estimation (adaptive run): the estimate of c1 and c3 against the meter's true drifting
coefficients every second, worst relative error after ``--settle`` seconds; and across every
stretch at rest (only c0 excited), the largest relative change of the c1 and c3 estimates.

    python bench/bench_adaptive.py [--seeds 0,1,2,3,4] [--drift SPEC] [--out PATH [--force]]
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np

from _common import add_out_options, begin, finish
from eomotion import PowerModel
from eomotion.badminton.play import adaptive_source, rally_drift
from eomotion.badminton.rally import (
    RallySettings,
    RunSettings,
    bound_run,
    make_scenario,
    run_generator,
)
from eomotion.core.axis import Axis
from eomotion.generators import EOMPC
from eomotion.power.adaptive import MeteredEstimate, TrueModel


class RestProbe:
    """Passes the loop's samples to a :class:`MeteredEstimate` and measures what each stretch
    at rest does to its c1 and c3 estimates."""

    def __init__(self, inner: MeteredEstimate) -> None:
        self.inner, self.changes = inner, []

    def observe(self, v, u) -> None:
        self.inner.observe(v, u)

    def rest(self, duration: float) -> None:
        a = self.inner.model()
        self.inner.rest(duration)
        b = self.inner.model()
        if duration > 0:
            self.changes.append((self.inner.clock, duration, b.c1 / a.c1 - 1, b.c3 / a.c3 - 1))


def _settled_from(t: np.ndarray, err: np.ndarray, tol: float) -> float | None:
    """First time [s] after which ``err`` stays within ``tol`` (None if it ends outside)."""
    out = np.flatnonzero(err > tol)
    if out.size == 0:
        return float(t[0])
    return None if out[-1] == t.size - 1 else float(t[out[-1] + 1])


def one_seed(seed: int, spec: str, settle: float) -> dict:
    settings = RallySettings(seed=seed)
    hits = make_scenario(settings)
    drift = rally_drift(spec, hits)
    power = PowerModel.table1()
    axis = Axis()
    run = RunSettings(power=power, drift=drift)
    fixed = run_generator("EOMPC", hits, settings, run)
    oracle_src = TrueModel(power, drift=drift, record_every=0.0)
    oracle = run_generator("EOMPC", hits, settings, run,
                           make=lambda: EOMPC(axis, power=power, adapt=oracle_src),
                           observer=oracle_src)
    est = adaptive_source(power, drift, seed)
    probe = RestProbe(est)
    adaptive = run_generator("EOMPC", hits, settings, run,
                             make=lambda: EOMPC(axis, power=power, adapt=est), observer=probe)
    bound = bound_run(hits, settings, power=power, drift=drift)
    hist = np.array(est.history)
    true = [est.meter.true_model(t) for t in hist[:, 0]]
    e1 = hist[:, 2] / np.array([m.c1 for m in true]) - 1
    e3 = hist[:, 4] / np.array([m.c3 for m in true]) - 1
    late = hist[:, 0] >= settle
    ch = np.array(probe.changes)
    runs = {"fixed": fixed, "oracle": oracle, "adaptive": adaptive, "bound": bound}
    return {
        "seed": seed, "duration_s": fixed.duration_s,
        "energy_kJ": {k: r.energy_kJ for k, r in runs.items()},
        "loss_kJ": {k: r.loss_kJ for k, r in runs.items()},
        "missed": {k: sum(h.error_ref > 0.03 for h in r.hits) for k, r in runs.items()},
        "adaptive_over_oracle": adaptive.energy_kJ / oracle.energy_kJ - 1,
        "fixed_over_oracle": fixed.energy_kJ / oracle.energy_kJ - 1,
        "estimate": {"worst_c1_after_settle": float(np.max(np.abs(e1[late]))),
                     "worst_c3_after_settle": float(np.max(np.abs(e3[late]))),
                     "final_c1": float(e1[-1]), "final_c3": float(e3[-1]),
                     "within_3pct_from_s": _settled_from(hist[:, 0], np.maximum(
                         np.abs(e1), np.abs(e3)), 0.03),
                     "rest_stretches": len(ch),
                     "worst_rest_change_c1": float(np.max(np.abs(ch[:, 2]))),
                     "worst_rest_change_c3": float(np.max(np.abs(ch[:, 3])))},
    }


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2,3,4", help="rally seeds, comma-separated")
    ap.add_argument("--drift", default="c3=+50%,c1=+20%", help="drift spec")
    ap.add_argument("--settle", type=float, default=120.0,
                    help="time after which the estimate is judged [s] (120)")
    add_out_options(ap)
    run = begin(ap, argv)
    seeds = [int(s) for s in run.args.seeds.split(",")]
    per_seed = [one_seed(s, run.args.drift, run.args.settle) for s in seeds]
    keys = ("fixed", "oracle", "adaptive", "bound")
    mean = {k: float(np.mean([r["energy_kJ"][k] for r in per_seed])) for k in keys}
    results = {"seeds": per_seed, "mean_energy_kJ": mean,
               "worst_adaptive_over_oracle": max(abs(r["adaptive_over_oracle"]) for r in per_seed),
               "worst_c1": max(r["estimate"]["worst_c1_after_settle"] for r in per_seed),
               "worst_c3": max(r["estimate"]["worst_c3_after_settle"] for r in per_seed),
               "worst_rest_change": max(max(r["estimate"]["worst_rest_change_c1"],
                                            r["estimate"]["worst_rest_change_c3"])
                                        for r in per_seed)}
    finish(run, "bench_adaptive.py", {"drift": run.args.drift, "settle_s": run.args.settle},
           results)
    print(f"drift {run.args.drift}; energy [kJ] per seed: fixed / oracle / adaptive / bound")
    for r in per_seed:
        e, est = r["energy_kJ"], r["estimate"]
        print(f"  seed {r['seed']}: {e['fixed']:.2f} / {e['oracle']:.2f} / {e['adaptive']:.2f} / "
              f"{e['bound']:.2f}   adaptive vs oracle {r['adaptive_over_oracle']:+.3%}, fixed vs "
              f"oracle {r['fixed_over_oracle']:+.3%}; misses {r['missed']}")
        print(f"          estimate after {run.args.settle:g} s: c1 within "
              f"{est['worst_c1_after_settle']:.2%}, c3 within {est['worst_c3_after_settle']:.2%};"
              f" {est['rest_stretches']} rest stretches, c1/c3 moved at most "
              f"{est['worst_rest_change_c1']:.3%} / {est['worst_rest_change_c3']:.3%}; within 3 % "
              f"from {est['within_3pct_from_s']} s")
    print("mean: " + ", ".join(f"{k} {v:.2f} kJ" for k, v in mean.items()))


if __name__ == "__main__":
    main()
