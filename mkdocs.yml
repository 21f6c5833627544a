# The documentation site: `mkdocs build --strict` (tests/test_docs.py builds it so). The
# pages are docs/, plus the README as the home page and BENCHMARKS.md, which the hook adds
# and whose GitHub-relative links it rewrites (swingloop/docsite.py).
site_name: swingloop
site_description: Controller-in-the-loop emulation of power-system transient stability
docs_dir: docs
strict: true
hooks:
  - swingloop/docsite.py
theme:
  name: mkdocs
  highlightjs: false
  navigation_depth: 3
validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
    anchors: warn
markdown_extensions:
  - toc:
      permalink: true
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
  - tables
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            show_source: false
            show_root_heading: true
            heading_level: 2
            docstring_style: sphinx
nav:
  - Home: index.md
  - User guide:
      - Install: guide/install.md
      - Write a scenario: guide/scenarios.md
      - Put your controller in the loop: guide/controllers.md
      - Run from the command line: guide/commands.md
      - Script it from Python: guide/python-api.md
      - Run in real time: guide/realtime.md
      - Make the network misbehave: guide/channels.md
      - Run studies: guide/studies.md
      - Record, replay and view: guide/recording.md
      - Run another power system: guide/power-systems.md
      - Point a PDC at a run: C37118.md
      - Your controller as an FMU: FMU.md
      - How it is built: guide/architecture.md
      - What was done to break it: guide/reliability.md
      - Limits: guide/limits.md
  - Reference:
      - Commands: reference/commands.md
      - Python API: reference/api.md
      - The model and its parameters: MODEL.md
      - The wire contract: WIRE.md
      - The channel model: CHANNEL.md
      - PSS/E networks: NETWORKS.md
      - The two-area system: TWOAREA.md
  - Results:
      - Reproduction report: REPRODUCTION.md
      - Two-area results: TWOAREA_RESULTS.md
      - Benchmarks: BENCHMARKS.md
  - Writing these docs: contributing.md
