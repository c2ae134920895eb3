#!/usr/bin/env bash
# One step against the original code, side by side on the same states:
#   benches/results/original/run.sh GVM_SRC PYTHON STATE_2000.vt3d [STATE.vt3d …]
# GVM_SRC: the original code's src/ (github.com/UrbanZeleznik0/Graph-Vertex-Model),
# PYTHON: a Python with numpy and networkx. Each state (e.g. the final.vt3d of
# `spheroid run --out DIR`, 2000 cells) is stepped by the original for a few
# steps (time_original.py) and by spheroid for 5000 steps (its outputs at the start and the end included, a few per cent of them) with the same
# parameters (growth and fluctuations off), one thread each, one after the
# other. Writes benches/results/original/step_vs_original.csv.
set -euo pipefail
gvm="${1:?usage: run.sh GVM_SRC PYTHON STATE…}"; py="${2:?}"; shift 2
here=benches/results/original
cargo build --release --quiet
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
echo "state,cells,original_steps,original_cpu_s_per_step,spheroid_steps,spheroid_cpu_s_per_step,ratio" > "$here/step_vs_original.csv"
for state in "$@"; do
  cells=$(head -1 "$state" | awk '{print $4}')
  n_orig=$(( cells > 1000 ? 4 : 20 ))
  orig=$("$py" "$here/time_original.py" --gvm "$gvm" --state "$state" --steps "$n_orig")
  # spheroid: the same state, 1000 steps, growth off, one thread.
  target/release/spheroid run --out "$work/run" --threads 1 --quiet \
    --set mesh.initial="$(realpath "$state")" --set mesh.relax=false \
    --set proliferation.k0=0 --set run.t_max=5.0 --set run.target_cells=1000000000 \
    --set run.output_every=1000 --set run.checkpoint_every=1000
  python3 - "$orig" "$work/run/summary.json" "$(basename "$state")" >> "$here/step_vs_original.csv" <<'PY'
import json, statistics, sys
o = json.loads(sys.argv[1]); s = json.load(open(sys.argv[2]))
per = statistics.median(o["cpu_s"][1:] or o["cpu_s"])  # the first step also sets up
ours = s["cpu_seconds"] / s["steps"]
print(f"{sys.argv[3]},{o['cells']},{o['steps']},{per:.4f},{s['steps']},{ours:.6f},{per / ours:.0f}")
PY
  rm -rf "$work/run"
done
cat "$here/step_vs_original.csv"
