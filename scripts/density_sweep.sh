#!/usr/bin/env bash
# Density sweep like the paper's Fig. 10 (Balado et al. 2018): the smallest
# step height each detector finds, as a function of the point density on
# the façade foot. Simulates the test-step scene (config/simulate-step.toml:
# one façade, a row of single steps of 5-65 mm, 150 mm deep) at a range of
# densities (--density-scale), diagnoses it with both methods and scores
# each step against the truth.
#
#   scripts/density_sweep.sh [--seed S] [--out DIR] [--quick]
#                            [--paper-max-scale F] [--scales "F1 F2 ..."]
#   scripts/density_sweep.sh --report DIR   # the tables again, from DIR/results.tsv
#
# Density: `step_scene.foot_density` of truth.json, measured as
# `detectability::foot_density` does (sidewalk points within 1.5 m in front
# of the façade, per m² of the occupied 0.25 m plan cells).
# Detected: a barrier step of steps.csv whose middle lies within 0.5 m (plan)
# of the true step's centre, with |median height - true height| <=
# 3 mm + 25 % of the true height. Profile: the paper's, with min_height_m
# lowered to 1 mm (written to DIR/sweep-profile.toml) so that the detector's
# own limit is measured, not the regulation's 15 mm.
# Seeds: S, S+1, S+2 up to density scale 1; S, S+1 up to 4; S above.
# Smallest detected height at a density: the smallest h such that every
# step of height >= h was detected in every seed.
# The paper's detector (25-NN normals) is slow on dense clouds: it is run up
# to --paper-max-scale (default 8); umbral at every density.
#
# Prints Markdown tables (stdout); the runs and results.tsv stay in DIR.
set -euo pipefail
cd "$(dirname "$0")/.."
seed=1
out=""
quick=0
paper_max=8
report=0
scales_arg=""
while [ $# -gt 0 ]; do
    case "$1" in
        --seed) seed="$2"; shift 2 ;;
        --out) out="$2"; shift 2 ;;
        --quick) quick=1; shift ;;
        --paper-max-scale) paper_max="$2"; shift 2 ;;
        --scales) scales_arg="$2"; shift 2 ;;
        --report) out="$2"; report=1; shift 2 ;;
        *) echo "density_sweep.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
out="${out:-$(mktemp -d)}"
[ "$report" = 1 ] || mkdir -p "$out"
results="$out/results.tsv"
if [ "$report" = 1 ]; then
    if [ ! -s "$results" ]; then
        echo "density_sweep.sh: $results: no results to report" >&2
        exit 2
    fi
    scales=""
    elapsed="n/a"
else
# UMBRAL_BIN: run that binary instead of building this checkout's.
if [ -n "${UMBRAL_BIN:-}" ]; then
    bin="$UMBRAL_BIN"
else
    cargo build --release --quiet
    bin=target/release/umbral
fi
cfg=config/simulate-step.toml

if [ -n "$scales_arg" ]; then
    scales="$scales_arg"
elif [ "$quick" = 1 ]; then
    scales="0.055 0.22 1 4"
else
    scales="0.055 0.11 0.22 0.44 1 2 4 8 15 30"
fi

cat >"$out/sweep-profile.toml" <<'EOF'
name = "sweep"
description = "density sweep: the paper's thresholds with a 1 mm minimum step height"

[step]
min_height_m = 0.001
max_height_m = 0.200
ground_proximity_m = 0.200
min_width_m = 0.800
EOF

printf 'scale\tseed\tfoot_density\twall_density\tpoints\tmethod\theight\tfound\tmeasured\tfp\tseconds\tdiag_density\n' >"$results"
started=$(date +%s)
for scale in $scales; do
    if [ "$quick" = 1 ]; then
        nseeds=1
    else
        nseeds=$(python3 -c "s=float('$scale'); print(3 if s <= 1 else 2 if s <= 4 else 1)")
    fi
    for k in $(seq 0 $((nseeds - 1))); do
        sd=$((seed + k))
        s="$out/scale-$scale-seed-$sd"
        t0=$(date +%s.%N)
        "$bin" --quiet simulate --config "$cfg" --out "$s" --seed "$sd" \
            --density-scale "$scale" >/dev/null
        t1=$(date +%s.%N)
        echo "scale $scale seed $sd: simulated in $(python3 -c "print(f'{$t1-$t0:.1f}')") s" >&2
        for method in umbral paper; do
            if [ "$method" = paper ] && python3 -c "import sys; sys.exit(0 if float('$scale') > float('$paper_max') else 1)"; then
                continue
            fi
            d="$s/diag-$method"
            t0=$(date +%s.%N)
            "$bin" --quiet diagnose "$s/cloud.laz" -t "$s/trajectory.csv" -o "$d" \
                --method "$method" --profile "$out/sweep-profile.toml" --points none >/dev/null
            t1=$(date +%s.%N)
            python3 - "$s" "$d" "$scale" "$sd" "$method" "$t0" "$t1" >>"$results" <<'PY'
import csv, json, math, sys
s, d, scale, seed, method, t0, t1 = sys.argv[1:8]
truth = json.load(open(f"{s}/truth.json"))
steps = list(csv.DictReader(open(f"{d}/steps.csv")))
points = json.load(open(f"{d}/summary.json"))["counts"]["points_read"]
fd = truth["step_scene"]["foot_density"]
wd = truth["step_scene"]["wall_density"]
used = set()
rows = []
for e in truth["entrances"]:
    h = e["riser_heights"][0]
    best = None
    for i, st in enumerate(steps):
        dist = math.hypot(float(st["x"]) - e["x"], float(st["y"]) - e["y"])
        if dist <= 0.5 and (best is None or dist < best[0]):
            best = (dist, i)
    found, meas = 0, ""
    if best is not None:
        used.add(best[1])
        hm = float(steps[best[1]]["height_median_m"])
        meas = f"{hm:.4f}"
        found = 1 if abs(hm - h) <= 0.003 + 0.25 * h else 2  # 2: found, height off
    rows.append((h, found, meas))
fp = len(steps) - len(used)
# The foot density diagnose itself measured (what the detectability lookup
# is keyed by at run time), mean over its steps' rows.
dd = [float(st["foot_density_pts_m2"]) for st in steps if st.get("foot_density_pts_m2")]
ddm = f"{sum(dd) / len(dd):.0f}" if dd else ""
for h, found, meas in rows:
    print(f"{scale}\t{seed}\t{fd:.0f}\t{wd:.0f}\t{points}\t{method}\t{h:.3f}\t{found}\t{meas}\t{fp}\t{float(t1)-float(t0):.1f}\t{ddm}")
PY
        done
    done
done
elapsed="$(( $(date +%s) - started )) s"
fi

python3 - "$results" "$elapsed" "$paper_max" <<'PY'
import csv, sys
from collections import defaultdict
rows = list(csv.DictReader(open(sys.argv[1]), delimiter="\t"))
elapsed, paper_max = sys.argv[2], sys.argv[3]
scales = sorted({float(r["scale"]) for r in rows})
heights = sorted({float(r["height"]) for r in rows})
def key(r):
    return float(r["scale"])
dens = defaultdict(list); wall = defaultdict(list); pts = defaultdict(list)
cell = defaultdict(list)  # (scale, method, height) -> found codes
meas = defaultdict(list)
fps = defaultdict(set)
for r in rows:
    sc = key(r)
    dens[sc].append(float(r["foot_density"])); wall[sc].append(float(r["wall_density"]))
    pts[sc].append(int(r["points"]))
    cell[(sc, r["method"], float(r["height"]))].append(int(r["found"]))
    if r["measured"]:
        meas[(sc, r["method"], float(r["height"]))].append(float(r["measured"]))
    fps[(sc, r["method"], r["seed"])].add(int(r["fp"]))
def mean(v):
    return sum(v) / len(v)
def smallest(sc, m):
    best = None
    for h in sorted(heights, reverse=True):
        c = cell.get((sc, m, h))
        if c is None:
            return "not run"
        if all(x == 1 for x in c):
            best = h
        else:
            break
    return f"{1000*best:.0f} mm" if best is not None else f"> {1000*heights[-1]:.0f} mm"
def nseeds(sc):
    return len(cell[(sc, "umbral", heights[0])])
print("| density scale | foot density (pts/m²) | wall density (pts/m²) | seeds | smallest step, umbral | smallest step, paper |")
print("|---|---|---|---|---|---|")
for sc in scales:
    print(f"| {sc:g} | {mean(dens[sc]):,.0f} | {mean(wall[sc]):,.0f} | {nseeds(sc)} | {smallest(sc, 'umbral')} | {smallest(sc, 'paper')} |")
print()
print("Detail: steps detected / seeds (height within tolerance); in brackets the mean measured")
print("median height (mm) of the steps found at the place, tolerance or not; `-` not run.")
print()
print("| foot density | method | " + " | ".join(f"{1000*h:.0f} mm" for h in heights) + " | false steps |")
print("|---|---|" + "---|" * (len(heights) + 1))
for sc in scales:
    for m in ("umbral", "paper"):
        if (sc, m, heights[0]) not in cell:
            print(f"| {mean(dens[sc]):,.0f} | {m} | " + " | ".join("-" for _ in heights) + " | - |")
            continue
        cols = []
        for h in heights:
            c = cell[(sc, m, h)]
            ok = sum(1 for x in c if x == 1)
            mv = meas.get((sc, m, h))
            cols.append(f"{ok}/{len(c)}" + (f" ({1000*mean(mv):.1f})" if mv else ""))
        fp = sum(max(v) for (a, b, _), v in fps.items() if a == sc and b == m)
        print(f"| {mean(dens[sc]):,.0f} | {m} | " + " | ".join(cols) + f" | {fp} |")
print()
print(f"points per run (largest scale): {max(pts[scales[-1]]):,}; paper's detector up to scale {paper_max}; sweep wall time {elapsed}")
PY
