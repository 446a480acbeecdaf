#!/usr/bin/env bash
# Builds the documentation site into docs/_build/html (warnings are errors), runs every
# doctest (tutorials, docstrings, the README's snippet) and checks the site's local links.
# Works from a clean clone: the doc tools go into the project venv (scripts/env.sh) and the
# extension is built if it is not importable. Extra arguments go to the HTML sphinx-build.
set -euo pipefail
. "$(dirname "$0")/env.sh"   # cd's to the repository root
python -m pip install -q "sphinx>=8,<10" "sphinx-gallery>=0.19,<0.23" "myst-parser>=4,<6" \
    "pydata-sphinx-theme>=0.16,<0.26"
ruff check docs examples   # the gallery sources and the build helpers
python -c "import craneopt._core" 2>/dev/null || maturin develop --release -q

export MPLBACKEND=Agg
start=$SECONDS
# -E: a fresh environment, so every page (and the gallery) is checked on each run.
# run_stale_examples: execute the gallery even where a previous build cached it.
python -m sphinx -E -W --keep-going -q -b html -D sphinx_gallery_conf.run_stale_examples=True \
    docs docs/_build/html "$@"
python -m sphinx -W --keep-going -q -b doctest docs docs/_build/doctest
python docs/check_links.py docs/_build/html
python -m pytest -q tests/test_readme.py   # the README's snippet prints what it claims
echo "docs: built and checked in $((SECONDS - start)) s: docs/_build/html/index.html"
