#!/usr/bin/env bash
# Instructions per call (callgrind) of the VI's hot functions and of the bare-metal floor:
# load-independent numbers for regressions, for the planar crane and (spatial_*) the
# spatial crane. Usage: bash scripts/callgrind.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p vi_core --example hot_path
out=$(mktemp)
valgrind --tool=callgrind --callgrind-out-file="$out" \
    target/release/examples/hot_path >/dev/null 2>&1
reps=1000
callgrind_annotate --inclusive=yes "$out" | grep 'hot_path::count_' |
    awk -v reps="$reps" '{gsub(",", "", $1); n = $1 / reps;
        sub(/.*hot_path::count_/, "", $0); sub(/[ (].*/, "", $0);
        printf "%-22s %8.0f instructions per call\n", $0, n}'
rm -f "$out"
