#!/bin/bash
# Session 7: more replicas at κ_V = 10² (seeds 7-12): the reference (explicit
# Euler, dt = 1e-4), the default with dt_max = 3e-3 and with session 6's
# dt_max = 0.05. Usage as session7.sh.
BIN=$1; OUT=$2; SEEDS=${3:-"7 8 9 10 11 12"}
source <(sed -n '/^row()/,/^}/p' scan.sh)
START=$OUT/start500.vt3d; T=1
for seed in $SEEDS; do
  row implicit_dtmax3e-3 100 $seed 1e-3 --set integrator.kind=implicit --set integrator.dt_max=3e-3
  row reference_1e-4 100 $seed 1e-4
  row implicit_rms 100 $seed 1e-3 --set integrator.kind=implicit
done
