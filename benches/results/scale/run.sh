#!/usr/bin/env bash
# Whole run-loop steps of large spheroids on one and two threads
# (examples/bench_scale_step: a generated aggregate prepared for 0.2 τ, the
# default configuration with σ = 0.2, 50 warm-up steps, then timed steps).
# From the repository root:
#   benches/results/scale/run.sh
# Writes benches/results/scale/scale.csv (one row per size and thread count).
set -euo pipefail
here=benches/results/scale
cargo build --release --quiet --example bench_scale_step
out="$here/scale.csv"
first=1
for spec in "2000 400" "10000 200" "30000 60" "100000 20"; do
  set -- $spec
  for threads in 1 2; do
    line=$(target/release/examples/bench_scale_step "$1" "$2" "$threads")
    echo "$line"
    if [ $first = 1 ]; then
      echo "$line" | tr ' ' '\n' | cut -d= -f1 | paste -sd, > "$out"; first=0
    fi
    echo "$line" | tr ' ' '\n' | cut -d= -f2 | paste -sd, >> "$out"
  done
done
