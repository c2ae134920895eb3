#!/bin/bash
# Session 8: the κ_V = 10⁴ pair of session8.sh again, rows TAG_implicit and
# TAG_explicit: TAG=s8b with session8.sh's build (dca916c), s8c after the
# layout kept each cell's corners across topologies (32eca23), s8d after the
# face check read the evaluations' areas (09bdf6f); the same trajectories to
# the bit. Usage as session8.sh, TAG in the environment.
source preamble.sh
for seed in $SEEDS; do
  row ${TAG:?set TAG}_implicit 10000 $seed 1e-3 --set integrator.kind=implicit
  row ${TAG}_explicit 10000 $seed 2.5e-5
done
