#!/usr/bin/env bash
# Peak memory and speed of the simulator for a 200 m and a 1 km street.
# Memory must not grow with the street length (the scene is kept in blocks
# within range of the scanner and the cloud is streamed to disk).
#
#   scripts/sim_memory.sh [OUT_BASE]      (default: a temporary directory)
#
# Needs GNU time (/usr/bin/time; `apt-get install -y time`).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x /usr/bin/time ]; then
    echo "sim_memory.sh: /usr/bin/time missing (apt-get install -y time)" >&2
    exit 2
fi
base="${1:-$(mktemp -d)}"
mkdir -p "$base"
cargo build --release --example simulate >&2
bin=target/release/examples/simulate
printf '%-8s %12s %10s %12s %12s %10s\n' length points seconds points/s peak_RSS_MB laz_MB
for len in 200 1000; do
    out="$base/sim_$len"
    log="$base/time_$len.txt"
    /usr/bin/time -v "$bin" --out "$out" --length "$len" --seed 1 --no-progress \
        >"$base/summary_$len.json" 2>"$log"
    rss_kb=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$log")
    wall=$(awk -F': ' '/Elapsed \(wall clock\)/ {print $2}' "$log")
    secs=$(echo "$wall" | awk -F: '{ if (NF==3) print $1*3600+$2*60+$3; else print $1*60+$2 }')
    points=$(grep -m1 '"points"' "$base/summary_$len.json" | tr -dc '0-9')
    laz=$(stat -c %s "$out/cloud.laz")
    awk -v l="$len" -v p="$points" -v s="$secs" -v r="$rss_kb" -v z="$laz" \
        'BEGIN { printf "%-8s %12d %10.1f %12.0f %12.1f %10.1f\n", l" m", p, s, p/s, r/1024, z/1048576 }'
done
echo "outputs in $base" >&2
