#!/bin/bash
# Session 6: is explicit Euler at 2.5e-5 converged at κ_V = 10⁴? The same
# runs at 1.25e-5. Usage (from this folder): session6b.sh BIN OUTDIR
BIN=$1; OUT=$2
source <(sed -n '/^row()/,/^}/p' scan.sh)
START=$OUT/start500.vt3d; T=1
for seed in 1 2 3 4 5 6; do
  row explicit_quarter 10000 $seed 1.25e-5
done
