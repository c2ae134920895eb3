#!/bin/bash
# usage: ab.sh ROUNDS MESH "ARGS" VAR...   VAR = binary path, or ENV=VAL for the default binary
R=$1; M=$2; N=$3; shift 3
P=$(pgrep -f spheroid-s12 | tr '\n' ' '); kill -STOP $P 2>/dev/null
for r in $(seq $R); do for v in "$@"; do
  if [[ "$v" == /* ]]; then b=$v; e=""; else b=target/release/examples/kernel; e=$v; fi
  t=$(env $e RENUMBER=1 $b $M $N 2>/dev/null | sed -E 's/.*: ([0-9.]+) us per.*/\1/')
  echo "$v $t"
done; done | awk '{a[$1]=a[$1]" "$2; if(!($1 in m)||$2<m[$1])m[$1]=$2} END {for (k in a) print k, "min", m[k], "|", a[k]}'
kill -CONT $P 2>/dev/null
