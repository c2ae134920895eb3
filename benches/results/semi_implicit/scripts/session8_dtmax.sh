#!/bin/bash
# Session 8: the largest equal-accurate dt_max of the semi-implicit default at
# the published κ_V = 10² (3e-3 is equal, 0.05 — steps of ≈ 9e-3 — is not):
# dt_max = 4e-3 and 5e-3, seeds 1-12, against the session-7 reference rows
# (reference_1e-4, stiff_cells_s6_runs.csv and stiff_cells_s7_runs.csv).
# Usage (from this folder): session8_dtmax.sh BIN OUTDIR "SEEDS"   (rows appended to OUTDIR/results.csv)
DEFAULT_SEEDS="1 2 3 4 5 6 7 8 9 10 11 12"
source preamble.sh
for seed in $SEEDS; do
  for m in 4e-3 5e-3; do
    row s8_implicit_dtmax$m 100 $seed 1e-3 --set integrator.kind=implicit --set integrator.dt_max=$m
  done
done
