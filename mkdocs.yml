# Documentation of pamix: `pip install ".[docs]" && mkdocs build --strict` (no Rust build
# needed: mkdocstrings reads the docstrings statically, it does not import pamix).
site_name: pamix
site_description: Optimal mix of passive and active control in structures
docs_dir: docs
site_dir: site
theme:
  name: readthedocs
nav:
  - Home: index.md
  - Walkthrough (notebook): walkthrough.md
  - Model files: model-files.md
  - Dynamic controllers (LQG): controllers.md
  - Models from OpenSees: opensees.md
  - Command line: cli.md
  - Results, pictures, python-control: results.md
  - Reproduction of the paper: reproduction.md
  - Validation: validation.md
  - Units: units.md
  - Lyapunov solves on wide spectra: lyapunov.md
  - Design sweeps: sweeps.md
  - Robustness: robustness.md
  - Performance: performance.md
  - Architecture: architecture.md
  - API reference: api.md
exclude_docs: |
  _hooks.py
hooks:
  - docs/_hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [python]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 3
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - tables
  - toc:
      permalink: true
