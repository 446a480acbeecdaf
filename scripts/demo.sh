#!/usr/bin/env bash
# Install craneopt (release build) into .venv and run the paper's crane RHC experiment in
# simulation; figures and the animation go to ./out.
set -euo pipefail
. "$(dirname "$0")/env.sh"
python -m pip install -q ".[all]"  # figures: matplotlib; --plant continuous: scipy
craneopt demo --out out "$@"
