# The documentation site: `mkdocs build --strict` (pip install -e '.[docs]').
site_name: lmpgran
site_description: LAMMPS granular simulations of dense 2D flows, and their analysis, in Python
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections

nav:
  - Home and quick start: index.md
  - Units and physics: physics.md
  - The command line: cli.md
  - Scenes and their decks: scenes.md
  - Wall scenes (PSG, PF): walls.md
  - Extra deck commands and callbacks: extending.md
  - Studies and HPC: hpc.md
  - Statistics convention: statistics.md
  - Tutorial: tutorial.ipynb
  - Reproduce report (quick): report-quick/report.md
  - Reproduce report (medium): report-medium/report.md
  - Speed against error: performance.md
  - Accuracy and time to precision: accuracy.md
  - API reference:
      - lmpgran: api/lmpgran.md
      - lmpgran.scenes: api/scenes.md
      - lmpgran.stats: api/stats.md
      - lmpgran.rundir.dumps: api/io.md
      - lmpgran.analysis: api/analysis.md
      - lmpgran.continuum: api/continuum.md

# Renders the example decks from the templates at build time (so they never drift) and lists
# the top-level API from lmpgran.__all__.
hooks:
  - tools/mkdocs_hooks.py

exclude_docs: |
  figures/*.py

plugins:
  - search
  - mkdocs-jupyter:
      execute: false          # stored executed; tests/test_tutorial.py executes it again
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            heading_level: 2
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
