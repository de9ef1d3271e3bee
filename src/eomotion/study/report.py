"""A study's summary, figures and HTML report, from its stored results alone.

Statistics (:func:`summarise`). The unit of independence is the **sample** (one rally seed:
its shots, measurements, noise and power-model signs); the level combinations of one sample
share its scenario. Every figure is therefore first averaged per sample (over the rows in
question), then summarised over samples as a mean with a 95 % Student-t interval
(``mean ± t·s/√n``, ``scipy.stats.t``; it holds at small n where a bootstrap does not: a
percentile bootstrap of 3 samples covers about 75 %). Below :data:`MIN_SAMPLES` samples the
summary and the table carry a warning (``docs/study.md``: the coverage computation). Savings
are **paired**: per (sample, combination) ``1 − E_EOMPC / E_X``, averaged per sample. Misses
are per rally of the study's ``hits``.
"""

from __future__ import annotations

import base64
import html
import os
from pathlib import Path
from typing import Any

import numpy as np

from eomotion.core._io import dumps_json, write_atomic, write_text
from eomotion.study.runner import OUTPUTS, SPEC_TEXT, load_results, read_spec
from eomotion.study.spec import FACTORS
from eomotion.viz.plots import style

CONFIDENCE = 0.95
MIN_SAMPLES = 10
"""Fewest samples whose 95 % intervals are given without a warning: from 10 on the
Student-t interval covers 90–96 % for every shape of per-sample means tried (normal, Poisson
counts of mean 0.5 and 2.2, lognormal, exponential; ``tests/test_study.py``), below it down to
75 % for rare counts."""
SAVINGS = (("EOMPC", "PTOS"), ("EOMPC", "PEOS"))
"""The paired savings reported: (generator, against)."""


def interval(values: np.ndarray) -> dict:
    """Mean and 95 % Student-t interval of per-sample values: ``{mean, low, high, n}``.

    ``mean ± t(0.975, n − 1)·s/√n`` (``scipy.stats.t``): exact for normal values at any
    ``n >= 2``. With fewer than two values, or all equal, the interval is the mean itself
    (there is no spread to go by).
    """
    from scipy import stats

    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return {"mean": None, "low": None, "high": None, "n": 0}
    mean = float(v.mean())
    if v.size < 2 or float(np.ptp(v)) == 0.0:
        return {"mean": mean, "low": mean, "high": mean, "n": int(v.size)}
    sem = float(v.std(ddof=1)) / np.sqrt(v.size)  # 0 for a spread below the subnormals
    half = float(stats.t.ppf(0.5 + CONFIDENCE / 2.0, v.size - 1)) * sem
    return {"mean": mean, "low": min(mean - half, mean), "high": max(mean + half, mean),
            "n": int(v.size)}


def sample_warning(n: int) -> str | None:
    """The warning of a summary over ``n`` samples, or None from :data:`MIN_SAMPLES` on."""
    if n >= MIN_SAMPLES:
        return None
    grow = "raise study.samples (the study grows: only the new samples run)"
    if n < 2:
        return f"only {n} sample: no interval can be given (shown as the mean itself); {grow}"
    least = "53 %" if n == 2 else "75 %"  # Poisson(0.5) counts: 20,000 seeded draws
    return (f"only {n} samples: the {CONFIDENCE * 100:g} % intervals hold for normal "
            f"per-sample means, but below {MIN_SAMPLES} samples they can cover as little as "
            f"{least} for skewed ones such as rare misses; {grow}")


def _per_sample(sample: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Mean of ``values`` per sample, in sample order."""
    _, inv = np.unique(sample, return_inverse=True)
    return np.bincount(inv, weights=values) / np.bincount(inv)


def summarise(folder: str | os.PathLike) -> dict:
    """The study's summary from its stored results (JSON-able, no NaN)."""
    spec = read_spec(folder)
    cols = load_results(folder).to_pydict()
    n_rows = len(cols["sample"])
    data = {k: np.asarray(v) for k, v in cols.items()}
    varied = [f for f in FACTORS if len(spec.levels(f)) > 1]
    out: dict[str, Any] = {
        "spec": spec.to_dict(), "digest": spec.digest(),
        "tasks": {"total": spec.tasks,
                  "done": len(set(zip(cols["sample"], cols["combo"])))},
        "rows": n_rows,
        "method": (f"mean over samples of per-sample means; {CONFIDENCE:.0%} Student-t interval "
                   f"over samples (mean ± t·s/√n, scipy.stats.t); savings paired per (sample, "
                   f"combination): 1 - E_A / E_B; misses per rally of {spec.hits} hits"),
        "samples": len(set(cols["sample"])), "warnings": [],
        "generators": {}, "by_level": {}, "savings": {}}
    if n_rows == 0:
        return out
    warning = sample_warning(out["samples"])
    if warning is not None:
        out["warnings"].append(warning)

    def stats(mask: np.ndarray, gen: str) -> dict:
        m = mask & (data["generator"] == gen)
        s = data["sample"][m]
        return {"energy_kJ": interval(_per_sample(s, data["energy_kJ"][m])),
                "misses_per_rally": interval(_per_sample(s, data["misses"][m])),
                "limit_violations": int(data["limit_violations"][m].sum()),
                "rows": int(m.sum())}

    def saving(mask: np.ndarray, a: str, b: str) -> dict:
        ka = _pairs(data, mask & (data["generator"] == a))
        kb = _pairs(data, mask & (data["generator"] == b))
        common = sorted(set(ka) & set(kb))
        if not common:
            return interval(np.zeros(0))
        s = np.array([k[0] for k in common])
        v = np.array([1.0 - ka[k] / kb[k] for k in common])
        return interval(_per_sample(s, v))

    every = np.ones(n_rows, dtype=bool)
    for g in spec.generators:
        out["generators"][g] = stats(every, g)
    for f in varied:
        out["by_level"][f] = {
            str(level): {g: stats(data[f] == level, g) for g in spec.generators}
            for level in spec.levels(f)}
    for a, b in SAVINGS:
        if a in spec.generators and b in spec.generators:
            out["savings"][f"{a}_vs_{b}"] = {
                "all": saving(every, a, b),
                "by_level": {f: {str(level): saving(data[f] == level, a, b)
                                 for level in spec.levels(f)} for f in varied}}
    return out


def _pairs(data: dict, mask: np.ndarray) -> dict[tuple[int, int], float]:
    return {(int(s), int(c)): float(e) for s, c, e in
            zip(data["sample"][mask], data["combo"][mask], data["energy_kJ"][mask])}


def _fmt(ci: dict, scale: float = 1.0, digits: int = 1, unit: str = "") -> str:
    if ci.get("mean") is None:
        return "—"
    f = f"{{:.{digits}f}}"
    return (f"{f.format(ci['mean'] * scale)}{unit} [{f.format(ci['low'] * scale)}, "
            f"{f.format(ci['high'] * scale)}]")


def format_table(summary: dict, markdown: bool = False) -> str:
    """The study's table: per generator (and vision regime) energy and misses, then savings."""
    spec = summary["spec"]
    gens = list(summary["generators"])
    vision = summary["by_level"].get("vision")
    head = ["generator"] + (["vision"] if vision else []) + \
        ["energy kJ (95 % CI)", f"misses / {spec['study']['hits']} (95 % CI)"]
    rows = []
    for g in gens:
        if vision:
            for level, by_gen in vision.items():
                st = by_gen[g]
                rows.append([g, level, _fmt(st["energy_kJ"]), _fmt(st["misses_per_rally"], 1, 2)])
        else:
            st = summary["generators"][g]
            rows.append([g, _fmt(st["energy_kJ"]), _fmt(st["misses_per_rally"], 1, 2)])
    saves = []
    for key, sv in summary["savings"].items():
        a, b = key.split("_vs_")
        saves.append([f"saving of {a} over {b}", "all", _fmt(sv["all"], 100, 1, " %")])
        for f, levels in sv["by_level"].items():
            for level, ci in levels.items():
                saves.append([f"saving of {a} over {b}", f"{f} = {level}",
                              _fmt(ci, 100, 1, " %")])
    warns = [f"warning: {w}" for w in summary.get("warnings", [])]
    st, tasks = spec["study"], summary["tasks"]
    title = (f"Study: {st['samples']} samples × {tasks['total'] // st['samples']} combinations, "
             f"{st['hits']} hits; {tasks['done']} of {tasks['total']} tasks done")
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        lines += ["", "| paired saving | levels | mean (95 % CI) |", "|---|---|---|"]
        lines += ["| " + " | ".join(r) + " |" for r in saves]
        return "\n".join([title, ""] + lines + [""] * bool(warns) + warns)
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    lines = [title, "", "  ".join(h.ljust(w) for h, w in zip(head, widths))]
    lines += ["  ".join(str(x).ljust(w) for x, w in zip(r, widths)) for r in rows]
    if saves:
        w2 = [max(len(r[i]) for r in saves) for i in range(3)]
        lines += [""] + ["  ".join(x.ljust(w) for x, w in zip(r, w2)) for r in saves]
    return "\n".join(lines + [""] * bool(warns) + warns)


def _figure(**kw: Any) -> Any:
    from matplotlib.figure import Figure

    return Figure(layout="constrained", **kw)


def _save(fig: Any, path: Path) -> str:
    write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=100), overwrite=True)
    return path.name


def energy_figure(folder: Path, data: dict, gens: list[str]) -> str:
    """Distribution of the rally energy per generator (every row: sample × combination)."""
    fig = _figure(figsize=(8, 4.2))
    ax = fig.subplots()
    values = [data["energy_kJ"][data["generator"] == g] for g in gens]
    parts = ax.violinplot([v if v.size else np.zeros(1) for v in values], showmedians=True)
    for body, g in zip(parts["bodies"], gens):
        st = style(g)
        body.set(facecolor=st.colour, edgecolor=st.colour, linestyle=st.linestyle,
                 linewidth=1.5, alpha=0.5, label=g)
    for key in ("cmedians", "cmins", "cmaxes", "cbars"):  # neutral: the bodies carry the style
        parts[key].set(color="0.25", linewidth=1.0)
    ax.set_xticks(range(1, len(gens) + 1), gens)
    ax.legend(fontsize="small")
    ax.set_ylabel("rally energy [kJ]")
    ax.set_title("Energy per rally, every sample and level combination")
    ax.grid(True, axis="y", alpha=0.3)
    return _save(fig, folder / "energy.png")


def saving_figure(folder: Path, summary: dict) -> str | None:
    """Paired saving of EOMPC over PTOS and PEOS against each varied factor, with 95 % CIs."""
    savings = summary["savings"]
    if not savings:
        return None
    factors = list(summary["by_level"]) or ["all"]
    fig = _figure(figsize=(4 * len(factors), 3.6))
    axes = np.atleast_1d(fig.subplots(1, len(factors)))
    for ax, f in zip(axes, factors):
        for j, (key, sv) in enumerate(savings.items()):
            cis = sv["by_level"][f] if f != "all" else {"all": sv["all"]}
            labels = list(cis)
            x = np.arange(len(labels)) + (j - 0.5) * 0.25
            m = np.array([np.nan if c["mean"] is None else c["mean"] for c in cis.values()])
            lo = np.array([np.nan if c["low"] is None else c["low"] for c in cis.values()])
            hi = np.array([np.nan if c["high"] is None else c["high"] for c in cis.values()])
            st = style(key.split("_vs_")[1])  # drawn in the style of the one it is against
            ax.errorbar(x, 100 * m, yerr=100 * np.vstack([m - lo, hi - m]), capsize=4,
                        label=key.replace("_vs_", " over "), **st.points())
            ax.set_xticks(np.arange(len(labels)), labels)
        ax.set_xlabel(f)
        ax.set_ylabel("saving [%]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle("Paired saving per sample, mean and 95 % Student-t interval")
    return _save(fig, folder / "saving.png")


def misses_figure(folder: Path, summary: dict, gens: list[str]) -> str:
    """Misses per rally per generator, for each vision regime, with 95 % CIs."""
    by = summary["by_level"].get("vision") or {
        str(read_spec(folder).levels("vision")[0]): summary["generators"]}
    fig = _figure(figsize=(7, 3.8))
    ax = fig.subplots()
    width = 0.8 / max(1, len(gens))
    for j, g in enumerate(gens):
        cis = [by[level][g]["misses_per_rally"] for level in by]
        m = np.array([c["mean"] or 0.0 for c in cis])
        lo = np.array([c["low"] or 0.0 for c in cis])
        hi = np.array([c["high"] or 0.0 for c in cis])
        st = style(g)
        ax.bar(np.arange(len(by)) + (j - (len(gens) - 1) / 2) * width, m, width,
               yerr=np.vstack([m - lo, hi - m]), capsize=3, label=g, color=st.colour,
               edgecolor="k", linestyle=st.linestyle, linewidth=1.0)
    ax.set_xticks(np.arange(len(by)), list(by))
    ax.set_xlabel("vision regime")
    ax.set_ylabel(f"missed hits per rally of {read_spec(folder).hits}")
    ax.set_title("Missed hits (error > 3 cm at the hit) per vision regime")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend()
    return _save(fig, folder / "misses_vision.png")


def _cells(ci: dict, scale: float = 1.0, digits: int = 1) -> list[str]:
    """Mean and 95 % interval of :func:`interval`'s result as two table cells."""
    if ci.get("mean") is None:
        return ["—", "—"]
    f = f"{{:.{digits}f}}"
    return [f.format(ci["mean"] * scale),
            f"[{f.format(ci['low'] * scale)}, {f.format(ci['high'] * scale)}]"]


def _table(head: list[str], rows: list[list[str]], caption: str) -> str:
    """An HTML table; every cell escaped."""
    def tr(cells: list[str], tag: str) -> str:
        return "<tr>" + "".join(f"<{tag}>{html.escape(c)}</{tag}>" for c in cells) + "</tr>"

    return (f"<table><caption>{html.escape(caption)}</caption>" + tr(head, "th")
            + "".join(tr(r, "td") for r in rows) + "</table>")


def html_tables(summary: dict) -> str:
    """The summary as HTML tables: per generator, per level of each varied factor, savings."""
    gens = list(summary["generators"])
    hits = summary["spec"]["study"]["hits"]
    head = ["generator", "energy [kJ]", "95 % CI", f"misses per rally of {hits} hits",
            "95 % CI", "limit violations", "rows"]

    def cells(st: dict) -> list[str]:
        return (_cells(st["energy_kJ"]) + _cells(st["misses_per_rally"], digits=2)
                + [str(st["limit_violations"]), str(st["rows"])])

    out = [_table(head, [[g] + cells(summary["generators"][g]) for g in gens],
                  "Every sample and level combination")]
    for f, levels in summary["by_level"].items():
        out.append(_table([head[0], f] + head[1:],
                          [[g, level] + cells(by_gen[g]) for g in gens
                           for level, by_gen in levels.items()], f"By {f}"))
    saves = []
    for key, sv in summary["savings"].items():
        a, b = key.split("_vs_")
        saves.append([f"{a} over {b}", "all"] + _cells(sv["all"], 100) + [str(sv["all"]["n"])])
        for f, levels in sv["by_level"].items():
            saves += [[f"{a} over {b}", f"{f} = {level}"] + _cells(ci, 100) + [str(ci["n"])]
                      for level, ci in levels.items()]
    if saves:
        out.append(_table(["paired saving", "levels", "mean [%]", "95 % CI", "samples"],
                          saves, "Paired saving 1 − E_A / E_B"))
    out += [f'<p class="warning">warning: {html.escape(w)}</p>'
            for w in summary.get("warnings", [])]
    return "\n".join(out)


def spec_text(folder: str | os.PathLike) -> tuple[str, bool]:
    """The study's spec as TOML and whether it is the text its user wrote.

    The text is the folder's ``spec.toml`` (:data:`eomotion.study.runner.SPEC_TEXT`, written
    by the run); a folder from before it holds only ``spec.json``, written here as TOML.
    """
    from eomotion.core._io import read_input_text

    path = Path(folder) / SPEC_TEXT
    if not path.exists():
        return read_spec(folder).to_toml(), False
    try:  # only a regular file under the cap, like every file read
        return read_input_text(path, "spec text"), True
    except (ValueError, UnicodeDecodeError):
        return read_spec(folder).to_toml(), False


def write_report(folder: str | os.PathLike) -> dict:
    """Write ``summary.json``, the figures and ``report.html`` from the stored results."""
    folder = Path(folder)
    summary = summarise(folder)
    write_text(folder / "summary.json", dumps_json(summary, indent=2) + "\n", overwrite=True)
    data = {k: np.asarray(v) for k, v in load_results(folder).to_pydict().items()}
    gens = list(summary["generators"])
    figs = [energy_figure(folder, data, gens), saving_figure(folder, summary),
            misses_figure(folder, summary, gens)] if summary["rows"] else []
    assert {f for f in figs if f} <= set(OUTPUTS)
    imgs = "".join(
        f'<figure><img alt="{html.escape(f)}" src="data:image/png;base64,'
        f'{base64.b64encode((folder / f).read_bytes()).decode()}"></figure>'
        for f in figs if f)
    text, as_written = spec_text(folder)
    spec_note = (f"as written ({SPEC_TEXT})" if as_written else
                 "from spec.json (this folder holds no spec.toml: the comments and layout of "
                 "the original are not kept)")
    st, tasks = summary["spec"]["study"], summary["tasks"]
    page = (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        "<title>eomotion study</title>"
        "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto}"
        "pre{background:#f4f4f4;padding:0.6em}img{max-width:100%}"
        "table{border-collapse:collapse;margin:0 0 1.2em}"
        "caption{text-align:left;font-weight:bold;padding:0.3em 0}"
        "td,th{border:1px solid #999;padding:0.25em 0.6em;text-align:right}"
        "td:first-child,th:first-child{text-align:left}</style></head><body>"
        "<h1>eomotion study: robustness of the rally</h1>"
        f"<p>{st['samples']} samples (rally seeds) × {tasks['total'] // st['samples']} level "
        f"combinations, {st['hits']} hits per rally; {tasks['done']} of {tasks['total']} tasks "
        f"done. Misses are counted per rally of {st['hits']} hits.</p>"
        f"<h2>Summary</h2><p>{html.escape(summary['method'])}.</p>"
        f"{html_tables(summary)}"
        f"<h2>Figures</h2>{imgs}"
        f"<h2>Spec</h2><p>The spec {html.escape(spec_note)}:</p>"
        f"<pre>{html.escape(text)}</pre>"
        f"<p>digest {summary['digest']}; {summary['rows']} result rows.</p></body></html>\n")
    write_text(folder / "report.html", page, overwrite=True)
    return summary
