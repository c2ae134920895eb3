#!/bin/bash
# Session 8: the semi-implicit default with dt_max = 4e-3 against explicit
# Euler at its largest equal-accurate dt, side by side (the rows of one seed
# run one after another, so every method shares the machine's load alike).
# The references (explicit Euler at the smallest dt) are session 6's and 7's
# rows (stiff_cells_s6_runs.csv, stiff_cells_s7_runs.csv).
# Usage (from this folder): session8.sh BIN OUTDIR "SEEDS"   (rows appended to OUTDIR/results.csv)
source preamble.sh
for seed in $SEEDS; do
  pairs $seed s8_
done
