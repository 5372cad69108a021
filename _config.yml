title: "Kicking with muscles"
author: "kicklib developers"
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns: [".venv", "_build", ".pytest_cache", ".ruff_cache", "tests", "html_tests", "benchmarks", "README.md", "**.ipynb_checkpoints"]

execute:
  execute_notebooks: force   # every build executes every notebook: no stale outputs
  timeout: 600
  allow_errors: false

parse:
  myst_enable_extensions: [amsmath, dollarmath, colon_fence, deflist]

bibtex_bibfiles:
  - book/references.bib

sphinx:
  extra_extensions:
    - sphinx-mathjax-offline
    - sphinx_exercise
    - sphinx_proof
  config:
    nb_execution_raise_on_error: true
    nb_execution_show_tb: true
    nb_ipywidgets_js: {}   # live widgets need a kernel; the static book shows frame players
    bibtex_reference_style: author_year
    html_show_copyright: false
    html_context:
      default_mode: light

html:
  use_repository_button: false
  use_issues_button: false

launch_buttons:
  thebe: false
  binderhub_url: ""
