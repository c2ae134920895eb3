#!/bin/bash
# Session 6: the direct step with CG on S, against explicit Euler, and
# explicit Euler at half its largest stable dt (is the reference converged?).
# Usage (from this folder): session6.sh BIN OUTDIR   (rows appended to OUTDIR/results.csv)
BIN=$1; OUT=$2
source <(sed -n '/^row()/,/^}/p' scan.sh)
START=$OUT/start500.vt3d; T=1
mkdir -p $OUT
[ -f $START ] || $BIN init --cells 500 --seed 3 --out $START > /dev/null
[ -f $OUT/results.csv ] || echo "method,kappa,seed,dt,cpu_s,status,t,steps,divisions,i_to_h,h_to_i,v" > $OUT/results.csv
for seed in 1 2 3 4 5 6; do
  row implicit_rms 10000 $seed 1e-3 --set integrator.kind=implicit
  row explicit 10000 $seed 5e-5
  row explicit_half 10000 $seed 2.5e-5
  row implicit_max 10000 $seed 1e-3 --set integrator.kind=implicit --set integrator.error_norm=max
done
for seed in 1 2 3 4 5 6; do
  row implicit_rms 1000 $seed 1e-3 --set integrator.kind=implicit
  row explicit 1000 $seed 5e-4
  row explicit_half 1000 $seed 2.5e-4
  row implicit_rms 100 $seed 1e-3 --set integrator.kind=implicit
  row explicit 100 $seed 3e-3
  row reference 100 $seed 1e-3
  row reference_1e-4 100 $seed 1e-4
done
