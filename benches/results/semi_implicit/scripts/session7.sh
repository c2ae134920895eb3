#!/bin/bash
# Session 7: the semi-implicit default with dt_max = 3e-3 against explicit
# Euler at its largest stable and largest equal-accurate dt, side by side
# (the rows of one seed run one after another, so every method shares the
# machine's load alike). The references (explicit Euler at the smallest dt)
# are session 6's rows (session6*.sh) plus seeds 7-12 at κ_V = 10²
# (session7_ref.sh).
# Usage (from this folder): session7.sh BIN OUTDIR "SEEDS"   (rows appended to OUTDIR/results.csv)
BIN=$1; OUT=$2; SEEDS=${3:-"1 2 3 4 5 6"}
source <(sed -n '/^row()/,/^}/p' scan.sh)
START=$OUT/start500.vt3d; T=1
mkdir -p $OUT
[ -f $START ] || $BIN init --cells 500 --seed 3 --out $START > /dev/null
[ -f $OUT/results.csv ] || echo "method,kappa,seed,dt,cpu_s,status,t,steps,divisions,i_to_h,h_to_i,v" > $OUT/results.csv
for seed in $SEEDS; do
  row s7_implicit 100 $seed 1e-3 --set integrator.kind=implicit
  row s7_explicit 100 $seed 1e-3
  row s7_explicit 100 $seed 2e-3
  row s7_explicit 100 $seed 3e-3
  row s7_implicit_dtmax0.05 100 $seed 1e-3 --set integrator.kind=implicit --set integrator.dt_max=0.05
  row s7_implicit 1000 $seed 1e-3 --set integrator.kind=implicit
  row s7_explicit 1000 $seed 5e-4
  row s7_implicit 10000 $seed 1e-3 --set integrator.kind=implicit
  row s7_explicit 10000 $seed 2.5e-5
done
