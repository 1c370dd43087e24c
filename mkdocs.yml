site_name: darkdrawer
site_description: Find an object in a dark drawer by touch, given its picture.
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
    - toc.follow

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The task and the hand: task.md
  - Datasets: datasets.md
  - The paper's experiments: paper.md
  - Methods: methods.md
  - The drawer and the envs: drawer.md
  - Learned exploration: exploration.md
  - Protocol: protocol.md
  - Results: results.md
  - Selection log: selection-log.md
  - Architecture: architecture.md
  - Testing: testing.md
  - API reference: api.md
  - Changelog: changelog.md

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:  # --8<-- "path": a file of the repository read into a page
      base_path: [.]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            allow_inspection: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            docstring_style: google
            members_order: source
            filters: ["!^_"]
            heading_level: 2
