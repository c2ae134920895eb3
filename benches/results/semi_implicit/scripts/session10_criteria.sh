#!/bin/bash
# Session 10: the semi-implicit default with the new rejection rules (a thin
# face, width 2|a|/L_max below 2 ℓ_th, may flip; an edge's reversal fails a
# trial only when the edge started at least ℓ_th long and is no edge of a
# triangle) on the session-9 stiff-cells setup at κ_V = 10² (4 τ, the
# 499-cell start, σ = 0.2), against the session-9 rows of the same seeds.
# Usage: session10_criteria.sh BIN OUT [SEEDS]; two seeds at a time.
source preamble.sh
T=4
for seed in $SEEDS; do
  row implicit_s10 100 $seed 1e-3 --set integrator.kind=implicit &
  if (( seed % 2 == 0 )); then wait; fi
done
wait
