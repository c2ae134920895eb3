#!/bin/bash
# Session 9: the stiff-cells pairs over 4 τ instead of 1, so that the cost a
# run has whatever its integrator (reading the start, the final files and
# pictures: a run of 0.001 τ, rows fixed_*) is a small part of the CPU
# seconds. Per seed, one after another: the semi-implicit default and explicit
# Euler at its largest equal-accurate dt (1e-3, 5e-4, 2.5e-5 for κ_V = 10²,
# 10³, 10⁴). Usage: session9_4tau.sh BIN OUT [SEEDS]; pairs.py OUT/results.csv
# summarizes.
source preamble.sh
for seed in $SEEDS; do
  T=0.001 row fixed_implicit 10000 $seed 1e-3 --set integrator.kind=implicit
  T=0.001 row fixed_explicit 10000 $seed 2.5e-5
  T=4
  pairs $seed ""
done
