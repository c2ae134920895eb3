#!/usr/bin/env bash
# One whole run-loop step at 2000 cells (criterion), from the end state of the
# published growth, renumbered as the run loop stores it, on one and two
# threads. From the repository root, after benches/results/growth/run.sh:
#   benches/results/step/run.sh RUN_FOLDER      # e.g. WORK/demo_t1
# Writes benches/results/step/run_step.csv (criterion's lower bound, estimate
# and upper bound per case) and the criterion output as criterion.txt.
set -euo pipefail
run="${1:?usage: benches/results/step/run.sh RUN_FOLDER}"
here=benches/results/step
SPHEROID_BENCH_RUN="$run" cargo bench --bench step -- 'run_step/.thread/grown' 2>/dev/null | tee "$here/criterion.txt"
python3 - "$here/criterion.txt" "$here/run_step.csv" <<'PY'
import re, sys
unit = {"ns": 1e-6, "µs": 1e-3, "us": 1e-3, "ms": 1.0, "s": 1e3}
rows, name = ["case,threads,low_ms,estimate_ms,high_ms"], None
for line in open(sys.argv[1]):
    m = re.match(r"^(run_step/(\d)thread/\S+)", line.strip())
    if m:
        name, threads = m.group(1), m.group(2)
    t = re.search(r"time:\s+\[([\d.]+) (\S+) ([\d.]+) (\S+) ([\d.]+) (\S+)\]", line)
    if t and name:
        v = [float(t.group(i)) * unit[t.group(i + 1)] for i in (1, 3, 5)]
        rows.append(f"{name.split('/')[-1]},{threads},{v[0]:.4f},{v[1]:.4f},{v[2]:.4f}")
        name = None
open(sys.argv[2], "w").write("\n".join(rows) + "\n")
print("\n".join(rows))
PY
