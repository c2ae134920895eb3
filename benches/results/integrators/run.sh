#!/usr/bin/env bash
# The integrators' map: for each volume stiffness κ_V and noise σ, an ensemble
# of 8 replicas per method from a relaxed start, growth on at the published
# k0, for 2 τ. The start is start100.vt3d here (104 cells, `spheroid init
# --cells 100`), or with CELLS a start made by `spheroid init --cells CELLS`
# in WORK (the folders then end in _cellsCELLS, and the semi-implicit step
# runs also at dt_max = 8e-3). Each ensemble runs its
# reference and the reference at half its step (the convergence check),
# explicit Euler at steps up to and past its stable bound, and the
# semi-implicit step; its tables are copied into KAPPA_SIGMA[_cellsCELLS]/ here.
#
#   benches/results/integrators/run.sh WORK [KAPPAS] [SIGMAS] [CELLS]
#   # e.g. run.sh /tmp/integrators "1e2 1e3 1e4" "0 0.2"; the same command resumes
#   # JOBS=2 runs two replicas at a time (CPU seconds are per process);
#   # REPLICAS=16 runs 16 replicas per method (the default 8; more resumes
#   # an ensemble with its first replicas kept)
set -euo pipefail
cd "$(dirname "$0")/../../.."
work="${1:?usage: benches/results/integrators/run.sh WORK [KAPPAS] [SIGMAS] [CELLS]}"
kappas="${2:-1e2 1e3 1e4}"
sigmas="${3:-0 0.2}"
cells="${4:-}"
jobs="${JOBS:-1}"
replicas="${REPLICAS:-8}"
bin="${SPHEROID:-target/release/spheroid}"
here=benches/results/integrators
start="$PWD/$here/start100.vt3d"
suffix=""
extra=""
if [ -n "$cells" ]; then
  # From a generated start also the semi-implicit step at twice its step
  # bound (docs/integrators.md, "What limits its step").
  extra=",implicit:auto:integrator.dt_max=8e-3"
  mkdir -p "$work"
  start="$(cd "$work" && pwd)/start$cells.vt3d"
  [ -f "$start" ] || "$bin" init --cells "$cells" --seed 1 --out "$start" --quiet
  suffix="_cells$cells"
fi
for k in $kappas; do
  # The reference is explicit Euler at a quarter of the step the rates
  # converge at or below; the listed explicit steps end one past the stable
  # bound 0.5/κ_V (at κ_V = 10², the published 1e-3, 2e-3 and 3e-3).
  more=""
  case $k in
    1e2) ref=explicit:5e-4;    exp=explicit:1e-3,explicit:2e-3,explicit:3e-3 ;;
    1e3) ref=explicit:1.25e-4; exp=explicit:2.5e-4,explicit:5e-4,explicit:1e-3 ;;
    1e4) ref=explicit:1.25e-5; exp=explicit:2.5e-5,explicit:5e-5,explicit:1e-4 ;;
    1e5) ref=explicit:1.25e-6; exp=explicit:2.5e-6,explicit:5e-6,explicit:1e-5 ;;
    # At 10⁶ a quarter of the bound costs 16 million steps per replica; the
    # reference is half the bound instead (at 10⁵ half the bound was equal to
    # the reference on every statistic), its half step checks it.
    # (At 10⁶ also the semi-implicit step with dt_min = 1e-9: at the default
    # 1e-7, not far below 1/κ_V, one replica of 8 stopped on an edge that the
    # volumes' relaxation after a division throws through zero length.)
    1e6) ref=explicit:2.5e-7;  exp=explicit:5e-7,explicit:1e-6; more=",implicit:auto:integrator.dt_min=1e-9" ;;
    *) echo "no methods for kappa_v = $k" >&2; exit 2 ;;
  esac
  for s in $sigmas; do
    name="kappa${k}_sigma${s}${suffix}"
    nice -n 10 "$bin" ensemble --out "$work/$name" --replicas "$replicas" --jobs "$jobs" --quiet \
      --set "mesh.initial=\"$start\"" --set run.t_max=2 \
      --set "mechanics.kappa_v=$k" --set "activity.sigma=$s" \
      --reference "$ref" --methods "$exp,implicit:auto$extra$more" || true
    mkdir -p "$here/$name"
    cp "$work/$name"/{ensemble.md,runs.csv} "$here/$name/"
  done
done
