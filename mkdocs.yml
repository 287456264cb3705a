site_name: cogmodel
site_description: Computational-rationality models of human eye movements in multi-agent tasks
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow
  palette:
    - scheme: default
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      toggle: {icon: material/brightness-4, name: Light mode}
hooks:
  - docs/hooks/config_reference.py
exclude_docs: |
  hooks/
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
validation:
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
nav:
  - Get started: index.md
  - Which tool for which question: tools.md
  - The model: model.md
  - Configuration: configuration.md
  - Training: training.md
  - Evaluation and figures: evaluation.md
  - Sweeps and fits: sweeps.md
  - Inference: inference.md
  - People play B: play.md
  - The environment in Python: environment.md
  - Benchmarks: benchmarks.md
  - Results: results.md
  - Decisions: decisions.md
  - Architecture: architecture.md
  - API reference:
      - cogmodel.env: api/env.md
      - cogmodel.agent: api/agent.md
      - cogmodel.train: api/train.md
      - cogmodel.fit: api/fit.md
      - cogmodel.infer: api/infer.md
      - cogmodel.vision: api/vision.md
      - cogmodel.config: api/config.md
      - The apps' checks: api/checks.md
      - cogmodel.episodes: api/episodes.md
      - cogmodel.references: api/references.md
      - cogmodel.evaluate: api/evaluate.md
      - cogmodel.play: api/play.md
