# The documentation site: `make docs` (mkdocs build --strict into build/site).
# Everything is local: no web fonts, no CDN scripts, no external inventories.
site_name: stridemap
site_description: Exact return maps, Jacobians, fixed points and stability of legged-locomotion templates
site_dir: build/site
docs_dir: docs
use_directory_urls: false     # the site opens from the file system (build/site/index.html)
strict: true

exclude_docs: |
  *.py
  __pycache__/

theme:
  name: material
  font: false                 # the system fonts: no request to a font service
  features:
    - navigation.sections
    - navigation.top
    - toc.follow
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo
      toggle: {icon: material/brightness-4, name: dark mode}
    - scheme: slate
      primary: indigo
      toggle: {icon: material/brightness-7, name: light mode}

extra_css:
  - stylesheets/extra.css

markdown_extensions:
  - admonition
  - attr_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: ["."]        # the repository root: mkdocs runs there (make docs)
      check_paths: true

hooks:
  - docs/mkdocs_hooks.py   # links from the reports to repository files outside docs/

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs/griffe_docstrings.py:MarkdownDocstrings   # doctests as code, Sphinx roles as links
            docstring_style: numpy
            # the parser's warnings about non-numpy "name: text" parameter lists are not errors of
            # the site; set warnings: true to list them while editing docstrings
            docstring_options: {warnings: false}
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: true
            merge_init_into_class: true
            summary: true

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

nav:
  - Home: index.md
  - Guides:
      - Your own template: templates.md
      - Command line: cli.md
      - Conventions: conventions.md
      - Example templates and general strides: examples.md
      - Control: control-guide.md
      - The controlled robot: robot-guide.md
      - Parameter sweeps: sweeps.md
      - Architecture: architecture.md
      - Performance: performance.md
      - Known limits: limitations.md
      - Limits and failure behaviour: failures.md
  - Generated reports:
      - Reproduction of the thesis: reproduction.md
      - Control: control.md
      - Stability atlas and studies: studies.md
      - The walker: walker.md
      - The runner: runner.md
      - The monopod: monopod.md
      - A leg with mass: massive.md
      - The controlled robot: robot.md
      - Peer findings: peer_findings.md
      - Thesis errata: errata.md
  - API reference:
      - stridemap: api/index.md
      - stridemap.util: api/util.md
      - stridemap.core: api/core.md
      - stridemap.solvers: api/solvers.md
      - stridemap.control: api/control.md
      - stridemap.robot: api/robot.md
      - stridemap.sweeps: api/sweeps.md
      - stridemap.cli: api/cli.md
      - stridemap.derive: api/derive.md
      - stridemap.thesis: api/thesis.md
  - Changelog: changelog.md
