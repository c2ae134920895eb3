#!/bin/bash
BIN=$1; OUT=$2
source <(sed -n '/^row()/,/^}/p' scan.sh)
START=$OUT/start500.vt3d; T=1
for seed in 1 2 3; do
  row reference_1e-4 100 $seed 1e-4
  row implicit_rms_tol3e-3 10000 $seed 1e-3 --set integrator.kind=implicit --set integrator.error_norm=rms --set integrator.error_tol=3e-3
done
for seed in 4 5 6; do
  row explicit 10000 $seed 5e-5
  row implicit_rms 10000 $seed 1e-3 --set integrator.kind=implicit --set integrator.error_norm=rms
done
