#!/usr/bin/env bash
# Accuracy table like the paper's Table 3, on simulated streets whose truth
# is known: for each seed, street kind and density, simulate, diagnose with
# both methods (umbral's default and `paper`), evaluate against the truth.
# Rerun it on new seeds to check that nothing is tuned to one scene (the
# detector was developed on seeds 1-30; 101-199 are kept for this table).
#
#   scripts/accuracy.sh [--seed S | --seeds S1,S2,...] [--length M]
#                       [--kinds K1,K2,...] [--densities D1,D2,...]
#                       [--methods M1,M2] [--out DIR]
#
# Defaults: seed 101, 100 m, kinds straight,curved,sloped,narrow, densities
# 1,0.25 (1 = the simulator's default pulse rate), methods umbral,paper
# (`--methods umbral` skips the slow paper detector). Prints a Markdown table
# on stdout: one row per street, density and method, then the means per
# density and method (mean of the per-street scores, and the pooled score
# of all points). The simulated streets and the diagnoses are kept in DIR
# (a new temporary directory by default); a street already simulated there
# is reused. Takes ~3 min per seed and street kind (100 m, both densities,
# both methods, simulation included) on a shared 2-core machine: ~25 min
# for --seeds 101,102.
set -euo pipefail
cd "$(dirname "$0")/.."
seeds=101
length=100
kinds=straight,curved,sloped,narrow
densities=1,0.25
methods=umbral,paper
out=""
while [ $# -gt 0 ]; do
    case "$1" in
        --seed | --seeds) seeds="$2"; shift 2 ;;
        --length) length="$2"; shift 2 ;;
        --kinds) kinds="$2"; shift 2 ;;
        --densities) densities="$2"; shift 2 ;;
        --methods) methods="$2"; shift 2 ;;
        --out) out="$2"; shift 2 ;;
        *) echo "accuracy.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
out="${out:-$(mktemp -d)}"
mkdir -p "$out"
# UMBRAL_BIN: run that binary instead of building this checkout's.
if [ -n "${UMBRAL_BIN:-}" ]; then
    bin="$UMBRAL_BIN"
else
    cargo build --release --quiet
    bin=target/release/umbral
fi
# UMBRAL_EVAL_BIN: score with that binary's `evaluate` (to compare two
# detectors under one evaluator); default the same binary.
eval_bin="${UMBRAL_EVAL_BIN:-$bin}"
rows="$out/rows.jsonl"
: >"$rows"
for seed in ${seeds//,/ }; do
    for kind in ${kinds//,/ }; do
        for dens in ${densities//,/ }; do
            s="$out/$kind-$dens-$seed"
            if [ ! -f "$s/truth.json" ]; then
                "$bin" --quiet simulate --out "$s" --kind "$kind" --length "$length" \
                    --seed "$seed" --density-scale "$dens" >/dev/null
            fi
            for method in ${methods//,/ }; do
                d="$s/diag-$method"
                t0=$(date +%s.%N)
                "$bin" --quiet diagnose "$s/cloud.laz" -t "$s/trajectory.csv" -o "$d" \
                    --method "$method" >/dev/null
                t1=$(date +%s.%N)
                "$eval_bin" evaluate --prediction "$d" --reference "$s/cloud.laz" --json \
                    >"$d/eval.json"
                python3 - "$d/eval.json" "$seed" "$kind" "$dens" "$method" "$length" \
                    "$t0" "$t1" >>"$rows" <<'PY'
import json, sys
e = json.load(open(sys.argv[1]))
seed, kind, dens, method, length, t0, t1 = sys.argv[2:9]
p, n = e["points"], e["entrances"]
print(json.dumps({
    "seed": int(seed), "kind": kind, "density": float(dens), "method": method,
    "tp": p["tp"], "fp": p["fp"], "fn": p["fn_"], "precision": p["precision"],
    "recall": p["recall"], "f1": p["f1"], "found": n["tp"],
    "barriers": n["barrier_entrances"], "false": n["fp"], "length": float(length),
    "vis_found": n["visible_tp"], "visible": n["visible_barrier_entrances"],
    "seconds": float(t1) - float(t0),
}))
PY
            done
        done
    done
done
python3 - "$rows" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
pct = lambda v: f"{100 * v:.1f} %"
print("| seed | street | density | method | TP | FP | FN | precision | recall | F1 "
      "| barrier entrances found | visible found | false entrances | length (m) | diagnose (s) |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
na = lambda r, v: pct(v) if r["tp"] + r["fn"] + r["fp"] > 0 else "–"
for r in rows:
    print(f"| {r['seed']} | {r['kind']} | {r['density']:g}× | {r['method']} | {r['tp']} "
          f"| {r['fp']} | {r['fn']} | {na(r, r['precision'])} | {na(r, r['recall'])} "
          f"| {na(r, r['f1'])} | {r['found']} of {r['barriers']} "
          f"| {r['vis_found']} of {r['visible']} | {r['false']} "
          f"| {r['length']:g} | {r['seconds']:.1f} |")
print()
print("Means over the streets with barrier risers; pooled: all points together.")
print()
print("| density | method | streets | mean precision | mean recall | mean F1 | min F1 "
      "| pooled F1 | barrier entrances found | visible found | false entrances "
      "| mean diagnose (s) |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
keys = []
for r in rows:
    k = (r["density"], r["method"])
    if k not in keys:
        keys.append(k)
for dens, method in keys:
    a = [r for r in rows if r["density"] == dens and r["method"] == method]
    # Per-street means over the streets that hold barrier risers.
    g = [r for r in a if r["tp"] + r["fn"] > 0] or a
    m = lambda f: sum(r[f] for r in g) / len(g)
    tp, fp, fn = (sum(r[f] for r in a) for f in ("tp", "fp", "fn"))
    pooled = 2 * tp / max(2 * tp + fp + fn, 1)
    print(f"| {dens:g}× | {method} | {len(g)} | {pct(m('precision'))} | {pct(m('recall'))} "
          f"| {pct(m('f1'))} | {pct(min(r['f1'] for r in g))} | {pct(pooled)} "
          f"| {sum(r['found'] for r in a)} of {sum(r['barriers'] for r in a)} "
          f"| {sum(r['vis_found'] for r in a)} of {sum(r['visible'] for r in a)} "
          f"| {sum(r['false'] for r in a)} "
          f"| {sum(r['seconds'] for r in a) / len(a):.1f} |")
PY
