#!/usr/bin/env bash
# Accuracy table like the paper's Table 3, on simulated streets whose truth
# is known: for each street kind and density, simulate, diagnose with both
# methods, evaluate. Rerun on new seeds to check that nothing is tuned to
# one scene.
#
#   scripts/accuracy.sh [--seed S] [--length M] [--out DIR]
#
# Prints a Markdown table (stdout); the runs are kept in DIR.
set -euo pipefail
cd "$(dirname "$0")/.."
seed=101
length=100
out=""
while [ $# -gt 0 ]; do
    case "$1" in
        --seed) seed="$2"; shift 2 ;;
        --length) length="$2"; shift 2 ;;
        --out) out="$2"; shift 2 ;;
        *) echo "accuracy.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
out="${out:-$(mktemp -d)}"
mkdir -p "$out"
cargo build --release --quiet
bin=target/release/umbral
echo "| street | density | method | TP | FP | FN | precision | recall | F1 | entrances found | length (m) | diagnose (s) |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|"
for kind in straight curved sloped narrow; do
    for dens in 1 0.25; do
        s="$out/$kind-$dens-$seed"
        "$bin" --quiet simulate --out "$s" --kind "$kind" --length "$length" \
            --seed "$seed" --density-scale "$dens" >/dev/null
        for method in umbral paper; do
            d="$s/diag-$method"
            t0=$(date +%s.%N)
            "$bin" --quiet diagnose "$s/cloud.laz" -t "$s/trajectory.csv" -o "$d" \
                --method "$method" >/dev/null
            t1=$(date +%s.%N)
            "$bin" evaluate --prediction "$d" --reference "$s/cloud.laz" --json >"$d/eval.json"
            python3 - "$d/eval.json" "$kind" "$dens" "$method" "$length" "$t0" "$t1" <<'PY'
import json, sys
e = json.load(open(sys.argv[1]))
p, n = e["points"], e["entrances"]
kind, dens, method, length, t0, t1 = sys.argv[2:8]
print(f"| {kind} | {float(dens):g}× | {method} | {p['tp']} | {p['fp']} | {p['fn_']} | "
      f"{100*p['precision']:.1f} % | {100*p['recall']:.1f} % | {100*p['f1']:.1f} % | "
      f"{n['tp']} of {n['barrier_entrances']} | {length} | {float(t1)-float(t0):.1f} |")
PY
        done
    done
done
