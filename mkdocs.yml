site_name: robodyn
site_description: Articulated robot dynamics in Python, from a URDF to a controller that works on the real arm.
docs_dir: docs
site_dir: site
use_directory_urls: false   # page.html, not page/: the built site opens from disk (file://)
strict: true
validation:            # with strict, each of these fails the build: broken pages, links and anchors
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  font: false          # no web fonts: the pages open offline (MathJax alone comes from a CDN when viewed)
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
  palette:
    - scheme: default

nav:
  - Home: index.md
  - User guide:
      - Getting started (models and frames): guide/getting-started.md
      - The manipulator equations: guide/manipulator-equations.md
      - Forward and inverse dynamics: guide/dynamics.md
      - Simulation and control: guide/control.md
      - Identification: guide/identification.md
      - Kinematic calibration: guide/calibration.md
      - Contact: guide/contact.md
      - Sim-to-real: guide/sim-to-real.md
      - Planning through contact: guide/planning.md
  - Conventions: conventions.md
  - How-tos for real hardware:
      - Recording an excitation log: howto/excitation-log.md
      - Measuring calibration poses: howto/calibration-poses.md
      - Validating before trusting: howto/validation.md
  - Troubleshooting: troubleshooting.md
  - Benchmarks: benchmarks.md
  - API reference:
      - reference/index.md
      - robodyn: reference/robodyn.md
      - robodyn.control: reference/control.md
      - robodyn.simulation: reference/simulation.md
      - robodyn.contact: reference/contact.md
      - robodyn.identification: reference/identification.md
      - robodyn.calibration: reference/calibration.md
      - robodyn.randomisation: reference/randomisation.md
      - robodyn.planning: reference/planning.md
      - robodyn.viewer: reference/viewer.md
      - robodyn.robots: reference/robots.md
      - robodyn.errors: reference/errors.md

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-chtml.js

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            show_if_no_docstring: true
            heading_level: 2
