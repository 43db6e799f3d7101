site_name: lfd-arena
site_description: A distributed evaluation harness for learning robustly from adversarial expert demonstrations on LunarLander.
docs_dir: docs
# every page is in the nav; the hook's own source is not a page
exclude_docs: |
  /hooks/
hooks:
  - docs/hooks/results_figures.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy

markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - pymdownx.superfences

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: false
            show_if_no_docstring: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            extensions:
              - docs/hooks/sphinx_roles.py:SphinxRoles

nav:
  - Overview: index.md
  - Commands: commands.md
  - Minari datasets: minari.md
  - Results:
      - results.md
      - The game against every attack: results-game.md
      - Every learner against every attack: results-every-attack.md
      - The game keeps the learner robust: results-tournament.md
      - The one-shot sweep: results-sweep.md
  - How it works:
      - The adversary: how-it-works/adversary.md
      - The learner: how-it-works/learner.md
      - The game: how-it-works/game.md
      - Distribution: how-it-works/distribution.md
      - Faults, resuming and bad input: how-it-works/faults.md
      - Recordings: how-it-works/recordings.md
      - The recording format: recording-format.md
  - Running on a cluster: cluster.md
  - Plug-ins: plugins.md
  - Security: security.md
  - Status: status.md
  - Tests: testing.md
  - Profiling: profiling.md
  - API reference:
      - api/index.md
      - components.learner: api/components-learner.md
      - components.attacks: api/components-attacks.md
      - components.types: api/components-types.md
      - recordings.reader: api/recordings-reader.md
      - recordings.writer: api/recordings-writer.md
      - harness.tournament.config: api/tournament-config.md
      - harness.tournament.run: api/tournament-run.md
      - harness.sweep.config: api/sweep-config.md
      - harness.sweep.run: api/sweep-run.md
      - harness.tournament.records: api/tournament-records.md
      - harness.tournament.match_records: api/tournament-match-records.md
      - harness.tournament.driver: api/tournament-driver.md
      - harness.sweep.results: api/sweep-results.md
      - harness.sweep.records: api/sweep-records.md
      - harness.sweep.driver: api/sweep-driver.md
      - harness.outputs: api/outputs.md
