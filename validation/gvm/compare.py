#!/usr/bin/env python3
"""Tables of the side-by-side windows (README.md): per window and per point
(mean ± standard error over replica windows), the original against spheroid
with the rules of docs/fidelity.md (`new`) and with the rules before them (`old`).

usage: compare.py RUN_DIR OUT_DIR  (RUN_DIR holds orig/, ours_new/, ours_old/)
"""
import csv
import glob
import math
import os
import statistics as st
import sys

STEPS = 100
KEYS = ["i_to_h", "i_to_h_surface", "h_to_i", "h_to_i_surface", "divisions"]


def rows(path):
    with open(path) as f:
        r = list(csv.DictReader(f))
    return r[:STEPS]


def sums(r, extra=()):
    out = {k: sum(int(x[k]) for x in r) for k in KEYS + list(extra)}
    out["energy_0"] = float(r[0]["total"])
    out["energy_end"] = float(r[-1]["total"])
    return out


def mean_se(xs):
    if not xs:
        return "—"
    m = st.mean(xs)
    se = st.stdev(xs) / math.sqrt(len(xs)) if len(xs) > 1 else float("nan")
    return f"{m:.2f} ± {se:.2f}"


def groups(windows):
    """(point, growth, its windows) for every point and growth that has windows."""
    for pt in ["A", "B"]:
        for g in ["off", "on"]:
            ws = [w for w in windows if w["window"].startswith(pt + "_") and w["window"].endswith("_" + g)]
            if ws:
                yield pt, g, ws


def main():
    run, out = sys.argv[1], sys.argv[2]
    os.makedirs(out, exist_ok=True)
    windows = []
    for o in sorted(glob.glob(f"{run}/orig/*.csv")):
        name = os.path.basename(o)[:-4]
        ro = rows(o)
        if len(ro) < STEPS:
            continue
        so = sums(ro, ["rej_end_regions_share_face", "rej_impossible_et", "rej_same_end_regions",
                       "rej_ring_shares_edge", "i_to_h_second_exterior"])
        w = {"window": name, "orig": so}
        for tag in ["new", "old"]:
            per_seed = []
            for p in sorted(glob.glob(f"{run}/ours_{tag}/{name}_s*.csv")):
                rr = rows(p)
                s = sums(rr, ["rej_end_regions_share_face", "rej_same_end_regions",
                              "rej_ring_shares_edge", "rej_neighbour_too_small", "rej_rolled_back"])
                # energy: the largest relative difference from the original's, step by step (seed 1)
                if p.endswith("_s1.csv"):
                    d = [abs(float(a["total"]) - float(b["total"])) / abs(float(b["total"]))
                         for a, b in zip(rr, ro)]
                    s["max_rel_energy_diff"] = max(d)
                    first = next((i for i, x in enumerate(d) if x > 1e-6), None)
                    s["steps_energy_within_1e-6"] = STEPS if first is None else first
                per_seed.append(s)
            w[tag] = per_seed
        windows.append(w)

    cols = ["window", "code", "i_to_h", "i_to_h_surface", "h_to_i", "h_to_i_surface", "divisions",
            "energy_0", "energy_end", "max_rel_energy_diff", "steps_energy_within_1e-6",
            "rej_end_regions_share_face", "rej_same_end_regions", "rej_impossible_et",
            "rej_ring_shares_edge", "rej_neighbour_too_small", "rej_rolled_back", "i_to_h_second_exterior"]
    with open(f"{out}/windows.csv", "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        wr.writeheader()
        for w in windows:
            wr.writerow({"window": w["window"], "code": "original", **w["orig"]})
            for tag in ["new", "old"]:
                for i, s in enumerate(w[tag]):
                    wr.writerow({"window": w["window"], "code": f"spheroid_{tag}_seed{i+1}", **s})

    lines = ["# Side-by-side windows: counts over 0.1 τ (100 steps) from identical states",
             "",
             "Mean ± standard error over replica windows (different starting states; for",
             "spheroid, the mean over 5 seeds in each window first). A = (Γ = ½, Γ_LNI = 1/9, λ = 1),",
             "B = the default point (Γ = 1, Γ_LNI = 9, λ = 1); σ = 0; growth off or on.",
             "`new` = spheroid with the rules of docs/fidelity.md, `old` = before them.",
             "",
             "| point | growth | code | windows | I→H | of which surface | H→I | of which surface | divisions | max rel. energy diff. (seed 1) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for pt, g, ws in groups(windows):
        def col(get):
            return [get(w) for w in ws]
        lines.append(f"| {pt} | {g} | original | {len(ws)} | " + " | ".join(
            mean_se(col(lambda w, k=k: w["orig"][k])) for k in KEYS) + " | — |")
        for tag in ["new", "old"]:
            lines.append(f"| {pt} | {g} | spheroid {tag} | {len(ws)} | " + " | ".join(
                mean_se(col(lambda w, k=k: st.mean(s[k] for s in w[tag]))) for k in KEYS)
                + " | " + mean_se(col(lambda w: w[tag][0]["max_rel_energy_diff"])) + " |")
    lines += ["", "Rejections (sums over the windows; the original re-examines a rejected edge at every",
              "step, spheroid counts its memo hits, so both count per step):", "",
              "| point | growth | code | C4, C5 share a face | C4 = C5 | impossible_ET (original) | ring shares edge | neighbour triangle (spheroid rule) | rolled back | original I→H making a 2nd exterior face |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for pt, g, ws in groups(windows):
        o = lambda k: sum(w["orig"].get(k, 0) for w in ws)
        lines.append(f"| {pt} | {g} | original | {o('rej_end_regions_share_face')} | {o('rej_same_end_regions')} | "
                     f"{o('rej_impossible_et')} | {o('rej_ring_shares_edge')} | — | — | {o('i_to_h_second_exterior')} |")
        for tag in ["new", "old"]:
            n = lambda k: sum(w[tag][0].get(k, 0) for w in ws)
            lines.append(f"| {pt} | {g} | spheroid {tag} (seed 1) | {n('rej_end_regions_share_face')} | {n('rej_same_end_regions')} | — | "
                         f"{n('rej_ring_shares_edge')} | {n('rej_neighbour_too_small')} | {n('rej_rolled_back')} | — |")
    with open(f"{out}/summary.md", "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
