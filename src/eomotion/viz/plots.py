"""Figures of simulated motions. Reads results, computes nothing new.

Figures are drawn on a ``matplotlib.figure.Figure`` and saved through its own canvas: no
``pyplot``, no global backend switch (a notebook user's backend is left alone).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from eomotion.core._io import check_writable, write_atomic
from eomotion.core.errors import InputError
from eomotion.loop.sim import Trace

LineStyle = str | tuple[float, tuple[float, ...]]
"""A matplotlib line style: a name (``"-"``, ``"--"``, …) or ``(offset, (on, off, …))``."""


@dataclass(frozen=True)
class Style:
    """How one generator is drawn in every figure and report.

    Attributes
    ----------
    colour : str
        Line and marker colour, a hex RGB of the Okabe–Ito palette (safe for the common
        colour-vision deficiencies; black for the bound).
    linestyle : str or tuple
        matplotlib line style; with the colour it tells the generator apart in grey print too.
    marker : str
        matplotlib marker for point plots.
    filled : bool
        Filled markers; a compiled generator draws its source's marker hollow.
    """

    colour: str
    linestyle: LineStyle
    marker: str
    filled: bool = True

    def line(self) -> dict[str, Any]:
        """Keyword arguments of ``Axes.plot`` for a line of this generator."""
        return {"color": self.colour, "linestyle": self.linestyle}

    def points(self) -> dict[str, Any]:
        """Keyword arguments of ``Axes.plot`` for markers only (no line)."""
        return {"color": self.colour, "linestyle": "none", "marker": self.marker,
                "fillstyle": "full" if self.filled else "none"}


OKABE_ITO = {"orange": "#E69F00", "sky blue": "#56B4E9", "bluish green": "#009E73",
             "yellow": "#F0E442", "blue": "#0072B2", "vermillion": "#D55E00",
             "reddish purple": "#CC79A7", "black": "#000000"}
"""The Okabe–Ito palette (Okabe & Ito 2008, "Color Universal Design")."""

STYLES: dict[str, Style] = {
    "EOMPC": Style(OKABE_ITO["bluish green"], "-", "o"),
    "PEOS": Style(OKABE_ITO["orange"], "--", "s"),
    "PEOS-PAPER": Style(OKABE_ITO["orange"], (0, (1, 1.5)), "<"),
    "TOMPC": Style(OKABE_ITO["vermillion"], "-.", "^"),
    "PTOS": Style(OKABE_ITO["blue"], ":", "v"),
    "RUCKIG": Style(OKABE_ITO["reddish purple"], (0, (5, 1.5, 1, 1.5, 1, 1.5)), "D"),
    "RUCKIG-JIT": Style(OKABE_ITO["sky blue"], (0, (9, 3)), "P"),
    "BOUND": Style(OKABE_ITO["black"], (0, (3, 1.5)), "x"),
}
"""Every generator's style, by the name reports write (the registry's name in upper case), and
the rally's ``BOUND``: one table for every figure (rally, study, move). The energy-optimal
neighbours (EOMPC, PEOS, RUCKIG-JIT, BOUND) and the time-optimal pair (TOMPC, PTOS) differ in
hue and line style both; the published PEOS (PEOS-PAPER) is PEOS's hue with a dotted line and
a marker of its own. Yellow, hard to see on white, is left out."""

COMPILED_LINESTYLES: dict[str, LineStyle] = {"C": (0, (1, 4)),
                                              "C32": (0, (10, 2, 1, 2, 1, 2, 1, 2))}
"""Line style of a compiled generator (``EOMPC-C``: sparse dots; ``EOMPC-C32``: a long dash and
three dots), none a source's: its source's colour, this line style and its source's marker
hollow, so that a Python generator and its export drawn together stay apart."""

ORACLE_LINESTYLE: LineStyle = (0, (6, 2, 1, 2))
"""Line style of an oracle row (``EOMPC-ORACLE``): its generator's colour, this dash-dot and
its generator's marker hollow."""

OTHER = Style("#7F7F7F", "-", ".")
"""The style of a name outside :data:`STYLES` (grey)."""


def style(name: str) -> Style:
    """The style of a generator by its report name (:data:`STYLES`).

    A compiled generator's label (``EOMPC-C``, ``PEOS-C32``,
    :attr:`eomotion.generators.GeneratorSpec.label`) is drawn in its source's colour with a line
    style of :data:`COMPILED_LINESTYLES` and hollow markers, an oracle row (``EOMPC-ORACLE``)
    likewise with :data:`ORACLE_LINESTYLE`; any other name in grey (:data:`OTHER`).
    Case-insensitive.
    """
    key = str(name).upper()
    if key in STYLES:
        return STYLES[key]
    base, sep, kind = key.rpartition("-")
    if sep and base in STYLES and kind in COMPILED_LINESTYLES:
        return replace(STYLES[base], linestyle=COMPILED_LINESTYLES[kind], filled=False)
    if sep and kind == "ORACLE" and base in STYLES:
        return replace(STYLES[base], linestyle=ORACLE_LINESTYLE, filled=False)
    return OTHER


def figure_formats() -> dict[str, str]:
    """File formats matplotlib can write here: ``{extension: description}``."""
    from matplotlib.backend_bases import FigureCanvasBase

    return dict(FigureCanvasBase.get_supported_filetypes())


def check_figure_path(path: str | os.PathLike, *, overwrite: bool = False,
                      option: str = "path") -> str:
    """Raise ``ValueError`` unless a figure can be written to ``path``; return its format.

    Checked before any work is done (or any other file written): the extension must be a
    format matplotlib writes (``.png``, ``.pdf``, ``.svg``, …; none means PNG) and the path
    must be writable (:func:`eomotion.core._io.check_writable`). ``option`` names it in messages.
    """
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    formats = figure_formats()
    if fmt not in formats:
        raise InputError(option, f"{os.fspath(path)!r}: {fmt!r} is not a figure format; use "
                                 f"one of {', '.join('.' + f for f in sorted(formats))}")
    check_writable(path, overwrite=overwrite)
    return fmt


def plot_move(
    trace: Trace, path: str | os.PathLike, *, title: str = "", overwrite: bool = False,
    generator: str | None = None,
) -> Path:
    """Draw position, velocity, acceleration and power against time into an image file.

    The plant's curves are drawn in the style of ``generator`` (its report name,
    :func:`style`; none: grey). The format follows the extension (:func:`check_figure_path`);
    returns ``path``.
    """
    from matplotlib.figure import Figure

    fmt = check_figure_path(path, overwrite=overwrite)

    st = style(generator) if generator is not None else OTHER
    fig = Figure(figsize=(8, 8), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    t = trace.t
    axes[0].plot(t, trace.y_ref, color="0.6", lw=3, alpha=0.5, label="reference")
    axes[0].plot(t, trace.y, label=f"plant ({generator})" if generator else "plant",
                 **st.line())
    axes[0].plot(t, trace.target, color="k", lw=0.8, drawstyle="steps-post", label="target")
    axes[0].set_ylabel("position [m]")
    axes[0].legend(loc="best", fontsize="small")
    axes[1].plot(t, trace.v, **st.line())
    axes[1].set_ylabel("velocity [m/s]")
    axes[2].step(t, trace.a, where="post", **st.line())
    axes[2].set_ylabel("acceleration [m/s²]")
    axes[3].plot(t, trace.power, **st.line())
    axes[3].set_ylabel("power [kW]")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    return write_atomic(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=110),
                        overwrite=overwrite)


def plot_tables(tables: Any, folder: str | os.PathLike, *,
                overwrite: bool = False) -> list[Path]:
    """Fig. 5 and Fig. 6 (the â and v̂ maps as surfaces) and the Pareto front, as PNGs.

    ``tables`` is a :class:`eomotion.generators.peos.tables.PEOSTables`; returns the paths written.
    """
    import numpy as np
    from matplotlib.figure import Figure

    out = Path(folder)
    if not out.is_dir():
        raise InputError("folder", message=f"plot folder {str(out)!r} does not exist")
    tt, yy = np.meshgrid(tables.t_grid, tables.y_grid, indexing="ij")
    paths = []
    rest_a, rest_v = tables.rest_maps()  # from rest: the paper's Fig. 5 and Fig. 6
    for name, data, label in (("peos_amax.png", rest_a, "â [m/s²]"),
                              ("peos_vmax.png", rest_v, "v̂ [m/s]")):
        fig = Figure(figsize=(6, 5), layout="constrained")
        ax = fig.add_subplot(projection="3d")
        ax.plot_surface(yy, tt, data, cmap="viridis", edgecolor="k", linewidth=0.3)
        ax.set_xlabel("distance y_des [m]")
        ax.set_ylabel("interception time T [s]")
        ax.set_zlabel(label)
        ax.set_title(f"PEOS lookup table (T, y_des, v0 = 0) ↦ {label.split()[0]}")
        paths.append(write_atomic(out / name, _png_writer(fig), overwrite=overwrite))
    if tables.pareto.size:
        p = tables.pareto
        drawn = ""
        if p.shape[1] == 7:  # the front from rest, as Fig. 5-6's
            p = p[p[:, 6] == 0.0]
            drawn = f", the {len(p)} from rest drawn"
        fig = Figure(figsize=(6, 5), layout="constrained")
        ax = fig.add_subplot(projection="3d")
        sc = ax.scatter(p[:, 2], p[:, 4], p[:, 3], c=p[:, 0], s=4, cmap="plasma")
        ax.set_xlabel("distance y_des [m]")
        ax.set_ylabel("motion time T [s]")
        ax.set_zlabel("loss E [kJ]")
        ax.set_title(f"Pareto front: {tables.pareto_points} points{drawn}\ncolour: â",
                     fontsize="medium")
        fig.colorbar(sc, ax=ax, shrink=0.6, label="â [m/s²]")
        paths.append(write_atomic(out / "peos_pareto.png",
                                  lambda tmp: fig.savefig(tmp, format="png", dpi=110),
                                  overwrite=overwrite))
    return paths


def _png_writer(fig: Any) -> Callable[[str], None]:
    """``write(tmp)`` saving ``fig`` as a PNG at 110 dpi."""
    def write(tmp: str) -> None:
        fig.savefig(tmp, format="png", dpi=110)

    return write


def plot_validation(curves: list[tuple[str, Any, Any, Any]], path: str | os.PathLike, *,
                    overwrite: bool = False) -> Path:
    """Fig. 2: model-based against measured cumulative energy, one pair of lines per log.

    ``curves`` is a list of ``(label, t [s], e_model [kJ], e_measured [kJ])``.
    """
    from matplotlib.figure import Figure

    fmt = check_figure_path(path, overwrite=overwrite)

    fig = Figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.subplots()
    for label, t, e_model, e_meas in curves:
        line, = ax.plot(t, e_meas, label=f"{label}: measured {e_meas[-1]:.1f} kJ")
        rel = "" if e_meas[-1] == 0 else f" ({(e_model[-1] / e_meas[-1] - 1) * 100:+.2f} %)"
        ax.plot(t, e_model, "--", color=line.get_color(),
                label=f"{label}: model {e_model[-1]:.1f} kJ{rel}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("energy [kJ]")
    ax.set_title("Model-based against measured energy")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return write_atomic(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=110),
                        overwrite=overwrite)
