# The documentation site: `mkdocs build --strict` (CI, .ci/run) or `mkdocs serve`; pip install -c constraints.txt -e ".[docs]"
site_name: navgame
site_description: Red-teaming provably safe reactive navigation (navigation functions with moving obstacles)
docs_dir: docs
# docs/results links to ../results (the committed runs), so pages show their figures; their own report.md and
# CSVs stay files of the site, not pages
exclude_docs: |
  results/**/*.md
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - pymdownx.superfences
validation:
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
    anchors: warn
nav:
  - Overview: index.md
  - The benchmark: benchmark.md
  - The red team: red-team.md
  - The learned red team: learned-red-team.md
  - Robots: robots.md
  - Environments: environments.md
  - The navigation function: navigation-function.md
  - Performance: performance.md
  - Development: development.md
  - Architecture: ARCHITECTURE.md
  - Calibration:
      - swarm4: calibration.md
      - fig3: calibration_fig3.md
