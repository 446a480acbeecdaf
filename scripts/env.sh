# Sourced by the other scripts: a project virtualenv with the build and test tools.
# Creates .venv on first use; later calls only activate it.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
    .venv/bin/python -m pip install -q --upgrade pip
fi
# shellcheck disable=SC1091
. .venv/bin/activate
python -m pip install -q "maturin>=1.9,<2" "numpy>=1.24" "scipy>=1.10" "matplotlib>=3.7" \
    "pytest>=7" "hypothesis>=6" "mypy>=1.8" ruff tqdm \
    "dask[distributed]" pyarrow  # the distributed extra: tests/test_studies.py
