#!/usr/bin/env bash
# Robustness of umbral's default detector to scans it was not developed on:
# the same streets simulated with other scanners and street geometry, each
# variant one change to config/simulate.toml, diagnosed and evaluated
# against the truth (per-point label 5 and barrier entrances, as
# scripts/accuracy.sh does).
#
#   scripts/robustness.sh [--seeds S1,S2,...] [--kinds K1,K2,...]
#                         [--length M] [--variants V1,V2,...] [--out DIR]
#
# Variants (default: all):
#   base      config/simulate.toml as shipped
#   sidewalk  narrow sidewalks, 1.5-1.7 m (the simulator's floor; shipped 2-4)
#   noise     15 mm range noise (shipped 8 mm)
#   onehead   one scanner head instead of two crossed ones
#   fast      40 km/h (shipped 20: half the profiles per metre)
#   tall      scanner 3.0 m above the road and kerbs of 15-20 cm
# Defaults: seeds 61,62, kinds straight,curved, 40 m. Streets and diagnoses
# stay in DIR (a new temporary directory by default); a street already
# simulated there is reused. Prints a Markdown table per street and the
# means per variant (environment variables: see below). ~10 s per street (simulation and diagnosis) on 2 free
# cores: ~4 min with the defaults.
set -euo pipefail
cd "$(dirname "$0")/.."
seeds=61,62
kinds=straight,curved
length=40
variants=base,sidewalk,noise,onehead,fast,tall
out=""
die() {
    echo "robustness.sh: $*" >&2
    exit 2
}
while [ $# -gt 0 ]; do
    case "$1" in
        --seeds) seeds="${2:?--seeds needs a list}"; shift 2 ;;
        --kinds) kinds="${2:?--kinds needs a list}"; shift 2 ;;
        --length) length="${2:?--length needs metres}"; shift 2 ;;
        --variants) variants="${2:?--variants needs a list}"; shift 2 ;;
        --out) out="${2:?--out needs a directory}"; shift 2 ;;
        -h | --help) sed -n '2,22p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) die "unknown argument $1 (see --help)" ;;
    esac
done
[[ "$length" =~ ^[0-9]+([.][0-9]+)?$ ]] || die "--length: not a number: $length"
out="${out:-$(mktemp -d)}"
mkdir -p "$out"
# UMBRAL_BIN: run that binary instead of building this checkout's;
# UMBRAL_EVAL_BIN: score with that binary's `evaluate` (default the same);
# UMBRAL_TAG: name of each street's diagnosis directory (default diag), so
# that two binaries' runs on the same streets can sit side by side.
if [ -n "${UMBRAL_BIN:-}" ]; then
    bin="$UMBRAL_BIN"
else
    cargo build --release --quiet --locked --bin umbral
    bin=target/release/umbral
fi
eval_bin="${UMBRAL_EVAL_BIN:-$bin}"
tag="${UMBRAL_TAG:-diag}"

# variant NAME FILE: writes the simulator configuration of variant NAME.
variant() {
    local expr
    case "$1" in
        base) cp config/simulate.toml "$2"; return ;;
        sidewalk) expr='s/^sidewalk_width = .*/sidewalk_width = [1.5, 1.7]/' ;;
        noise) expr='s/^range_noise = [0-9.]*/range_noise = 0.015/' ;;
        onehead) expr='s/^heads = "two"/heads = "one"/' ;;
        fast) expr='s/^speed_kmh = [0-9.]*/speed_kmh = 40.0/' ;;
        tall) expr='s/^height = 2\.4 /height = 3.0 /; s/^curb_height = .*/curb_height = [0.15, 0.20]/' ;;
        *) die "unknown variant $1" ;;
    esac
    sed -e "$expr" config/simulate.toml >"$2"
    # Each substitution must have changed the file (a renamed key would
    # otherwise silently give the base scene).
    if cmp -s config/simulate.toml "$2"; then
        die "variant $1 changed nothing in config/simulate.toml"
    fi
}

rows="$out/rows.jsonl"
: >"$rows"
for v in ${variants//,/ }; do
    cfg="$out/$v.toml"
    variant "$v" "$cfg"
    for kind in ${kinds//,/ }; do
        for seed in ${seeds//,/ }; do
            s="$out/$v-$kind-$seed"
            if [ ! -f "$s/truth.json" ]; then
                "$bin" --quiet simulate --config "$cfg" --out "$s" --kind "$kind" \
                    --length "$length" --seed "$seed" >/dev/null
            fi
            d="$s/$tag"
            "$bin" --quiet diagnose "$s/cloud.laz" -t "$s/trajectory.csv" -o "$d" >/dev/null
            "$eval_bin" evaluate --prediction "$d" --reference "$s/cloud.laz" --json >"$d/eval.json"
            python3 - "$d/eval.json" "$v" "$kind" "$seed" >>"$rows" <<'PY'
import json, sys
e = json.load(open(sys.argv[1]))
p, n = e["points"], e["entrances"]
print(json.dumps({
    "variant": sys.argv[2], "kind": sys.argv[3], "seed": int(sys.argv[4]),
    "tp": p["tp"], "fp": p["fp"], "fn": p["fn_"], "f1": p["f1"],
    "found": n["tp"], "barriers": n["barrier_entrances"], "false": n["fp"],
}))
PY
        done
    done
done
python3 - "$rows" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
pct = lambda v: f"{100 * v:.1f} %"
print("| variant | street | seed | TP | FP | FN | F1 | barrier entrances found | false entrances |")
print("|---|---|---|---|---|---|---|---|---|")
for r in rows:
    print(f"| {r['variant']} | {r['kind']} | {r['seed']} | {r['tp']} | {r['fp']} | {r['fn']} "
          f"| {pct(r['f1'])} | {r['found']} of {r['barriers']} | {r['false']} |")
print()
print("| variant | streets | mean F1 | pooled precision | pooled recall | pooled F1 "
      "| barrier entrances found | false entrances |")
print("|---|---|---|---|---|---|---|---|")
seen = []
for r in rows:
    if r["variant"] not in seen:
        seen.append(r["variant"])
for v in seen:
    a = [r for r in rows if r["variant"] == v]
    tp, fp, fn = (sum(r[f] for r in a) for f in ("tp", "fp", "fn"))
    print(f"| {v} | {len(a)} | {pct(sum(r['f1'] for r in a) / len(a))} "
          f"| {pct(tp / max(tp + fp, 1))} | {pct(tp / max(tp + fn, 1))} "
          f"| {pct(2 * tp / max(2 * tp + fp + fn, 1))} "
          f"| {sum(r['found'] for r in a)} of {sum(r['barriers'] for r in a)} "
          f"| {sum(r['false'] for r in a)} |")
PY
