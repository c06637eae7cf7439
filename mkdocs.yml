site_name: granular
site_description: 2-D granular dynamics (soft-contact DEM) for teaching and research
# Build: pip install -e ".[docs]" && mkdocs build --strict   (tests/test_docs.py does this too)
strict: true

theme:
  name: material
  # the system's fonts: the theme's default (Roboto) is fetched from Google Fonts by every page, and the
  # site must read offline with no request leaving it (tests/test_site_browser.py counts them)
  font: false
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      toggle: {icon: material/brightness-4, name: Light mode}

exclude_docs: |
  _ext/

hooks:
  - docs/_ext/hooks.py

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  # Code shown on a page straight from the source: a fenced block holding the snippet line
  # "granular/engine/reference.py:site-positions" (with the --8<-- marker) includes the lines between that
  # file's "[start:site-positions]" and "[end:site-positions]" comments (docs/concepts/reference-step.md).
  # Paths are relative to the repository root (mkdocs runs there); a missing file or section fails the build.
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
      dedent_subsections: true
  # ```mermaid blocks are shown as their source, not drawn: mkdocs-material would load Mermaid from a CDN
  # (unpkg.com), and no request may leave the site (tests/test_site_browser.py). GitHub draws them in the
  # .md files; the site has the same diagrams as figures (docs/concepts/reference-step.md, engines.md)
  - pymdownx.superfences

extra_javascript:
  - javascripts/mathjax.js
  # MathJax 3 served with the site (offline), copied in by docs/_ext/hooks.py from the docs extra
  # sphinx-mathjax-offline; no CDN. TeX input only (tex-chtml, not tex-mml-chtml): with the MathML input
  # too, the theme's re-typeset typeset the hidden MathML that MathJax adds for screen readers a second
  # time, and each formula was in the page twice (docs/javascripts/mathjax.js)
  - javascripts/mathjax/tex-chtml.js

plugins:
  - search
  - autorefs
  # The tutorials (tutorials/NN_*.py, jupytext percent scripts) are added to the docs as tutorials/NN_*.py
  # by docs/_ext/hooks.py and rendered here as notebooks, executed in fast mode (GRANULAR_FAST=1, set by
  # the hook) so that their output and figures are on the page; a tutorial that fails fails the build.
  # GRANULAR_DOCS_EXECUTE=0 mkdocs build skips the execution.
  - mkdocs-jupyter:
      include: ["tutorials/[0-9][0-9]_*.py"]
      ignore: ["*.md"]
      execute: true
      allow_errors: false
      include_source: true
      cache: false
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            extensions:
              - docs/_ext/griffe_rst.py
            heading_level: 2
            show_root_heading: true
            show_root_full_path: true
            show_source: true
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            filters: ["!^_"]

nav:
  - Home: index.md
  - Concepts:
      - Units and conventions: concepts/units-and-conventions.md
      - State layout: concepts/state-layout.md
      - The time step: concepts/time-step.md
      - The reference step, line by line: concepts/reference-step.md
      - Engines: concepts/engines.md
      - Contact laws: concepts/contact-laws.md
      - Grains: concepts/grains.md
      - Mixtures of sizes, grains in and out: concepts/populations-and-flow.md
      - Walls: concepts/walls.md
      - Boundaries: concepts/boundaries.md
      - Integrators: concepts/integrators.md
      - Protocols: concepts/protocols.md
  - Tutorials:
      - tutorials/index.md
      - 1. Two disks collide: tutorials/01_two_disks_collide.py
      - 2. Integrators: tutorials/02_integrators.py
      - 3. Building grains: tutorials/03_building_grains.py
      - 4. Pouring and packing: tutorials/04_pouring_and_packing.py
      - 5. The angle of repose: tutorials/05_angle_of_repose.py
      - 6. Reproducing Fig. 5: tutorials/06_reproduce_fig5.py
      - 7. Tilting and avalanches: tutorials/07_tilting_and_avalanches.py
      - 8. Writing a contact law: tutorials/08_custom_contact_law.py
      - 9. Writing a grain shape: tutorials/09_custom_grain_shape.py
      - 10. Force chains and order: tutorials/10_force_chains_and_order.py
      - 11. A silo discharges: tutorials/11_silo_discharge.py
      - 12. The Janssen column: tutorials/12_janssen_column.py
      - 13. Jamming: tutorials/13_jamming.py
      - 14. Shear and the friction law: tutorials/14_shear_rheology.py
  - How-to guides:
      - how-to/index.md
      - Write a grain shape: how-to/write-a-grain-shape.md
      - Write a contact law: how-to/write-a-contact-law.md
      - Write an integrator: how-to/write-an-integrator.md
      - Write a protocol: how-to/write-a-protocol.md
      - Look at a run in OVITO: how-to/look-at-a-run-in-ovito.md
      - Measure stresses and wall forces: how-to/measure-stresses-and-wall-forces.md
  - Teaching with granular: teaching.md
  - The paper: paper.md
  - Running the experiment: experiment.md
  - Running a sweep on a cluster: cluster.md
  - Which readings make the threshold (studies): study.md
  - Beyond the paper:
      - The silo and the Beverloo law: experiments/silo.md
      - The Janssen effect: experiments/janssen.md
      - Jamming: experiments/jam.md
      - Simple shear and mu(I): experiments/shear.md
  - The granular command: cli.md
  - Configuration files: configuration.md
  - Speed and accuracy: speed-and-accuracy.md
  - API reference:
      - Simulation and state: api/simulation.md
      - Engines: api/engine.md
      - Grains: api/grains.md
      - Contact laws: api/contact-laws.md
      - Walls and boundaries: api/walls.md
      - Integrators: api/integrators.md
      - Protocols: api/protocols.md
      - Analysis: api/analysis.md
      - Trajectories: api/trajectory.md
      - Experiments and sweeps: api/experiments.md
      - Configuration files: api/config.md
      - Testing: api/testing.md
      - Errors: api/errors.md
  - Development:
      - Architecture: development/architecture.md
      - Testing: development/testing.md
