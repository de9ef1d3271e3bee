"""Is the online estimator's reported deviation honest? Normalised errors on drifting rallies.

For each (seed, drift) the rally is played by adaptive EOMPC (the rally's meter read into the
online estimator, :func:`eomotion.badminton.play.adaptive_source`); every second the estimate
of c0, c1 and c3 is compared with the meter's true drifting coefficients, in units of the
reported deviation ``std()`` (the filter's own and the bias a linear drift at
``OnlineSettings.max_drift_rate`` can leave: ``docs/adaptive.md``). Reported: the largest
``|err|/σ`` and the share of seconds within 1, 2 and 3 σ, per run and over all runs; the same
with the filter's own deviation (``filter_std``, what was reported before) for comparison.

The default drifts are within 0.5 %/s of every coefficient over the 30-hit rallies (about
190 s) and were not used to choose anything; ``--drifts`` takes others (``;``-separated).

    python bench/bench_adaptive_sigma.py [--seeds 11,12,13] [--hits 30] [--drifts SPEC;SPEC]
                                         [--out PATH [--force]]
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np

from _common import add_out_options, begin, finish
from eomotion import PowerModel
from eomotion.badminton.play import adaptive_source, rally_drift
from eomotion.badminton.rally import RallySettings, RunSettings, make_scenario, run_generator
from eomotion.core.axis import Axis
from eomotion.generators import EOMPC
from eomotion.power.adaptive import MeteredEstimate

DRIFTS = ("c3=+60%,c1=+40%", "c1=-50%,c0=+30%", "c3=-40%", "c3=+90%,c1=-45%,c0=-20%",
          "c1=+80%")
"""Validation drifts (none of them the issue's ``c3=+80%,c1=-30%``)."""
NAMES = ("c0", "c1", "c3")


class Probe:
    """Passes the loop's samples on and records estimate, deviations and truth every second."""

    def __init__(self, inner: MeteredEstimate) -> None:
        self.inner, self.rows, self._next = inner, [], 0.0

    def _record(self) -> None:
        if self.inner.clock >= self._next:
            est = self.inner.estimator
            m, truth = self.inner.model(), self.inner.true_model()
            sd, fsd = est.std(), est.filter_std()
            self.rows.append([getattr(m, c) - getattr(truth, c) for c in NAMES]
                             + [sd[c] for c in NAMES] + [fsd[c] for c in NAMES])
            self._next = self.inner.clock + 1.0

    def observe(self, v, u) -> None:
        self.inner.observe(v, u)
        self._record()

    def rest(self, duration: float) -> None:
        self.inner.rest(duration)
        self._record()


def coverage(z: np.ndarray) -> dict:
    """Largest ``|z|`` and the shares within 1, 2, 3 (over every entry)."""
    a = np.abs(z)
    return {"max": float(a.max()), "within_1": float(np.mean(a <= 1)),
            "within_2": float(np.mean(a <= 2)), "within_3": float(np.mean(a <= 3))}


def one_run(seed: int, hits: int, spec: str) -> tuple[dict, np.ndarray, np.ndarray]:
    settings = RallySettings(seed=seed, hits=hits)
    scenario = make_scenario(settings)
    drift = rally_drift(spec, scenario)
    power = PowerModel.table1()
    est = adaptive_source(power, drift, seed)
    probe = Probe(est)
    run = run_generator("EOMPC", scenario, settings, RunSettings(power=power, drift=drift),
                        make=lambda: EOMPC(Axis(), power=power, adapt=est), observer=probe)
    rows = np.array(probe.rows)
    z, zf = rows[:, 0:3] / rows[:, 3:6], rows[:, 0:3] / rows[:, 6:9]
    rates = {c: abs(r) / drift.duration for c, r in drift.changes}
    return ({"seed": seed, "hits": hits, "drift": spec, "duration_s": drift.duration,
             "fastest_rate_per_s": max(rates.values()), "energy_kJ": run.energy_kJ,
             "final_z": dict(zip(NAMES, z[-1].tolist(), strict=True)),
             "final_z_filter": dict(zip(NAMES, zf[-1].tolist(), strict=True)),
             "std": coverage(z), "filter_std": coverage(zf)}, z, zf)


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="11,12,13", help="rally seeds, comma-separated")
    ap.add_argument("--hits", type=int, default=30, help="hits per rally (30)")
    ap.add_argument("--drifts", default=";".join(DRIFTS), help="drift specs, ';'-separated")
    add_out_options(ap)
    run = begin(ap, argv)
    seeds = [int(s) for s in run.args.seeds.split(",")]
    specs = [s for s in run.args.drifts.split(";") if s.strip()]
    per_run, zs, zfs = [], [], []
    for spec in specs:
        for seed in seeds:
            r, z, zf = one_run(seed, run.args.hits, spec)
            per_run.append(r)
            zs.append(z)
            zfs.append(zf)
            print(f"seed {seed} {spec} ({r['fastest_rate_per_s']:.2%}/s): max |err|/σ "
                  f"{r['std']['max']:.2f} (filter's own {r['filter_std']['max']:.2f}), within "
                  f"3σ {r['std']['within_3']:.1%} ({r['filter_std']['within_3']:.1%}), final "
                  + " ".join(f"{c} {r['final_z'][c]:+.2f}" for c in NAMES), flush=True)
    z_all, zf_all = np.vstack(zs), np.vstack(zfs)
    results = {"runs": per_run, "std": coverage(z_all), "filter_std": coverage(zf_all),
               "per_coefficient": {c: coverage(z_all[:, i]) for i, c in enumerate(NAMES)}}
    finish(run, "bench_adaptive_sigma.py", {"seeds": seeds, "hits": run.args.hits,
                                            "drifts": specs}, results)
    for key, label in (("std", "std()"), ("filter_std", "filter_std()")):
        c = results[key]
        print(f"all {len(per_run)} runs, {z_all.shape[0]} s × 3 coefficients, {label}: max "
              f"{c['max']:.2f}, within 1σ {c['within_1']:.1%}, 2σ {c['within_2']:.1%}, "
              f"3σ {c['within_3']:.1%}")


if __name__ == "__main__":
    main()
