#!/bin/bash
# Session 8: the semi-implicit default with dt_max = 4e-3 against explicit
# Euler at its largest equal-accurate dt, side by side (the rows of one seed
# run one after another, so every method shares the machine's load alike).
# The references (explicit Euler at the smallest dt) are session 6's and 7's
# rows (stiff_cells_s6_runs.csv, stiff_cells_s7_runs.csv).
# Usage (from this folder): session8.sh BIN OUTDIR "SEEDS"   (rows appended to OUTDIR/results.csv)
BIN=$1; OUT=$2; SEEDS=${3:-"1 2 3 4 5 6"}
source <(sed -n '/^row()/,/^}/p' scan.sh)
START=$OUT/start500.vt3d; T=1
mkdir -p $OUT
[ -f $START ] || $BIN init --cells 500 --seed 3 --out $START > /dev/null
[ -f $OUT/results.csv ] || echo "method,kappa,seed,dt,cpu_s,status,t,steps,divisions,i_to_h,h_to_i,v" > $OUT/results.csv
for seed in $SEEDS; do
  row s8_implicit 100 $seed 1e-3 --set integrator.kind=implicit
  row s8_explicit 100 $seed 1e-3
  row s8_implicit 1000 $seed 1e-3 --set integrator.kind=implicit
  row s8_explicit 1000 $seed 5e-4
  row s8_implicit 10000 $seed 1e-3 --set integrator.kind=implicit
  row s8_explicit 10000 $seed 2.5e-5
done
