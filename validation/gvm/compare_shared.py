#!/usr/bin/env python3
"""Tables of the shared-decisions windows (README.md): the original and
spheroid from the same state with the same decision list, step by step.

usage: compare_shared.py RUN_DIR OUT_DIR

RUN_DIR holds orig/W_on.csv (+ _events.csv, _divisions.csv) and
ours/W_on.csv (+ the same), for windows W = A_0, B_0, …, and optionally
ours/W_on_list{k}.csv: spheroid from the same state with other lists (its
spread of counts). OUT_DIR gets windows.csv (one row per window and code),
series/W_{original,spheroid}{,_events,_divisions}.csv (both codes' per-step
rows, topological changes and division attempts), and summary.md.
"""
import csv
import glob
import math
import os
import shutil
import statistics as st
import sys

COUNTS = ["i_to_h", "i_to_h_surface", "h_to_i", "h_to_i_surface", "divisions"]


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def events(path):
    """{step: changes} of an _events.csv."""
    out = {}
    if os.path.exists(path):
        for r in rows(path):
            out[int(r["step"])] = r["changes"]
    return out


def totals(r):
    d = {k: sum(int(x[k]) for x in r) for k in COUNTS}
    d["steps"] = len(r)
    d["cells_end"] = int(r[-1]["cells"])
    d["energy_0"], d["energy_end"] = float(r[0]["total"]), float(r[-1]["total"])
    d["v_0"], d["v_end"] = float(r[0]["v"]), float(r[-1]["v"])
    return d


def first_above(o, s, key, tol):
    for a, b in zip(o, s):
        x, y = float(a[key]), float(b[key])
        if abs(x - y) > tol * abs(x):
            return int(a["step"])
    return None


def first_event_difference(eo, es, steps):
    """The first step whose topological changes differ, and what each code did."""
    for k in range(steps):
        a, b = eo.get(k, ""), es.get(k, "")
        if a != b:
            return k, a, b
    return None, "", ""


def mean_se(xs):
    if not xs:
        return "—"
    m = st.mean(xs)
    if len(xs) < 2:
        return f"{m:.2f}"
    return f"{m:.2f} ± {st.stdev(xs) / math.sqrt(len(xs)):.2f}"


def fmt(x):
    return "—" if x is None else str(x)


def main():
    run, out = sys.argv[1], sys.argv[2]
    os.makedirs(f"{out}/series", exist_ok=True)
    windows = []
    for o in sorted(glob.glob(f"{run}/orig/*_on.csv")):
        w = os.path.basename(o)[: -len("_on.csv")]
        s = f"{run}/ours/{w}_on.csv"
        if not os.path.exists(s):
            continue
        ro, rs = rows(o), rows(s)
        n = min(len(ro), len(rs))
        if n == 0:
            continue
        ro, rs = ro[:n], rs[:n]
        for src, code in [(o, "original"), (s, "spheroid")]:
            for suffix in ["", "_events", "_divisions"]:
                if os.path.exists(src[:-4] + suffix + ".csv"):
                    shutil.copy(src[:-4] + suffix + ".csv", f"{out}/series/{w}_{code}{suffix}.csv")
        eo, es = events(o[:-4] + "_events.csv"), events(s[:-4] + "_events.csv")
        k, a, b = first_event_difference(eo, es, n)
        extra = []
        for p in sorted(glob.glob(f"{run}/ours/{w}_on_list*.csv")):
            if p.endswith(("_events.csv", "_divisions.csv")):
                continue
            r = rows(p)[:n]
            if len(r) == n:
                extra.append(totals(r))
        windows.append({
            "window": w, "point": w.split("_")[0], "steps": n,
            "orig": totals(ro), "ours": totals(rs), "extra": extra,
            "energy_1e-9": first_above(ro, rs, "total", 1e-9),
            "energy_1e-6": first_above(ro, rs, "total", 1e-6),
            "energy_1e-3": first_above(ro, rs, "total", 1e-3),
            "v_1e-3": first_above(ro, rs, "v", 1e-3),
            "event_step": k, "event_orig": a, "event_ours": b,
            "inverted": sum(int(x.get("h_to_i_inverted") or 0) for x in ro),
            "second_exterior": sum(int(x.get("i_to_h_second_exterior") or 0) for x in ro),
        })

    cols = ["window", "code", "steps", "cells_end"] + COUNTS + ["energy_0", "energy_end", "v_0", "v_end",
            "first_step_energy_rel_diff_1e-9", "first_step_energy_rel_diff_1e-6",
            "first_step_energy_rel_diff_1e-3", "first_step_v_rel_diff_1e-3", "first_step_events_differ",
            "h_to_i_inverted", "i_to_h_second_exterior"]
    with open(f"{out}/windows.csv", "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        wr.writeheader()
        for w in windows:
            common = {"window": w["window"], "steps": w["steps"],
                      "first_step_energy_rel_diff_1e-9": fmt(w["energy_1e-9"]),
                      "first_step_energy_rel_diff_1e-6": fmt(w["energy_1e-6"]),
                      "first_step_energy_rel_diff_1e-3": fmt(w["energy_1e-3"]),
                      "first_step_v_rel_diff_1e-3": fmt(w["v_1e-3"]),
                      "first_step_events_differ": fmt(w["event_step"])}
            wr.writerow({**common, "code": "original", **w["orig"], "h_to_i_inverted": w["inverted"],
                         "i_to_h_second_exterior": w["second_exterior"]})
            wr.writerow({**common, "code": "spheroid", **w["ours"]})
            for i, x in enumerate(w["extra"]):
                wr.writerow({"window": w["window"], "code": f"spheroid_list{i + 1}", **x})

    L = ["# The shared-decisions windows: the original and spheroid from the same state, with the same decision list",
         "",
         "A = (Γ = ½, Γ_LNI = 1/9, λ = 1), B = (Γ = 1, Γ_LNI = 9, λ = 1); σ = 0; growth on; dt = 0.001.",
         "Counts are sums over the window; `first …` the first step (0-based) at which the two codes differ",
         "by more than the relative tolerance, or at which their topological changes differ.",
         "",
         "| window | steps | cells start → end (orig / ours) | I→H orig / ours | surface I→H | H→I | surface H→I | divisions | energy 1e-9 | energy 1e-6 | energy 1e-3 | v 1e-3 | events | orig H→I inverted | orig 2nd exterior |",
         "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for w in windows:
        o, s = w["orig"], w["ours"]
        c0 = int(rows(f"{out}/series/{w['window']}_original.csv")[0]["cells"])
        L.append(f"| {w['window']} | {w['steps']} | {c0} → {o['cells_end']} / {s['cells_end']} | "
                 + " | ".join(f"{o[k]} / {s[k]}" for k in COUNTS)
                 + f" | {fmt(w['energy_1e-9'])} | {fmt(w['energy_1e-6'])} | {fmt(w['energy_1e-3'])} | {fmt(w['v_1e-3'])}"
                 + f" | {fmt(w['event_step'])} | {w['inverted']} | {w['second_exterior']} |")
    L += ["", "Per point: mean ± standard error over windows (counts per 0.5 τ, scaled to 500 steps).", "",
          "| point | windows | code | I→H | surface I→H | H→I | surface H→I | divisions | v at the end |",
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for pt in sorted({w["point"] for w in windows}):
        ws = [w for w in windows if w["point"] == pt]
        for code in ["orig", "ours"]:
            def per(w, k):
                return w[code][k] * 500 / w["steps"]
            L.append(f"| {pt} | {len(ws)} | {'original' if code == 'orig' else 'spheroid'} | "
                     + " | ".join(mean_se([per(w, k) for w in ws]) for k in COUNTS)
                     + f" | {mean_se([w[code]['v_end'] for w in ws])} |")
    if any(w["extra"] for w in windows):
        L += ["", "spheroid's spread from the same state (other decision lists): where the original's count falls.", "",
              "| window | lists | spheroid I→H mean ± sd | original I→H | spheroid H→I mean ± sd | original H→I |",
              "| --- | --- | --- | --- | --- | --- |"]
        for w in windows:
            if len(w["extra"]) < 2:
                continue
            xs = [x["i_to_h"] for x in w["extra"]]
            hs = [x["h_to_i"] for x in w["extra"]]
            L.append(f"| {w['window']} | {len(xs)} | {st.mean(xs):.1f} ± {st.stdev(xs):.1f} | {w['orig']['i_to_h']} | "
                     f"{st.mean(hs):.1f} ± {st.stdev(hs):.1f} | {w['orig']['h_to_i']} |")
    L += ["", "First differing topological change per window, with both codes' changes over the",
          "steps around it (step: changes; the original's | spheroid's):", ""]
    for w in windows:
        k = w["event_step"]
        if k is None:
            continue
        eo = events(f"{run}/orig/{w['window']}_on_events.csv")
        es = events(f"{run}/ours/{w['window']}_on_events.csv")
        def near(e):
            return "; ".join(f"{j}: {e[j]}" for j in range(k - 1, k + 3) if j in e) or "—"
        L.append(f"- {w['window']}, step {k}: `{near(eo)}` | `{near(es)}`")
    with open(f"{out}/summary.md", "w") as f:
        f.write("\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
