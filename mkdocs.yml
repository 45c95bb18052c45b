site_name: quadmpc
site_description: Fast nonlinear MPC (improved C/GMRES) for quadrotor trajectory tracking, and a general C/GMRES engine
docs_dir: docs
site_dir: build/site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - The engine: engine.md
  - rotorpy: rotorpy.md
  - Vehicles: vehicle.md
  - Export: export.md
  - Experiments: experiments.md
  - Interpretations of the paper: interpretations.md
  - Architecture: architecture.md
# The table script and its cache are the build's tools, not pages of the site.
exclude_docs: |
  tables.py
  __pycache__/
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
