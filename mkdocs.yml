site_name: headroom
site_description: Simulation testbed for head-mounted microphone arrays
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
  - pymdownx.arithmatex
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: numpy
            show_submodules: true
            filters: ["!^_"]
            show_source: false
            heading_level: 2
            members_order: source
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorial: tutorial.md
  - How-to guides:
      - Plugins (methods, metrics, localisers, engines, scene generators, heads): howto/plugins.md
      - SOFA heads: howto/sofa.md
      - A positions file: howto/positions.md
      - The Dask batch: howto/batch.md
      - The cache: howto/cache.md
      - Streaming: streaming.md
      - Exports: exports.md
      - Heads from meshes (BEM): bem_head.md
  - Scenario reference: scenarios.md
  - API reference:
      - Conventions: api/conventions.md
      - sim.head: api/head.md
      - sim.signals: api/signals.md
      - sim.metrics: api/metrics.md
      - sim.radiation: api/radiation.md
      - sim.room: api/room.md
      - sim.motion: api/motion.md
      - beamforming: api/beamforming.md
      - sim.localize: api/localize.md
      - sim.scenario: api/scenario.md
      - sim.scene: api/scene.md
      - sim.evaluate: api/evaluate.md
      - sim.study: api/study.md
      - sim.batch: api/batch.md
      - sim.robustness: api/robustness.md
      - sim.stream: api/stream.md
      - sim.export: api/export.md
  - Gallery: gallery.md
  - Measurements: measurements.md
