# The documentation site: the pages of docs/ and an API reference built from the numpydoc
# docstrings by mkdocstrings. `mkdocs serve` to read it, `mkdocs build --strict -d DIR` to build
# it into DIR (CI does, in a scratch folder: the built site is never committed).
site_name: eomotion
site_description: Time- and energy-optimal point-to-point motion of servo axes
docs_dir: docs
theme:
  name: readthedocs

# Warnings fail `--strict`: a link to a missing page or anchor is an error. A link that leaves
# docs/ (../README.md, ../src/...) is kept as it is written (it works on the repository's web
# view) and checked against the repository instead, by .ci/mkdocs_hooks.py.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  nav:
    omitted_files: warn
    not_found: warn

hooks:
  - .ci/mkdocs_hooks.py

nav:
  - Design: design.md
  - Extending: extending.md
  - Models: models.md
  - MPC: mpc.md
  - Blocking: blocking.md
  - PEOS: peos.md
  - Rally: rally.md
  - Adaptive: adaptive.md
  - Identification: identify.md
  - Comparison: comparison.md
  - Benchmarks: benchmarks.md
  - Export: export.md
  - Study: study.md
  - Machines: machines.md
  - API reference:
      - eomotion: api/index.md
      - core: api/core.md
      - metering: api/metering.md
      - generators: api/generators.md
      - loop: api/loop.md
      - analysis: api/analysis.md
      - power: api/power.md
      - viz: api/viz.md
      - export: api/export.md
      - badminton: api/badminton.md
      - machines: api/machines.md
      - study: api/study.md

# Heading anchors as GitHub makes them, so that a link written for the repository's web view
# (`rally.md#vision-regimes---vision-rallysettingsvision`) finds its heading here too.
markdown_extensions:
  - toc:
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_submodules: true
            show_source: false
            members_order: source
            heading_level: 2
            show_root_heading: true
            show_if_no_docstring: false
            merge_init_into_class: true
            separate_signature: true
