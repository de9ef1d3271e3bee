"""The two new axes: jerk-limited and two-mass moves against their fine-grid optimum and peers.

    python bench/bench_models.py [--out PATH [--force]] [--plot DIR]

Jerk-limited axis (ĵ = 2000 m/s³), rest to rest, 1 m in 0.8 s and 1.2 m in 1.0 s: EOMPC on
the model in the 1 kHz loop (rigid plant) against the model's fine-grid optimum
(``reference_optimum``, 1 ms grid), its peak jerk and deadline error, beside Ruckig just in
time at the same ĵ. Two-mass axis (8 Hz, ζ = 0.02, load share 0.3), 1 m in 0.8 s on the
two-mass plant: the load's residual vibration (peak to peak over the 0.5 s after the deadline)
and the loss, for EOMPC planned on the model, EOMPC planned on the rigid axis, PTOS and Ruckig
just in time.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path

from _common import add_out_options, begin, finish
from eomotion import AxisModel, GeneratorSpec, Plant, PowerModel, run_move
from eomotion.analysis.optimum import reference_optimum

POWER = PowerModel.table1()
JMAX = 2000.0
JERK = AxisModel.jerk_limited(30.0, 3.0, 1.9, JMAX)
TWO_MASS = AxisModel.two_mass(30.0, 3.0, 1.9, frequency_hz=8.0, damping=0.02, load_share=0.3)
RIGID = AxisModel.rigid()
JERK_MOVES = ((1.0, 0.8), (1.2, 1.0))


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_out_options(ap)
    ap.add_argument("--plot", metavar="DIR", help="draw the two moves' figures into DIR")
    run = begin(ap, argv)

    jerk_rows = []
    traces = {}
    for d, t in JERK_MOVES:
        opt = reference_optimum(JERK, POWER, -d / 2, 0.0, d / 2, t, dt=1e-3)
        row: dict[str, object] = {"distance_m": d, "deadline_s": t, "optimum_kJ": opt.loss_kJ}
        for label, spec in (("EOMPC", GeneratorSpec("eompc", JERK)),
                            ("RUCKIG-JIT", GeneratorSpec("ruckig-jit", JERK))):
            rep, trace = run_move(spec, d / 2, y0=-d / 2, deadline=t, power=POWER,
                                  with_bound=False)
            m = rep.metrics
            row[label] = {"loss_kJ": m.loss_kJ, "over_optimum": m.loss_kJ / opt.loss_kJ,
                          "peak_jerk": m.peak_jerk, "error_at_deadline_m": m.error_at_deadline_m,
                          "limits_ok": m.limits_ok}
            traces[("jerk", label, d)] = trace
        eo, rk = row["EOMPC"], row["RUCKIG-JIT"]
        assert isinstance(eo, dict) and isinstance(rk, dict)
        row["eompc_over_ruckig_jit"] = eo["loss_kJ"] / rk["loss_kJ"]
        jerk_rows.append(row)

    d, t = 1.0, 0.8
    opt2 = reference_optimum(TWO_MASS, POWER, -d / 2, 0.0, d / 2, t, dt=1e-3)
    two_rows = {}
    plant = Plant(model=TWO_MASS)
    for label, spec in (("EOMPC (two-mass model)", GeneratorSpec("eompc", TWO_MASS)),
                        ("EOMPC (rigid model)", GeneratorSpec("eompc", RIGID)),
                        ("PTOS", GeneratorSpec("ptos", RIGID)),
                        ("RUCKIG-JIT", GeneratorSpec("ruckig-jit", RIGID))):
        rep, trace = run_move(spec, d / 2, y0=-d / 2, deadline=t, plant=plant, power=POWER,
                              with_bound=False)
        m = rep.metrics
        two_rows[label] = {"loss_kJ": m.loss_kJ, "over_optimum": m.loss_kJ / opt2.loss_kJ,
                           "residual_vibration_m": m.residual_vibration_m,
                           "error_at_deadline_m": m.error_at_deadline_m,
                           "limits_ok": m.limits_ok}
        traces[("two", label, d)] = trace
    results = {"jerk_limited": jerk_rows,
               "two_mass": {"distance_m": d, "deadline_s": t, "optimum_kJ": opt2.loss_kJ,
                            "generators": two_rows}}
    settings = {"jerk_model": JERK.to_dict(), "two_mass_model": TWO_MASS.to_dict(),
                "optimum_grid_s": 1e-3, "loop_rate_hz": 1000}
    finish(run, "bench_models.py", settings, results)

    print(f"Jerk-limited axis, ĵ = {JMAX:g} m/s³ (rigid plant), rest to rest")
    print("| move | optimum | EOMPC loss (× optimum) | EOMPC peak jerk | EOMPC error at T "
          "| Ruckig-JIT loss (× optimum) | EOMPC / Ruckig-JIT |")
    print("|---|---|---|---|---|---|---|")
    for r in jerk_rows:
        e, k = r["EOMPC"], r["RUCKIG-JIT"]
        assert isinstance(e, dict) and isinstance(k, dict)
        print(f"| {r['distance_m']:g} m in {r['deadline_s']:g} s | {r['optimum_kJ']:.4f} kJ "
              f"| {e['loss_kJ']:.4f} kJ ({e['over_optimum']:.4f}×) | {e['peak_jerk']:.0f} m/s³ "
              f"| {e['error_at_deadline_m'] * 1e3:.4f} mm "
              f"| {k['loss_kJ']:.4f} kJ ({k['over_optimum']:.3f}×) "
              f"| {r['eompc_over_ruckig_jit']:.3f} |")
    print(f"\nTwo-mass axis (8 Hz, ζ 0.02, load share 0.3), {d:g} m in {t:g} s on the two-mass "
          f"plant; model optimum {opt2.loss_kJ:.4f} kJ")
    print("| generator | loss (× optimum) | residual vibration (p-p) | error at T |")
    print("|---|---|---|---|")
    for label, r in two_rows.items():
        vib = r["residual_vibration_m"]
        vib_s = "—" if vib is None or not math.isfinite(vib) else f"{vib * 1e3:.4f} mm"
        print(f"| {label} | {r['loss_kJ']:.4f} kJ ({r['over_optimum']:.4f}×) | {vib_s} "
              f"| {r['error_at_deadline_m'] * 1e3:.3f} mm |")
    if run.args.plot:
        _plot(traces, Path(run.args.plot))


def _plot(traces, folder: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from eomotion.viz.plots import OTHER, style

    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for label in ("EOMPC", "RUCKIG-JIT"):
        tr = traces[("jerk", label, 1.0)]
        line = style(label).line()
        ax[0].plot(tr.t, tr.y, label=label, **line)
        ax[1].plot(tr.t, tr.u_ff, label=label, **line)
        ax[2].plot(tr.t[1:], (tr.u_ff[1:] - tr.u_ff[:-1]) / tr.dt, label=label, **line)
    ax[0].set_ylabel("position [m]")
    ax[1].set_ylabel("feed-forward [m/s²]")
    ax[2].set_ylabel("jerk [m/s³]")
    ax[2].set_xlabel("time [s]")
    ax[0].legend()
    ax[0].set_title("Jerk-limited axis, ĵ = 2000 m/s³: 1 m in 0.8 s")
    fig.tight_layout()
    fig.savefig(folder / "jerk_limited.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(2, 1, figsize=(7, 5.5))
    for (kind, label, _), tr in traces.items():
        if kind != "two":
            continue
        # EOMPC planning on the rigid model: grey, EOMPC's style is the two-mass planner's
        line = (OTHER if "rigid" in label else style(label.split()[0])).line()
        ax[0].plot(tr.t, tr.y, label=label, **line)
        ax[1].plot(tr.t, (tr.y - 0.5) * 1e3, label=label, **line)
    ax[1].set_xlim(0.7, 1.3)
    ax[1].set_ylim(-25, 25)
    ax[0].set_ylabel("load position [m]")
    ax[0].set_xlabel("time [s]")
    ax[1].set_ylabel("load − target [mm]")
    ax[1].set_xlabel("time [s]")
    ax[0].legend(fontsize=8)
    ax[0].set_title("Two-mass axis (8 Hz, ζ 0.02, load 30 %): 1 m in 0.8 s")
    fig.tight_layout()
    fig.savefig(folder / "two_mass.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
