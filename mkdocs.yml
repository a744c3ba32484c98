site_name: hysfuzz
site_description: Adaptive fuzzy control of nonlinear systems with backlash-like hysteresis
docs_dir: docs
strict: true

theme:
  name: material
  font: false  # the system's fonts: no Google Fonts request, the site reads offline
  features:
    - navigation.sections
    - content.code.copy

hooks:
  - tools/mkdocs_hooks.py

plugins:
  - search
  - mkdocs-jupyter:
      include: ["*.ipynb"]
      execute: false
      cache: false
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            extensions:
              - tools/griffe_rst.py:ReSTRoles
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            summary: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            filters: ["!^_"]

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details

extra_css:
  - stylesheets/extra.css

extra_javascript:
  - javascripts/mathjax.js
  - javascripts/mathjax/tex-mml-chtml.js

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Theory in brief: theory.md
  - User guide:
      - Plants: guide/plants.md
      - Hysteresis models: guide/hysteresis.md
      - Fuzzy bases: guide/fuzzy.md
      - Controllers: guide/controllers.md
      - Simulation modes: guide/simulation.md
      - Command line: guide/cli.md
      - Your own plant: guide/own-plant.md
      - Tune live (hysfuzz.tune): guide/tune.md
      - Adaptive backstepping (ABC): abc.md
      - How sgn(du/dt) is obtained: direction.md
      - Wang's projection: projection.md
      - Actuator limits: limits.md
      - Output feedback (only y measured): output-feedback.md
  - Hysteresis models:
      - Overview: hysteresis/README.md
      - Backlash-like (the paper's): hysteresis/backlash_like.md
      - Bouc-Wen: hysteresis/bouc_wen.md
      - Generalised Duhem: hysteresis/duhem.md
      - Prandtl-Ishlinskii: hysteresis/prandtl_ishlinskii.md
      - Plain backlash (play): hysteresis/backlash.md
      - Dead zone: hysteresis/dead_zone.md
      - Robustness study: hysteresis/study.md
  - Notebooks:
      - The hysteresis model: notebooks/01_hysteresis.ipynb
      - Design checks: notebooks/02_design_checks.ipynb
      - IAFC on example 1: notebooks/03_iafc_example1.ipynb
      - IAFC against ABC: notebooks/04_comparison.ipynb
      - C code generation: notebooks/05_codegen.ipynb
      - Other hysteresis models: notebooks/06_hysteresis_models.ipynb
      - Your own plant: notebooks/07_own_plant.ipynb
      - Output feedback: notebooks/08_output_feedback.ipynb
      - Identification: notebooks/09_identification.ipynb
      - Tune live: notebooks/10_tune.ipynb
  - Differences from the paper: differences.md
  - Modelling choices: modelling-choices.md
  - Reproduction results: results.md
  - Code generation: codegen.md
  - Failure modes: failure-modes.md
  - Sweeps: sweep.md
  - Identification: identification.md
  - Performance: performance.md
  - Architecture: architecture.md
  - API reference:
      - Index: api.md
      - hysfuzz: api/hysfuzz.md
      - hysfuzz.hysteresis: api/hysteresis.md
      - hysfuzz.fuzzy: api/fuzzy.md
      - hysfuzz.design: api/design.md
      - hysfuzz.plant: api/plant.md
      - hysfuzz.reference: api/reference.md
      - hysfuzz.controllers: api/controllers.md
      - hysfuzz.estimation: api/estimation.md
      - hysfuzz.scenario: api/scenario.md
      - hysfuzz.examples: api/examples.md
      - hysfuzz.scenario_loader: api/scenario_loader.md
      - hysfuzz.design_report: api/design_report.md
      - hysfuzz.interop: api/interop.md
      - hysfuzz.simulation: api/simulation.md
      - hysfuzz.reproduction: api/reproduction.md
      - hysfuzz.plots: api/plots.md
      - hysfuzz.codegen: api/codegen.md
      - hysfuzz.sweeps: api/sweeps.md
      - hysfuzz.study: api/study.md
      - hysfuzz.identification: api/identification.md
      - hysfuzz.excitation: api/excitation.md
      - hysfuzz.tuning: api/tuning.md
      - hysfuzz.errors: api/errors.md
