"""Monte-Carlo studies of the rally on Dask: spec, tasks, runner, report.

``eomotion study SPEC.toml --out DIR`` (:mod:`eomotion.cli.app`) reads a spec
(:mod:`.spec`), runs one pure task per (sample, level combination) (:mod:`.task`) on a
``dask.distributed`` cluster and stores the records as parquet parts (:mod:`.runner`), then
summarises and draws them from the stored results alone (:mod:`.report`). ``docs/study.md``.

Dask and pyarrow come with the extra ``eomotion[study]``, not with eomotion itself: without
them :mod:`.runner` and :mod:`.report` (which store and read the results) raise
``ModuleNotFoundError`` in one line naming it; :mod:`.spec` and :mod:`.task` need neither.
"""

from __future__ import annotations

import importlib.util

NEEDS = {"distributed": "dask.distributed", "pyarrow": "pyarrow"}
"""The modules a study runs and stores its results with (Dask's cluster, parquet), and their
names as a person knows them."""
EXTRA = "pip install 'eomotion[study]'"
"""What installs them."""


def missing() -> str:
    """What of :data:`NEEDS` is not installed, as the one line that says how to install it,
    or "" (nothing is imported: a lookup only)."""
    absent = [shown for name, shown in NEEDS.items() if _absent(name)]
    if not absent:
        return ""
    return (f"eomotion's study needs {' and '.join(absent)}, which eomotion installs only "
            f"with its extra [study]: {EXTRA}")


def require() -> None:
    """Raise ``ModuleNotFoundError`` (the line of :func:`missing`) if a study cannot run."""
    problem = missing()
    if problem:
        raise ModuleNotFoundError(problem, name=next(n for n in NEEDS if _absent(n)))


def _absent(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is None
    except (ImportError, ValueError):  # a broken install, or a module None in sys.modules
        return True
