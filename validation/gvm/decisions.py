#!/usr/bin/env python3
"""Write a decision list: the growth starts and cleavage-plane vectors that
both codes follow in a side-by-side window (README.md beside this file; the
format is `spheroid::biology::proliferation::DecisionList`'s).

    grow STEP CELL             the cell starts to grow in step STEP (if it is
                               then living and not growing)
    plane CELL K WX WY WZ      a vector w for the K-th division attempt of the
                               cell (several lines: the tries, in file order)

A cell's name is its position in the starting state's files (0-based); a
daughter is named by the number of cells before its division, and the
dividing cell keeps its name for the daughter on the side the normal a × w
points to.

The starts are drawn with the law of the model at λ = 1: every name, every
step, independently with probability k0·dt (the living cells of λ = 1 are the
surface cells, f(1) = 1). The vectors are uniform in [−1, 1]³, the original
code's draw, listed for the cells that can divide: those growing in the state
and those the list starts (a cell that is not growing keeps V0 = 1). Python's
`random` with a seed, so the same arguments write the same file; the attempts
are drawn one after the other, so a list with more attempts extends one with
fewer.

usage: decisions.py --state PREFIX --steps S --k0 K0 --dt DT --seed SEED --out LIST
"""
import argparse
import csv
import random


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--state", required=True, help="PREFIX of the starting state (PREFIX.csv: v0,growing)")
    ap.add_argument("--steps", type=int, required=True)
    ap.add_argument("--k0", type=float, default=0.01)
    ap.add_argument("--dt", type=float, default=0.001)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--extra", type=int, default=100, help="names beyond the starting cells (daughters)")
    ap.add_argument("--attempts", type=int, default=100,
                    help="division attempts listed per name (spheroid postpones a division whose tries are all rejected)")
    ap.add_argument("--tries", type=int, default=20, help="vectors per division attempt")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    with open(a.state + ".csv") as f:
        growing = [r["growing"] == "1" for r in csv.DictReader(f)]
    rng = random.Random(a.seed)
    names = len(growing) + a.extra
    p = a.k0 * a.dt
    lines = [
        f"# decision list: {a.state}, {a.steps} steps, k0 = {a.k0}, dt = {a.dt}, seed {a.seed}",
        "# grow STEP CELL | plane CELL K WX WY WZ (validation/gvm/decisions.py)",
    ]
    started = set()
    for s in range(a.steps):
        for c in range(names):
            if rng.random() < p:
                lines.append(f"grow {s} {c}")
                started.add(c)
    dividing = sorted(started | {c for c, g in enumerate(growing) if g})
    # attempt by attempt, so that a list with more attempts extends one with fewer
    for k in range(a.attempts):
        for c in dividing:
            for _ in range(a.tries):
                w = [rng.uniform(-1, 1) for _ in range(3)]
                lines.append(f"plane {c} {k} {w[0]!r} {w[1]!r} {w[2]!r}")
    with open(a.out, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
