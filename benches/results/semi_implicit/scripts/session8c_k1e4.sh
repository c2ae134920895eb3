#!/bin/bash
# Session 8: the κ_V = 10⁴ pair of session8.sh again after the layout kept
# each cell's corners across topologies (32eca23; same trajectories to the
# bit). Usage as session8.sh.
BIN=$1; OUT=$2; SEEDS=${3:-"1 2 3 4 5 6"}
source <(sed -n '/^row()/,/^}/p' scan.sh)
START=$OUT/start500.vt3d; T=1
for seed in $SEEDS; do
  row s8c_implicit 10000 $seed 1e-3 --set integrator.kind=implicit
  row s8c_explicit 10000 $seed 2.5e-5
done
