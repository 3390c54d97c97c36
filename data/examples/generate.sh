#!/bin/sh
# Regenerates the two synthetic examples (exact commands; see README.md).
# Run from the repository root:   sh data/examples/generate.sh
# GEARFAULT may name a built binary instead of `cargo run --release --`.
set -eu
GF=${GEARFAULT:-"cargo run --release --quiet --"}
OUT=data/examples
B="--gearbox data/bench-gearbox.json"
# The full integration (`--no-periodic-shortcut`), as the examples were made
# before the periodic shortcut became the default of `simulate -o`.
$GF simulate $B --no-periodic-shortcut --input-rpm 35 --fault-degree 0   --seed 101 -o $OUT/bench-healthy.csv.gz
$GF simulate $B --no-periodic-shortcut --input-rpm 35 --fault-degree 0.4 --seed 102 -o $OUT/bench-faulty.csv.gz
