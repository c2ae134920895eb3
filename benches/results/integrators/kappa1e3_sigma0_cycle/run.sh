#!/usr/bin/env bash
# Why the semi-implicit step's rearrangement rates without noise are a third
# of explicit Euler's (docs/integrators.md, "Rates without noise"): at
# κ_V = 10³, σ = 0, from the map's start, 8 replicas per method, 2 τ.
#
#   benches/results/integrators/kappa1e3_sigma0_cycle/run.sh WORK
#
# 1. variants/: the semi-implicit step with the controller's settings changed
#    one at a time (a smaller dt_max, the max norm, a tighter tolerance,
#    needles allowed to flip), against the reference and its half step;
# 2. small_steps/: explicit Euler and the semi-implicit step at steps
#    down to 3.125e-5;
# 3. sites.txt: where one run's rearrangements happen, explicit Euler and
#    the semi-implicit step at the same step 1.25e-4, then the short edges
#    at the cycle's junction step by step (the Python package:
#    `pip install ./python`).
set -euo pipefail
cd "$(dirname "$0")/../../../.."
work="${1:?usage: run.sh WORK}"
bin="${SPHEROID:-target/release/spheroid}"
here=benches/results/integrators/kappa1e3_sigma0_cycle
start="$PWD/benches/results/integrators/start100.vt3d"
common=(--replicas 8 --jobs 1 --quiet --set "mesh.initial=\"$start\"" --set run.t_max=2
  --set mechanics.kappa_v=1e3 --set activity.sigma=0 --reference explicit:1.25e-4)
"$bin" ensemble --out "$work/variants" "${common[@]}" --methods \
  'implicit:auto,implicit:auto:integrator.error_norm="max",implicit:auto:integrator.error_tol=1e-4,implicit:auto:integrator.dt_max=5e-4,implicit:auto:integrator.allow_needle_flips=true,implicit:auto:integrator.dt_max=1.25e-4'
"$bin" ensemble --out "$work/small_steps" "${common[@]}" --no-reference-check --methods \
  'explicit:3.125e-5,implicit:auto:integrator.dt_max=6.25e-5,implicit:auto:integrator.dt_max=3.125e-5'
for d in variants small_steps; do
  mkdir -p "$here/$d"
  cp "$work/$d"/{ensemble.md,runs.csv} "$here/$d/"
done
{
  python3 "$here/sites.py" "$start" explicit 1.25e-4
  echo
  python3 "$here/sites.py" "$start" implicit 1.25e-4
  echo
  python3 "$here/sites.py" "$start" explicit 1.25e-4 --track 0.62 0.75 0.6 0.4 -1.25
  echo
  python3 "$here/sites.py" "$start" implicit 1.25e-4 --track 0.62 0.75 0.6 0.4 -1.25
} > "$here/sites.txt"
