#!/bin/bash
# Stiff cells: explicit Euler at its largest stable dt against the semi-implicit default.
# Usage: scan.sh BIN OUTDIR
BIN=$1; OUT=$2; mkdir -p $OUT
START=$OUT/start500.vt3d
[ -f $START ] || $BIN init --cells 500 --seed 3 --out $START > /dev/null
T=${T:-1}
row() { # name kappa seed dt extra...
  local name=$1 k=$2 seed=$3 dt=$4; shift 4
  local d=$OUT/$name-k$k-s$seed
  rm -rf $d
  /usr/bin/time -f "%U" -o $d.time $BIN run --quiet --out $d --set mesh.initial=$START --set run.t_max=$T --set mechanics.kappa_v=$k --set integrator.dt=$dt --set seed=$seed --set activity.sigma=0.2 "$@" > /dev/null 2>&1
  local u=$(tail -1 $d.time)
  python3 - "$d" "$name" "$k" "$seed" "$dt" "$u" >> $OUT/results.csv <<'PY'
import json,sys,csv
d,name,k,seed,dt,u=sys.argv[1:]
try:
    s=json.load(open(d+"/summary.json"))
except Exception as e:
    print(f"{name},{k},{seed},{dt},{u},missing,,,,,,"); sys.exit()
c=s
rows=list(csv.DictReader(open(d+"/timeseries.csv")))
last=rows[-1] if rows else {}
print(f"{name},{k},{seed},{dt},{u},{s.get('status')},{s.get('t')},{c.get('steps')},{c.get('divisions')},{c.get('i_to_h')},{c.get('h_to_i')},{s.get('v')}")
PY
}
echo "method,kappa,seed,dt,cpu_s,status,t,steps,divisions,i_to_h,h_to_i,v" > $OUT/results.csv
for k in ${KAPPAS:-100 1000 10000}; do
  case $k in 100) dts="3e-3 2e-3 1e-3";; 1000) dts="1e-3 5e-4 3e-4 2e-4 1e-4";; 10000) dts="1e-4 5e-5 3e-5 2e-5 1e-5";; esac
  best=""
  for dt in $dts; do
    row probe $k 1 $dt --set run.t_max=0.2
    st=$(tail -1 $OUT/results.csv | cut -d, -f6)
    if [ "$st" = "finished" ]; then best=$dt; break; fi
  done
  echo "kappa $k: largest stable explicit dt $best" >&2
  for seed in ${SEEDS:-1 2 3}; do
    row explicit $k $seed $best
    [ $k = 100 ] && row reference $k $seed 1e-3
    row implicit $k $seed 1e-3 --set integrator.kind=implicit
  done
done
