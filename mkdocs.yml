# The documentation site: `pip install -e '.[docs]' && mkdocs serve` (or `mkdocs build --strict`,
# as .ci/run does: a broken link, reference or docstring warning fails the build).
site_name: rover-nfs
site_description: Mission planner for ArduPilot ground rovers
strict: true
# Page links end in .html, so that site/index.html can be opened from the disk as it is.
use_directory_urls: false
# Links to a missing page or heading are warnings, and so fail the strict build.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
# The griffe extension that renders the docstrings' reST habits is the build's, not a page.
exclude_docs: |
  griffe_rest.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - User guide:
      - Getting started: guide/getting-started.md
      - Field runs: guide/field-runs.md
      - The radio: guide/radio.md
      - Planning: guide/planning.md
      - Maps and formats: guide/maps.md
      - Missions and fences: guide/missions.md
      - Transfers: guide/transfers.md
      - The simulated rover: guide/simulated-rover.md
      - Exit codes: guide/exit-codes.md
  - Commands:
      - demo: commands/demo.md
      - plan: commands/plan.md
      - mission: commands/mission.md
      - upload: commands/upload.md
      - download: commands/download.md
      - clear: commands/clear.md
      - run: commands/run.md
      - sitl: commands/sitl.md
      - ports: commands/ports.md
      - map: commands/map.md
  - API reference:
      - rover_nfs: reference/index.md
      - rover_nfs.run: reference/run.md
      - rover_nfs.link: reference/link.md
      - rover_nfs.mission: reference/mission.md
      - rover_nfs.maps: reference/maps.md
      - rover_nfs.planning: reference/planning.md
      - rover_nfs.protocol: reference/protocol.md
      - sitl: reference/sitl.md
  - Design: design.md
  - Benchmarks: benchmarks.md
  - Changelog: changelog.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/griffe_rest.py:RestToMarkdown
            # The docstrings are prose, some with numpy-style Parameters/Raises sections;
            # docs/griffe_rest.py turns their doctests, literal blocks and reST roles into
            # Markdown first.
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
