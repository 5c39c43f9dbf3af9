site_name: rodsde
site_description: Elastohydrodynamics of a driven elastic filament (bead chain with stretch, bend and twist elasticity, Rotne-Prager hydrodynamics and thermal noise), in JAX.
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: Light mode

markdown_extensions:
  - admonition
  - attr_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences

extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - mkdocs-jupyter:
      execute: false
      include: ["examples/*.ipynb"]
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            docstring_style: null
            show_root_heading: true
            show_root_full_path: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            show_bases: true
            heading_level: 2
            show_if_no_docstring: true
            merge_init_into_class: true
            filters: ["!^_"]
            show_attribute_values: false

nav:
  - Home: index.md
  - The model: model.md
  - Units: units.md
  - Which solver for which run: solvers.md
  - Running from the command line: running.md
  - Runs, observables and states: layers.md
  - Running at scale: scale.md
  - Long filaments and GPUs: large_n.md
  - The bifurcation diagram by continuation: continuation.md
  - Gallery: gallery.md
  - "Example: a first run in a notebook": examples/quickstart.ipynb
  - Studies:
      - "Fig. 1(a-d): time evolution": studies/fig1.md
      - Linear stability and omega_c: studies/stability.md
      - "Fig. 2(a): growth rate": studies/fig2a.md
      - "Fig. 1(g): stability diagram": studies/fig1g.md
      - "Subcriticality and hysteresis at T = 0": studies/hysteresis.md
      - "Fig. 2(b-d): propulsion and efficiency": studies/fig2_propulsion.md
      - "SDE convergence orders": studies/sde_convergence.md
      - "Fig. 1(e): thermal hysteresis": studies/fig1e.md
      - "Fig. 1(f): transition frequency": studies/fig1f.md
  - API:
      - Rod and parameters: api/rod.md
      - Frames and energy: api/frames.md
      - Mobility: api/mobility.md
      - Drives: api/drives.md
      - Shapes: api/shapes.md
      - Solvers: api/solvers.md
      - Observables: api/observables.md
      - Following runs: api/runs.md
      - Steady states and propulsion: api/steady.md
      - States and reductions: api/analysis.md
      - Results files and runs: api/io.md
      - Movies and export: api/viewing.md
      - Sweeps: api/sweeps.md
      - Linear stability: api/stability.md
      - Continuation and bifurcations: api/continuation.md
      - Equilibrium: api/equilibrium.md
