"""Monte-Carlo studies of the rally on Dask: spec, tasks, runner, report.

``eomotion study SPEC.toml --out DIR`` (:mod:`eomotion.cli`) reads a spec
(:mod:`.spec`), runs one pure task per (sample, level combination) (:mod:`.task`) on a
``dask.distributed`` cluster and stores the records as parquet parts (:mod:`.runner`), then
summarises and draws them from the stored results alone (:mod:`.report`). ``docs/study.md``.
"""
