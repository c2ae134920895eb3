#!/bin/bash
# Session 8: the κ_V = 10⁴ pair of session8.sh again after the layout kept
# each cell's corners across topologies (32eca23: rows s8c_*), and after the
# face check read the evaluations' areas (TAG=s8d); same trajectories to the
# bit. Usage as session8.sh (TAG=name prefix, default s8c).
BIN=$1; OUT=$2; SEEDS=${3:-"1 2 3 4 5 6"}
source <(sed -n '/^row()/,/^}/p' scan.sh)
START=$OUT/start500.vt3d; T=1
for seed in $SEEDS; do
  row ${TAG:-s8c}_implicit 10000 $seed 1e-3 --set integrator.kind=implicit
  row ${TAG:-s8c}_explicit 10000 $seed 2.5e-5
done
