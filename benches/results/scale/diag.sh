#!/bin/sh
# After run.sh: one-thread runs again with the binary that also counts the
# timed steps after which the mesh's change log had been dropped
# (`log_dropped_steps`), the 10^4-cell one with perf attached to its timed
# steps (99 Hz, DWARF call graphs), as the 10^5-cell one-thread run of run.sh.
set -e
B=target/release/examples/scale_step
O=benches/results/scale
for n in 10000 30000; do
    s=$((n == 10000 ? 200 : 100))
    echo "$(date +%T) diag_c${n}_t1: scale_step $n $s 1 (load $(cut -d' ' -f1-3 /proc/loadavg))" >> $O/log.txt
    nice -n 10 $B $n $s 1 > $O/diag_c${n}_t1.txt 2> $O/diag_c${n}_t1.err &
    pid=$!
    if [ $n = 10000 ]; then
        while ! grep -q "timed steps start" $O/diag_c${n}_t1.err; do sleep 1; done
        nice -n 10 perf record -F 99 --call-graph dwarf,16384 -p $pid -o /tmp/perf_10k_t1.data 2> /dev/null
    fi
    wait $pid
    cat $O/diag_c${n}_t1.txt >> $O/steps.txt
done
