#!/usr/bin/env bash
# The semi-implicit step's cost inside the run loop (growth, tensions,
# rearrangements, divisions: the topology changes at most steps), where the
# 10× goal at κ_V = 10⁴ is missed: a 501-cell start (`spheroid init --cells
# 500 --seed 1`) grown for 0.5 τ at κ_V = 10⁴, σ = 0.2 with the
# semi-implicit step, then from its checkpoint 400 warm-up and 400 measured
# steps of explicit Euler at 2.5e-5 (the cheapest step equal to the reference
# from this start, kappa1e4_sigma0.2_cells500/), of the semi-implicit default
# and of it with needles allowed to flip; the per-step parts of
# in_run.csv are the stepper's timers (examples/semi_implicit_in_run.rs).
#
#   benches/results/integrators/in_run.sh WORK
set -euo pipefail
cd "$(dirname "$0")/../../.."
work="${1:?usage: benches/results/integrators/in_run.sh WORK}"
cargo build --release --quiet --bin spheroid --example semi_implicit_in_run
bin=target/release/spheroid
mkdir -p "$work"
work="$(cd "$work" && pwd)"
[ -f "$work/start500.vt3d" ] || "$bin" init --cells 500 --seed 1 --out "$work/start500.vt3d" --quiet
rm -rf "$work/kappa1e4_in_run"
"$bin" run --out "$work/kappa1e4_in_run" --quiet \
  --set "mesh.initial=\"$work/start500.vt3d\"" --set run.t_max=0.5 --set run.output_every=0.5 \
  --set mechanics.kappa_v=1e4 --set activity.sigma=0.2 \
  --set 'integrator.kind="implicit"' --set integrator.dt=2.5e-5
target/release/examples/semi_implicit_in_run "$work/kappa1e4_in_run" 400 implicit-needles \
  > benches/results/integrators/in_run.csv
