# The documentation site: docs/ and the public API (mkdocstrings, numpydoc docstrings).
# Build it with `mkdocs build --strict` (scripts/test does, so a broken link or a page left
# out of the navigation fails the tests); serve it locally with `mkdocs serve`.
site_name: lfsmc
site_description: Leader-follower formation control of differential-drive robots with second-order sliding modes
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [python]
          options:
            docstring_style: numpy
            members_order: source
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            filters: ["!^_"]

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Using lfsmc:
      - Scenario files: scenario.md
      - Metrics: metrics.md
      - Sweeps and studies: studies.md
      - Formations: formations.md
      - Animations: animation.md
      - Integration (step API, IR-SIM, python-control, MCAP): integration.md
      - Comparing controllers: comparison.md
  - The model:
      - Model and laws: model.md
      - The singular bearing: singularity.md
      - Robust law variants: robustness.md
      - Safety filter: safety.md
      - Delays, links and loss: networks.md
      - The paper's experiment: experiment.md
  - Engineering:
      - Architecture: architecture.md
      - Determinism: determinism.md
      - Benchmarks: benchmarks.md
  - API reference:
      - lfsmc: api/lfsmc.md
      - lfsmc.scenario: api/scenario.md
      - lfsmc.simulate: api/simulate.md
      - lfsmc.sweep: api/sweep.md
      - lfsmc.control: api/control.md
      - lfsmc.formation: api/formation.md
      - lfsmc.tune and lfsmc.compare: api/tune.md
      - lfsmc.adapters: api/adapters.md
      - Plots, animations, exports: api/output.md
      - lfsmc.errors: api/errors.md
