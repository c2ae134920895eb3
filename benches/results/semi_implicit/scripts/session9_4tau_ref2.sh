#!/bin/bash
# Session 9: explicit Euler at κ_V = 10⁴ and dt = 6.25e-6 over the same 4 τ
# (seeds 1-3 by default), to check the 1.25e-5 reference of
# session9_4tau_ref.sh, which 2.5e-5 does not match. Rows ref_explicit.
# Usage: session9_4tau_ref2.sh BIN OUT [SEEDS]
DEFAULT_SEEDS="1 2 3"
source preamble.sh
T=4
for seed in $SEEDS; do
  row ref_explicit 10000 $seed 6.25e-6
done
