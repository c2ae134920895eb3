#!/bin/sh
# The scaling runs of benches/results/scale/README.md, from the repository root
# after `cargo build --release --example scale_step`; one process per size and
# thread count (1 then 2 threads back to back), each under /usr/bin/time -v.
set -e
B=target/release/examples/scale_step
O=benches/results/scale
run() { # NAME ARGS...
    name=$1; shift
    echo "$(date +%T) $name: scale_step $* (load $(cut -d' ' -f1-3 /proc/loadavg))" >> $O/log.txt
    nice -n 10 /usr/bin/time -v $B "$@" > $O/$name.txt 2> $O/$name.time
    cat $O/$name.txt >> $O/steps.txt
}
for spec in "10000 200" "30000 100" "100000 50"; do
    set -- $spec
    run c$1_t1 $1 $2 1
    run c$1_t2 $1 $2 2
done
run relaxed10k_t1 10000 200 1 /work/scale/c10k.vt3d
run relaxed10k_t2 10000 200 2 /work/scale/c10k.vt3d
