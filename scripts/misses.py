#!/usr/bin/env python3
"""Breakdown of missed barrier entrances and of false-negative points, from
the runs of scripts/accuracy.sh (DIR/KIND-DENSITY-SEED/{truth.json,
diag-METHOD/{eval.json,steps.csv}}; eval.json from `umbral evaluate --json`
with per-entrance labels).

    scripts/misses.py DIR [METHOD] [DENSITY]

For each true barrier entrance not found: street, kind, heights, width,
visible riser share, protrusion, recess, occluders, and what the pipeline
made of its riser points (not written = outside every ROI; labels 1-3 not
found by the detector; 4 level change; 7 narrow; 8 below detectable) and
the nearest reported step (a demoted or narrow one). Then the FN points
of all streets by label, split by whether their entrance was found."""
import csv, glob, json, math, os, sys
from collections import Counter, defaultdict

root = sys.argv[1]
method = sys.argv[2] if len(sys.argv) > 2 else "umbral"
only = sys.argv[3] if len(sys.argv) > 3 else None
NAMES = {0: "outside", 1: "roi", 2: "ground", 3: "vertical", 4: "level",
         5: "barrier", 6: "ramp", 7: "narrow", 8: "below-detectable"}

def segd(p, a, b):
    dx, dy = b[0] - a[0], b[1] - a[1]
    L = dx * dx + dy * dy
    u = max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / L)) if L > 0 else 0.0
    return math.hypot(a[0] + u * dx - p[0], a[1] + u * dy - p[1])

fn_found = Counter(); fn_missed = Counter(); causes = Counter()
miss_rows = []
nb = nf = 0
for s in sorted(glob.glob(os.path.join(root, "*-*-*"))):
    d = os.path.join(s, f"diag-{method}")
    if not os.path.exists(os.path.join(d, "eval.json")):
        continue
    kind, dens, seed = os.path.basename(s).split("-")
    if only is not None and float(dens) != float(only):
        continue
    t = json.load(open(os.path.join(s, "truth.json")))
    ev = json.load(open(os.path.join(d, "eval.json")))
    steps = list(csv.DictReader(open(os.path.join(d, "steps.csv"))))
    found = {m["id"] for m in ev["entrances"]["matches"]}
    per = {p["id"]: p for p in ev["points"].get("per_entrance", [])}
    for e in t["entrances"]:
        if not e["paper_barrier"]:
            continue
        nb += 1
        p = per.get(e["id"], {"positives": 0, "written": 0, "labels": []})
        labs = {l: c for l, c in enumerate(p["labels"]) if c}
        unwritten = p["positives"] - p["written"]
        hit = e["id"] in found
        for l, c in labs.items():
            if l != 5:
                (fn_found if hit else fn_missed)[NAMES.get(l, l)] += c
        if unwritten:
            (fn_found if hit else fn_missed)["outside"] += unwritten
        if hit:
            nf += 1
            continue
        # nearest reported step (any barrier flag)
        near = None
        for st in steps:
            a = (float(st["x0"]), float(st["y0"])); b = (float(st["x1"]), float(st["y1"]))
            dd = segd((e["x"], e["y"]), a, b)
            if near is None or dd < near[0]:
                near = (dd, st)
        reach = math.hypot(e["width"] / 2, max(e["protrusion"], 0)) + 0.5
        ns = ""
        if near and near[0] <= reach:
            st = near[1]
            ns = (f"step h {float(st['height_max_m'])*1000:.1f} mm w {float(st['width_m']):.2f} "
                  f"barrier {st['barrier']} below_det {st.get('below_detectable')} det {float(st['detectable_m'])*1000:.1f} mm dens {st['foot_density_pts_m2']}")
        top = max(labs.items(), key=lambda kv: kv[1])[0] if labs else None
        if ns and near[1].get("below_detectable") == "true":
            cause = "demoted below detectable (8)"
        elif p["positives"] == 0:
            cause = "no riser points"
        elif unwritten > p["written"]:
            cause = "outside ROI"
        elif top is not None:
            cause = f"mostly label {top} ({NAMES.get(top, top)})"
        else:
            cause = "?"
        causes[cause] += 1
        vis = e.get("riser_visible_fraction")
        miss_rows.append((f"{kind} {seed}", e["id"], e["kind"], e["side"],
                          "/".join(f"{1000*h:.0f}" for h in e["riser_heights"]),
                          f"{e['width']:.2f}", f"{vis:.2f}" if vis is not None else "-",
                          f"{e['protrusion']:.2f}", f"{e['recess_depth']:.2f}",
                          ",".join(e["occluders"]) or "-",
                          f"{p['positives']} pts: out {unwritten} " + " ".join(f"{NAMES.get(l,l)} {c}" for l, c in sorted(labs.items())),
                          cause, ns))
print(f"barrier entrances {nb}, found {nf}, missed {nb - nf}\n")
print("| street | id | kind | side | risers (mm) | width (m) | visible | protrusion | recess | occluders | riser points | cause | nearest step |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for r in miss_rows:
    print("| " + " | ".join(str(x) for x in r) + " |")
print("\nmissed entrances by cause:", dict(causes.most_common()))
print("FN points of found entrances by label:", dict(fn_found.most_common()))
print("FN points of missed entrances by label:", dict(fn_missed.most_common()))
