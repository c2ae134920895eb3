#!/usr/bin/env bash
# Collect the paper's study and write its report:
#
#   validation/paper/collect.sh OUT     # OUT: the folder validation/paper/run.sh ran into
#
# For each set, `spheroid collect OUT/SET`, its tables copied into
# validation/results/paper/SET/; replica 0's cut-away of one point per regime
# into validation/results/paper/pictures/; then the report program writes
# validation/results/paper/report/*.svg and docs/validation.md.
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:?usage: validation/paper/collect.sh OUT}"
bin="${SPHEROID:-target/release/spheroid}"
res=validation/results/paper
for s in gamma1 gamma_half gamma2 uniform sigma; do
  [ -f "$out/$s/sweep.json" ] || continue
  "$bin" collect "$out/$s" --quiet
  mkdir -p "$res/$s"
  cp "$out/$s/collected.csv" "$out/$s/runs.csv" "$out/$s/sides.csv" "$res/$s/"
done
# One replica per regime (the picture is there once replica 0 has finished).
mkdir -p "$res/pictures"
pick() { # NAME SET POINT
  local f="$out/$2/$3/rep0/view3d_cut.svg"
  [ -f "$f" ] || f="$out/$2/$3/rep00/view3d_cut.svg"
  [ -f "$f" ] && cp "$f" "$res/pictures/$1.svg" || true
}
pick "1_round_rim_G1_LNI9_lambda1" gamma1 "gamma_lni=9_lambda=1"
pick "2_lobulated_G1_LNI1-9_lambda2" gamma1 "gamma_lni=0.1111111111111111_lambda=2"
pick "3_deep_rim_G1_LNI9_lambda6" gamma1 "gamma_lni=9_lambda=6"
pick "4_soft_surface_G1-2_LNI1-9_lambda1" gamma_half "gamma_lni=0.1111111111111111_lambda=1"
pick "5_stiff_surface_G2_LNI1-9_lambda2" gamma2 "gamma_lni=0.1111111111111111_lambda=2"
pick "6_uniform_G1_LNI1-9_lambda4" uniform "gamma_lni=0.1111111111111111_lambda=4"
pick "7_fluctuating_sigma05_LNI9_lambda1" sigma "sigma=0.5_gamma_lni=9_lambda=1"
cargo run --release --quiet --example paper_report -- "$res" docs/validation.md
