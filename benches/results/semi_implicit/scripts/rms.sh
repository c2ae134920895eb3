#!/bin/bash
BIN=$1; OUT=$2
source <(sed -n '/^row()/,/^}/p' scan.sh)
START=$OUT/start500.vt3d; T=1
for k in 100 10000; do for seed in 1 2 3; do
  row implicit_rms $k $seed 1e-3 --set integrator.kind=implicit --set integrator.error_norm=rms
done; done
