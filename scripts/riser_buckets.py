#!/usr/bin/env python3
"""Buckets of the per-point disagreement on found barrier risers, from the
rows of `examples/riser_labels` (CSV on stdin or as the first argument).

    cargo run --release --example riser_labels -- DIR... > rows.csv
    scripts/riser_buckets.py rows.csv [ROOT]

For FP and FN points: counts by truth class, by umbral's label, and by the
point's place relative to the true step model: along the façade (mid:
more than 5 cm inside the riser's ends; end: within 5 cm inside or 2 cm
beyond; out: further beyond), across (plane: within 2 cm of the riser
plane; behind: towards the façade; front: towards the street) and height
(below the lower level, foot/middle/top quarter of the riser, above the
upper level). TP counts are given for scale. With ROOT (the directory
holding the streets, for their truth.json), a stair's point is placed
relative to its own riser (the j-th riser's plane lies j tread depths
behind the first, its levels stacked on the first's by the true riser
heights), and the counts are also given by entrance kind."""
import csv, json, math, os, sys
from collections import Counter

CLS = {0: "none", 1: "road", 2: "curb", 3: "sidewalk", 4: "facade", 5: "riser",
       6: "tread", 7: "ramp", 8: "door", 9: "plinth", 10: "car", 11: "tree",
       12: "pedestrian", 13: "furniture"}
LAB = {0: "outside", 1: "roi", 2: "ground", 3: "vertical", 4: "level", 5: "barrier",
       6: "ramp", 7: "narrow", 8: "below-detectable", 255: "not-in-roi"}

f = open(sys.argv[1]) if len(sys.argv) > 1 else sys.stdin
rows = list(csv.DictReader(f))
root = sys.argv[2] if len(sys.argv) > 2 else None
truth = {}

def entrance(r):
    if root is None or r["entrance"] in ("0", ""):
        return None
    st = r["street"]
    if st not in truth:
        t = json.load(open(os.path.join(root, st, "truth.json")))
        truth[st] = {e["id"]: e for e in t["entrances"]}
    return truth[st].get(int(r["entrance"]))

def kind(e):
    if e is None:
        return "none"
    k = e["kind"]
    if e["protrusion"] > 0.01:
        k += "+protruding"
    elif e["protrusion"] < -0.01:
        k += "-behind"
    return k

for r in rows:
    e = entrance(r)
    r["kind"] = kind(e)
    if e is None or e["step_count"] < 2 or not e.get("tread_depth") or r["dd"] == "nan":
        continue
    dd, lo, hi = float(r["dd"]), float(r["lo"]), float(r["hi"])
    t = e["tread_depth"]
    j = min(e["step_count"] - 1, max(0, round(-dd / t)))
    if j == 0 or math.isnan(lo) or math.isnan(hi):
        continue
    hs = e["riser_heights"]
    lo_j = hi + sum(hs[1:j])
    r["dd"], r["lo"], r["hi"] = str(dd + j * t), str(lo_j), str(lo_j + hs[j])
tot = Counter(r["what"] for r in rows)
print(f"points: TP {tot['TP']}  FP {tot['FP']}  FN {tot['FN']}")
if root is not None:
    by = {}
    for r in rows:
        by.setdefault(r["kind"], Counter())[r["what"]] += 1
    for k, v in sorted(by.items(), key=lambda kv: -kv[1]["FP"] - kv[1]["FN"]):
        print(f"  {k:28s} TP {v['TP']:7d}  FP {v['FP']:6d}  FN {v['FN']:6d}")

def place(r):
    a, dd, hg, lo, hi = (float(r[k]) for k in ("a_out", "dd", "hg", "lo", "hi"))
    if math.isnan(a):
        return ("no-model", "", "")
    al = "out" if a > 0.02 else ("end" if a > -0.05 else "mid")
    ac = "plane" if abs(dd) <= 0.02 else ("behind" if dd < 0 else "front")
    if math.isnan(lo) or math.isnan(hi) or hi - lo < 0.005:
        ht = "?"
    else:
        z = (hg - lo) / (hi - lo)
        ht = ("below-lo" if z < 0 else "foot" if z < 0.25 else "middle" if z < 0.75
              else "top" if z <= 1 else "above-hi")
    return (al, ac, ht)

for what in ("FP", "FN"):
    sel = [r for r in rows if r["what"] == what]
    n = len(sel) or 1
    print(f"\n== {what}: {len(sel)}")
    c = Counter(CLS.get(int(r["truth"]), r["truth"]) for r in sel)
    print("  by truth class:", ", ".join(f"{k} {v} ({100*v/n:.0f}%)" for k, v in c.most_common()))
    c = Counter(LAB.get(int(r["label"]), r["label"]) for r in sel)
    print("  by label:", ", ".join(f"{k} {v} ({100*v/n:.0f}%)" for k, v in c.most_common()))
    for i, name in enumerate(("along", "across", "height")):
        c = Counter(place(r)[i] for r in sel)
        print(f"  by {name}:", ", ".join(f"{k} {v} ({100*v/n:.0f}%)" for k, v in c.most_common()))
    c = Counter((CLS.get(int(r["truth"]), r["truth"]),) + place(r) for r in sel)
    print("  top buckets (truth, along, across, height):")
    for k, v in c.most_common(15):
        print(f"    {v:6d} {100*v/n:5.1f}%  {' / '.join(k)}")

def bucket(r):
    """The buckets of docs/accuracy.md (Round 5): along the façade first
    (beyond the end, corners and ends), then the bands within 1 cm of each
    level, then the riser plane's mid-height, by the point's own riser."""
    a, dd, hg, lo, hi = (float(r[k]) for k in ("a_out", "dd", "hg", "lo", "hi"))
    if math.isnan(a):
        return "other / no model"
    if math.isnan(lo) or math.isnan(hi):
        return "no level measurable"
    if a > 0.02:
        return "beyond the end (> 2 cm)" if dd > -0.02 else "beyond a protruding step's end face"
    if a > -0.05:
        return "corners and ends"
    if hg < lo + 0.01:
        return "foot band"
    if hg > hi - 0.01:
        return "top band"
    if abs(dd) <= 0.02:
        return "mid-height on the riser plane"
    return "other / no model"

print("\n== buckets (Round 5's): FP, FN")
for what in ("FP", "FN"):
    sel = [r for r in rows if r["what"] == what]
    n = len(sel) or 1
    c = Counter(bucket(r) for r in sel)
    print(f"  {what}:", ", ".join(f"{k} {v} ({100*v/n:.0f}%)" for k, v in c.most_common()))
mid = Counter(LAB.get(int(r["label"]), r["label"]) for r in rows
              if r["what"] == "FN" and bucket(r) == "mid-height on the riser plane")
print("  FN mid-height on the riser plane by label:", dict(mid))
