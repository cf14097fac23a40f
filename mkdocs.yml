# The documentation site: `make docs` builds it into site/ (site/index.html).
# The API reference (docs/api/) is rendered from the docstrings by mkdocstrings,
# which reads the source statically (griffe): building needs the docs extra, not
# MuJoCo. tests/apps/test_docs.py builds it with --strict.
site_name: zmpgait
site_description: ZMP-planned, GA-evolved trot gaits for a simulated Sony AIBO ERS-7
docs_dir: docs
site_dir: site
# The site is read from disk too (open site/index.html, no server): every link
# names its page's .html file, not a folder. Search needs a server (its index is
# fetched by a Web Worker, which browsers refuse under file://): mkdocs serve.
use_directory_urls: false
# The Griffe extension and the MathML hook beside the pages are code, not pages.
exclude_docs: |
  *.py
  __pycache__/

theme:
  name: material
  # No web fonts (Google Fonts): the system's fonts, so a page needs no network.
  font: false
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - toc.follow
    - content.code.copy
    - search.highlight
  palette:
    - media: "(prefers-color-scheme: light)"
      scheme: default
      toggle: {icon: material/brightness-7, name: Dark mode}
    - media: "(prefers-color-scheme: dark)"
      scheme: slate
      toggle: {icon: material/brightness-4, name: Light mode}

# Every link and anchor between pages is checked; --strict turns these into errors.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Using zmpgait:
      - The default trot: walking.md
      - Commands: commands.md
      - Python API: python-api.md
      - Fitness, metrics and gait files: fitness-and-gaits.md
      - Gymnasium environment: gym.md
  - The method:
      - The method: method.md
      - The simulated ERS-7: robot.md
      - The ZMP-planned trot: zmp.md
      - On a real ERS-7: real-robot.md
      - The robot in the loop: robot-loop.md
      - Gait evolution: evolution.md
      - Calibration: calibration.md
  - Results:
      - The paper's experiments: results.md
      - Robust fitness: robust.md
      - Performance: performance.md
  - Development:
      - Architecture: architecture.md
      - Layout and tests: development.md
  - API reference:
      - api/index.md
      - base: api/base.md
      - robot: api/robot.md
      - sim: api/sim.md
      - zmp: api/zmp.md
      - gait: api/gait.md
      - measure: api/measure.md
      - evolution: api/evolution.md
      - experiments: api/experiments.md
      - bench: api/bench.md
      - outputs: api/outputs.md
      - apps: api/apps.md

markdown_extensions:
  - abbr
  - admonition
  - attr_list
  - def_list
  - footnotes
  - md_in_html
  - tables
  - toc:
      permalink: true
      # GitHub's anchors (Unicode letters kept), which the pages link to.
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format

# The maths ($...$, $$...$$): pymdownx.arithmatex marks it, and the hook turns
# it into MathML when the site is built (latex2mathml), which browsers show
# natively: no MathJax, no script, no network. A formula it cannot convert
# fails the build.
hooks:
  - docs/tex_to_mathml.py

extra_css:
  - stylesheets/mathml.css

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            # The docstrings: Google-style sections, Sphinx roles rewritten to
            # cross-references by docs/sphinx_roles.py.
            docstring_style: google
            docstring_section_style: table
            docstring_options:
              # A Returns: section is one description wrapped over lines.
              returns_multiple_items: false
              ignore_init_summary: true
            extensions:
              - docs/sphinx_roles.py:SphinxRoles
            # Headings: one per module (level 2 under the stage's title).
            heading_level: 2
            show_root_heading: true
            show_root_full_path: true
            show_object_full_path: false
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            show_labels: true
            # What is shown: every public member (dataclass fields and methods
            # without a docstring too, with their signatures) in the order of
            # the source; the source itself is in src/, and the page's table of
            # contents lists the members (no summary tables, which would cut
            # wrapped summary sentences at their first line).
            members_order: source
            filters: ["!^_[^_]", "!^__all__$"]
            show_if_no_docstring: true
            merge_init_into_class: true
            show_submodules: false
            summary: false
            show_source: false
            # Signatures: annotated, on their own line, types linked.
            show_signature: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            line_length: 88
            modernize_annotations: false
            show_bases: true
