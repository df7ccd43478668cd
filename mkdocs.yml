site_name: rrrt
site_description: Kinematics, dynamics and energy-optimal design of the 3-RRRT translational parallel robot
docs_dir: docs
site_dir: out/site
# The CLI reference, the API reference and the gallery's figures are generated at build time.
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
# A broken link or anchor is a warning, so --strict fails on it.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - Kinematics: kinematics.md
      - Dynamics: dynamics.md
      - Design (optimize): design.md
      - Pareto fronts (pareto): pareto.md
      - Workspace: workspace.md
      - Drives and sizing: drives.md
      - Catalogue drives: catalogue.md
      - Structure and accuracy: structure.md
      - Kinematic calibration: calibration.md
      - Simulation and exports: simulation.md
      - Planning: planning.md
      - Identification (regressor, identify): identification.md
      - Excitation trajectories: excitation.md
      - CasADi functions: casadi.md
  - Reference:
      - Command line: cli.md
      - Python API: api.md
      - Robot files: robot-files.md
      - Conventions: conventions.md
      - Files, environment and cache: files.md
      - Running on a cluster: cluster.md
  - Gallery: gallery.md
  - Performance: performance.md
  - Validation: validation.md
  - Contributing: contributing.md
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_root_heading: true
            show_root_full_path: false
            show_source: false
            heading_level: 3
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: false
            show_if_no_docstring: false
