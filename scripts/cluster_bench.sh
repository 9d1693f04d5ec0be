#!/usr/bin/env bash
# Measures a sharded run against a single run of `umbral diagnose`, for
# docs/cluster.md: the time and peak memory of `umbral plan`, of every
# shard (`diagnose --plan DIR --shard K`, run one after the other as a
# cluster would run them side by side), of `umbral merge`, and of one
# `diagnose` over the whole street; checks that the merge equals the single
# run byte for byte. The simulated cloud is cut into P time-ordered pieces
# (examples/split_cloud.rs), as campaigns are delivered, so that a shard
# reads only the pieces near its stretches.
#
#   scripts/cluster_bench.sh [--length M] [--density-scale F] [--shards N]
#                            [--pieces P] [--threads T] [--seed S] [--work DIR]
#
# Defaults: a 400 m straight street at density scale 0.5, 4 shards, 16
# pieces, 2 threads, seed 3, in target/cluster-bench (the street is reused
# when it is already there). Needs GNU time (/usr/bin/time); builds the
# release binary and example. Rows go to stdout and to WORK/cluster.tsv.
set -euo pipefail
cd "$(dirname "$0")/.."

length=400
density=0.5
shards=4
pieces=16
threads=2
seed=3
work=target/cluster-bench
while [ $# -gt 0 ]; do
  case "$1" in
    --length) length="$2"; shift 2 ;;
    --density-scale) density="$2"; shift 2 ;;
    --shards) shards="$2"; shift 2 ;;
    --pieces) pieces="$2"; shift 2 ;;
    --threads) threads="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --work) work="$2"; shift 2 ;;
    -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
    *) echo "scripts/cluster_bench.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
[ -x /usr/bin/time ] || { echo "scripts/cluster_bench.sh: needs GNU time (apt-get install -y time)" >&2; exit 2; }

cargo build --release --bins --example split_cloud >&2
u="$PWD/target/release/umbral"
mkdir -p "$work"
work="$(cd "$work" && pwd)"
street="$work/street-${length}m-d${density}-seed${seed}"
if [ ! -f "$street/cloud.laz" ]; then
  "$u" --quiet simulate --out "$street" --length "$length" --seed "$seed" \
    --density-scale "$density" >&2
fi
traj="$street/trajectory.csv"
if [ ! -f "$street/pieces-$pieces/piece-0.laz" ]; then
  target/release/examples/split_cloud "$street/cloud.laz" "$street/pieces-$pieces" "$pieces" >&2
fi
clouds=()
for ((k = 0; k < pieces; k++)); do clouds+=("$street/pieces-$pieces/piece-$k.laz"); done
tsv="$work/cluster.tsv"

# Runs a command under GNU time; prints "wall_s rss_mb".
timed() {
  local log
  log="$(mktemp)"
  /usr/bin/time -f "%e %M" -o "$log" "$@" >/dev/null
  awk '{ printf "%.2f %.0f\n", $1, $2 / 1024 }' "$log"
  rm -f "$log"
}

echo "# $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg), $length m, density scale $density, seed $seed, $pieces pieces, $shards shards, $threads threads"
points=$("$u" info "$street/cloud.laz" --header-only --json | sed -n 's/.*"point_count": *\([0-9]*\).*/\1/p' | head -1)
echo "points: $points"

rm -rf "$work/single" "$work/plan" "$work/merged"
read -r single_s single_mb < <(timed "$u" --quiet --threads "$threads" diagnose "${clouds[@]}" -t "$traj" -o "$work/single")
read -r plan_s plan_mb < <(timed "$u" --quiet plan "${clouds[@]}" -t "$traj" -o "$work/plan" --shards "$shards")
printf 'step\twall_s\tpeak_rss_mb\n' | tee "$tsv"
printf 'single run\t%s\t%s\n' "$single_s" "$single_mb" | tee -a "$tsv"
printf 'plan\t%s\t%s\n' "$plan_s" "$plan_mb" | tee -a "$tsv"
sum=0
max_shard=0
for ((k = 0; k < shards; k++)); do
  read -r s mb < <(timed "$u" --quiet --threads "$threads" diagnose --plan "$work/plan" --shard "$k")
  files=$(python3 -c 'import json, sys; print(len(json.load(open(sys.argv[1]))["shards"][int(sys.argv[2])]["inputs"]))' "$work/plan/plan.json" "$k")
  printf 'shard %d (%s of %s pieces)\t%s\t%s\n' "$k" "$files" "$pieces" "$s" "$mb" | tee -a "$tsv"
  sum=$(awk -v a="$sum" -v b="$s" 'BEGIN { print a + b }')
  max_shard=$(awk -v a="$max_shard" -v b="$s" 'BEGIN { print (b > a) ? b : a }')
done
read -r merge_s merge_mb < <(timed "$u" --quiet --threads "$threads" merge "$work/plan" -o "$work/merged")
printf 'merge\t%s\t%s\n' "$merge_s" "$merge_mb" | tee -a "$tsv"

same=yes
for f in "$work/single"/*; do
  b="$(basename "$f")"
  [ "$b" = summary.json ] && continue
  cmp -s "$f" "$work/merged/$b" || { same="no ($b differs)"; break; }
done
echo "shards in sequence: $sum s; slowest shard: $max_shard s"
awk -v s="$single_s" -v p="$plan_s" -v t="$sum" -v m="$merge_s" -v x="$max_shard" -v n="$points" 'BEGIN {
  printf "node time of the sharded run (plan + shards + merge) / single run: %.2f\n", (p + t + m) / s
  printf "wall time with every shard at once (plan + slowest shard + merge) / single run: %.2f\n", (p + x + m) / s
  printf "single-run throughput: %.2f Mpts/s\n", n / s / 1e6
}'
echo "merged outputs equal the single run's (summary.json aside): $same"
