# The docs site (issue #28): `make docs` regenerates docs/scenario-keys.md from the
# parameter declarations, then builds this in strict mode (a broken link, anchor or
# reference fails the build); tests/test_docs.py builds it too.
site_name: standoff_mj
site_description: Multirotor standoff tracking in MuJoCo
docs_dir: docs
site_dir: site
strict: true

theme:
  name: readthedocs
  navigation_depth: 3

validation:
  nav:
    omitted_files: info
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
  - tables
  - fenced_code
  - admonition

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            members_order: source
            filters: ["!^_"]
            show_submodules: false
            show_if_no_docstring: true
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            merge_init_into_class: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Command line: cli.md
  - Architecture: architecture.md
  - Block contracts: contracts.md
  - Scenario keys: scenario-keys.md
  - Sensors and navigation: sensors-and-navigation.md
  - Rotors and air: rotors-and-air.md
  - Cooperative fleet: cooperative.md
  - Vision: vision.md
  - Live links: live-links.md
  - Offboard (MAVSDK, MAVLink): offboard.md
  - Foxglove (MCAP): foxglove.md
  - Faults in flight: faults.md
  - Cluster sweeps: cluster.md
  - Compiled kernels: compiled-kernels.md
  - Errata: errata.md
  - API reference:
      - Overview: api/index.md
      - standoff_mj.world: api/world.md
      - standoff_mj.sensing: api/sensing.md
      - standoff_mj.estimation: api/estimation.md
      - standoff_mj.guidance: api/guidance.md
      - standoff_mj.control: api/control.md
      - standoff_mj.faults: api/faults.md
      - standoff_mj.sim: api/sim.md
      - standoff_mj.config: api/config.md
      - standoff_mj.app: api/app.md
      - standoff_mj.envs: api/envs.md
      - standoff_mj.links: api/links.md
      - standoff_mj.offscreen: api/offscreen.md
      - standoff_mj.viz: api/viz.md
