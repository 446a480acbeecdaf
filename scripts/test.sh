#!/usr/bin/env bash
# All checks and tests: rustfmt, clippy (which also type-checks the benches and examples),
# ruff, mypy, cargo test (optimized, `ci` profile; plus the debug-assertion checks in a
# debug build), the Python package built in release mode, pytest, the .pyi stubs against
# the extension, and the documentation (warnings as errors, doctests, local links:
# scripts/docs.sh).
set -euo pipefail
. "$(dirname "$0")/env.sh"

cargo fmt --all --check
cargo clippy --workspace --all-targets -- -D warnings
ruff check python tests benches
mypy python/craneopt
cargo test -p vi_core --profile ci
cargo test -p vi_core --test vi_force_inputs   # debug build: the debug-assertion checks run
maturin develop --release -q
MPLBACKEND=Agg python -m pytest -q tests   # exit code 5 (no tests collected) fails too
python -m mypy.stubtest craneopt._core --allowlist .stubtest-allowlist
bash scripts/docs.sh
