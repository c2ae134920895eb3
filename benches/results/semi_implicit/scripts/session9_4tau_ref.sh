#!/bin/bash
# Session 9: explicit Euler at smaller dt over the same 4 τ as session9_4tau.sh
# (same start, seeds, σ = 0.2), to tell which of its pairs is off where they
# differ: κ_V = 10² at 5e-4 and 1e-4, κ_V = 10³ at 2.5e-4 (5e-4 explodes
# within 4 τ) and 1.25e-4, κ_V = 10⁴ at 1.25e-5 (REF4_SEEDS, the slowest).
# Usage: session9_4tau_ref.sh BIN OUT [SEEDS]; rows ref_explicit.
source preamble.sh
T=4
for seed in $SEEDS; do
  row ref_explicit 100 $seed 5e-4
  row ref_explicit 100 $seed 1e-4
  row ref_explicit 1000 $seed 2.5e-4
  row ref_explicit 1000 $seed 1.25e-4
done
for seed in ${REF4_SEEDS:-$SEEDS}; do
  row ref_explicit 10000 $seed 1.25e-5
done
