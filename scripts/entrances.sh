#!/usr/bin/env bash
# Entrance-level accuracy on simulated streets, per street kind and profile:
# true/false verdicts against truth.json, the confusion matrix, riser height
# and ramp slope errors. Held-out seeds (>= 101) make the table in
# docs/accuracy.md; lower seeds are for development.
#
#   scripts/entrances.sh [--seeds "101 102"] [--length M] [--density F] [--out DIR]
#
# Prints a Markdown table on stdout; the runs are kept in DIR.
set -euo pipefail
cd "$(dirname "$0")/.."
seeds="101 102"
length=60
density=1
out=""
while [ $# -gt 0 ]; do
    case "$1" in
        --seeds) seeds="$2"; shift 2 ;;
        --length) length="$2"; shift 2 ;;
        --density) density="$2"; shift 2 ;;
        --out) out="$2"; shift 2 ;;
        *) echo "entrances.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
out="${out:-$(mktemp -d)}"
mkdir -p "$out"
cargo build --release --quiet --example entrance_table
bin=target/release/umbral
table=target/release/examples/entrance_table
echo "Seeds: $seeds; ${length} m streets; density ×$density. Closed flush doors are left out of the truth (no geometry shows them)."
echo
echo "| street | profile | truth | matched | false entrances | kind right | true accessible → acc inacc undet missed | true not accessible → acc inacc undet missed | verdicts right | verdicts wrong | height error median / max (mm) | slope error median / max (pp) |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|"
for kind in straight curved sloped narrow; do
    dirs=()
    for seed in $seeds; do
        s="$out/$kind-$seed"
        if [ ! -f "$s/truth.json" ]; then
            "$bin" --quiet simulate --out "$s" --kind "$kind" --length "$length" \
                --seed "$seed" --density-scale "$density" >/dev/null
        fi
        dirs+=("$s")
    done
    for profile in paper uk eu-20mm us-ada es; do
        "$table" "$kind" "$profile" "${dirs[@]}"
    done
done
