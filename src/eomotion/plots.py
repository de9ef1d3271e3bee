"""Figures of simulated motions. Reads results, computes nothing new."""

from __future__ import annotations

import os
from pathlib import Path

from eomotion._io import write_atomic
from eomotion.sim import Trace


def plot_move(
    trace: Trace, path: str | os.PathLike, *, title: str = "", overwrite: bool = False
) -> Path:
    """Draw position, velocity, acceleration and power against time into an image file."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 8), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    t = trace.t
    axes[0].plot(t, trace.y_ref, "--", color="0.5", label="reference")
    axes[0].plot(t, trace.y, label="plant")
    axes[0].plot(t, trace.target, ":", color="k", label="target")
    axes[0].set_ylabel("position [m]")
    axes[0].legend(loc="best", fontsize="small")
    axes[1].plot(t, trace.v)
    axes[1].set_ylabel("velocity [m/s]")
    axes[2].step(t, trace.a, where="post")
    axes[2].set_ylabel("acceleration [m/s²]")
    axes[3].plot(t, trace.power)
    axes[3].set_ylabel("power [kW]")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    fmt = Path(path).suffix.lstrip(".") or "png"
    return write_atomic(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=110),
                        overwrite=overwrite)
