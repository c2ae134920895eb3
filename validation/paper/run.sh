#!/usr/bin/env bash
# The paper's study on one machine: every set, replica by replica, so that a
# sweep stopped at any time has every point at about the same number of
# replicas (shard I/8 of a set is replica I of each of its points). Resumable:
# run it again and finished runs are skipped.
#
#   validation/paper/run.sh OUT [JOBS]      # OUT: the sweeps' folders, e.g. /scratch/paper
#
# Then `spheroid collect OUT/SET` for each set (validation/paper/collect.sh).
#
# The runs finished before, as validation/results/paper/runs/ records them
# (each run's config.toml and summary.json, each set's sweep.json), are
# copied into OUT first, so a fresh OUT resumes where the records stop.
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:?usage: validation/paper/run.sh OUT [JOBS]}"
jobs="${2:-2}"
bin="${SPHEROID:-target/release/spheroid}"
records=validation/results/paper/runs
if [ -d "$records" ]; then
  mkdir -p "$out"
  cp -rn "$records/." "$out/"
fi
sets=(gamma1 gamma_half gamma2 uniform sigma)
for rep in 0 1 2 3 4 5 6 7; do
  for s in "${sets[@]}"; do
    nice -n 19 "$bin" sweep "validation/paper/$s.toml" --out "$out/$s" \
      --shard "$rep/8" --jobs "$jobs" --quiet || echo "$s replica $rep: some runs failed (see $out/$s/*/rep0$rep/failed.txt)"
  done
done
