#!/bin/bash
# Session 9: the semi-implicit step with integrator.dt_max = 2e-3 (half the
# default) at κ_V = 10³ and 10⁴ over the same 4 τ as session9_4tau.sh, where
# the default's rearrangement counts differ from explicit Euler's.
# Usage: session9_4tau_dtmax.sh BIN OUT [SEEDS]; rows implicit_dtmax2e-3.
source preamble.sh
T=4
for seed in $SEEDS; do
  row implicit_dtmax2e-3 1000 $seed 1e-3 --set integrator.kind=implicit --set integrator.dt_max=2e-3
  row implicit_dtmax2e-3 10000 $seed 1e-3 --set integrator.kind=implicit --set integrator.dt_max=2e-3
done
