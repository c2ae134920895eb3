#!/bin/bash
# Session 7, after the assembly rework (branch cost): the κ_V = 10⁴ pair of
# session7.sh again, side by side per seed. Usage as session7.sh.
BIN=$1; OUT=$2; SEEDS=${3:-"1 2 3 4 5 6"}
source <(sed -n '/^row()/,/^}/p' scan.sh)
START=$OUT/start500.vt3d; T=1
for seed in $SEEDS; do
  row s7b_implicit 10000 $seed 1e-3 --set integrator.kind=implicit
  row s7b_explicit 10000 $seed 2.5e-5
done
