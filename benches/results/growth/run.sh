#!/usr/bin/env bash
# The README's first command, timed: the published growth 50 -> 2000 cells
# with the built-in default, on one thread and on two. From the repository root:
#   benches/results/growth/run.sh WORK [THREADS…]   # WORK: a scratch folder; THREADS: 1 2
# Writes benches/results/growth/growth.csv (one row per thread count; rows of
# thread counts not run again are kept) and each run's summary.json and
# timing.csv as summary_tT.json, timing_tT.csv (T threads).
set -euo pipefail
work="${1:?usage: benches/results/growth/run.sh WORK [THREADS…]}"; shift
[ $# -gt 0 ] || set -- 1 2
here=benches/results/growth
header="threads,cells,t,steps,v,S,wall_s,cpu_user_s,cpu_system_s,peak_rss_mb"
cargo build --release --quiet
[ -f "$here/growth.csv" ] || echo "$header" > "$here/growth.csv"
for threads in "$@"; do
  grep -v "^$threads," "$here/growth.csv" > "$here/growth.csv.new" || true
  mv "$here/growth.csv.new" "$here/growth.csv"
  rm -rf "$work/demo_t$threads"
  /usr/bin/time -v target/release/spheroid run --out "$work/demo_t$threads" --threads "$threads" --quiet \
    2> "$work/time_t$threads.txt"
  s="$work/demo_t$threads/summary.json"
  get() { python3 -c "import json,sys; print(json.load(open('$s'))['$1'])"; }
  tv() { grep "$1" "$work/time_t$threads.txt" | awk -F': ' '{print $2}'; }
  wall=$(tv "Elapsed (wall clock)" | awk -F: '{ if (NF==3) print $1*3600+$2*60+$3; else print $1*60+$2 }')
  echo "$threads,$(get cells),$(get t),$(get steps),$(get v),$(get S),$wall,$(tv 'User time'),$(tv 'System time'),$(( $(tv 'Maximum resident set size') / 1000 ))" >> "$here/growth.csv"
  cp "$s" "$here/summary_t$threads.json"
  cp "$work/demo_t$threads/timing.csv" "$here/timing_t$threads.csv"
done
cat "$here/growth.csv"
