#!/bin/bash
# Session 6: a tighter error tolerance (3e-4) for the semi-implicit default,
# at κ_V = 10² and 10⁴. Usage (from this folder): session6c.sh BIN OUTDIR
BIN=$1; OUT=$2
source <(sed -n '/^row()/,/^}/p' scan.sh)
START=$OUT/start500.vt3d; T=1
for seed in 1 2 3 4 5 6; do
  row implicit_rms_tol3e-4 100 $seed 1e-3 --set integrator.kind=implicit --set integrator.error_tol=3e-4
  row implicit_rms_tol3e-4 10000 $seed 1e-3 --set integrator.kind=implicit --set integrator.error_tol=3e-4
done
