#!/bin/bash
# Session 13 (build 0325fc4, AMD EPYC Zen 3, 2 cores, one core per ensemble via taskset): the rearrangement
# rates' dependence on dt, from a grown 2000-cell state (GROWN = the folder of a default run,
# `spheroid run --out GROWN`, seed 1: its final.vt3d, 2000 cells at the end of the published growth 50 -> 2000),
# 3 τ of growth, R = 8 per method, sigma = 0.2 and sigma = 0 (the default);
# explicit Euler at 2.5e-4, 5e-4, 1e-3, 2e-3 and the semi-implicit default. DIR: a scratch folder.
B=spheroid
for s in 0.2 0; do
  taskset -c 0 $B ensemble --out DIR/ens_dt_sigma$s --set mesh.initial=GROWN/final.vt3d \
    --set run.target_cells=100000 --set run.t_max=3 --set activity.sigma=$s \
    --methods explicit:1e-3,explicit:2.5e-4,explicit:5e-4,explicit:2e-3,implicit:auto --replicas 8 --jobs 1 --quiet
done
