# Sourced by the session-8 and -9 scripts (from this folder): BIN, OUT and SEEDS from
# their arguments (SEEDS defaults to $DEFAULT_SEEDS, else 1-6), the row()
# function of scan.sh, the 499-cell start (made once in OUT) and the results
# header. T (the simulated time, τ) defaults to 1.
BIN=$1; OUT=$2; SEEDS=${3:-${DEFAULT_SEEDS:-"1 2 3 4 5 6"}}
source <(sed -n '/^row()/,/^}/p' scan.sh)
START=$OUT/start500.vt3d; T=${T:-1}
mkdir -p $OUT
[ -f $START ] || $BIN init --cells 500 --seed 3 --out $START > /dev/null
[ -f $OUT/results.csv ] || echo "method,kappa,seed,dt,cpu_s,status,t,steps,divisions,i_to_h,h_to_i,v" > $OUT/results.csv
# One seed's side-by-side pairs (the semi-implicit default, then explicit
# Euler at its largest equal-accurate dt of the 1-τ tables) as rows
# PREFIXimplicit and PREFIXexplicit: pairs SEED PREFIX.
pairs() {
  local seed=$1 p=$2
  row ${p}implicit 100 $seed 1e-3 --set integrator.kind=implicit
  row ${p}explicit 100 $seed 1e-3
  row ${p}implicit 1000 $seed 1e-3 --set integrator.kind=implicit
  row ${p}explicit 1000 $seed 5e-4
  row ${p}implicit 10000 $seed 1e-3 --set integrator.kind=implicit
  row ${p}explicit 10000 $seed 2.5e-5
}
