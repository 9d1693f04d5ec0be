#!/usr/bin/env bash
# Whole-run benchmark of `umbral diagnose` on simulated streets.
#
#   scripts/bench.sh [--length M] [--kinds K,K..] [--threads N] [--out DIR]
#                    [--seed S] [--method umbral|paper] [--scaling]
#                    [--repeat R]
#                    [--memory [--memory-lengths A,B]]
#
# For each street kind (default: straight) a street of M metres (default
# 100, default density, seed 1) is simulated into DIR (default
# target/bench; reused when already there). Then, in the same run, on the
# same file and with the same thread count (default 2):
#   decode    time to only decode the LAZ (examples/read_speed, best of R,
#             default 2, which also warms the page cache for the diagnosis);
#   diagnose  wall time of `umbral diagnose` in release (GNU time), best of
#             R runs, the same count as the decode (each run into a fresh
#             directory; R defaults to 1 with --memory), points/s, peak RSS (the largest of the R runs;
#             GNU time's maximum RSS, else summary.json's run.peak_rss_bytes);
#   ratio     diagnose / decode (target: <= 1.3).
#
# --scaling  the same at 1 and at 2 threads, and the speed-ups (target:
#            diagnose at 2 threads >= 1.8x faster than at 1).
# --memory   peak RSS of a 500 m and a 5 km straight street (or
#            --memory-lengths A,B) and their ratio (target: <= 1.2). LONG:
#            at default density 5.5 km is ~560 M points and ~3.3 GB of LAZ;
#            simulating takes ~12 min on 2 free cores (~0.8 Mpts/s) and the
#            diagnosis ~4-8 min, so plan ~25 min on a quiet machine. Run it
#            only on purpose; the streets are kept in DIR for the next run.
#
# Rows go to stdout and to DIR/bench.tsv. Needs GNU time for the RSS
# (/usr/bin/time; `apt-get install -y time`); without it the wall time is
# taken by the shell and the RSS from summary.json.
set -euo pipefail
cd "$(dirname "$0")/.."

length=100
kinds=straight
threads=2
out=target/bench
seed=1
method=umbral
scaling=0
memory=0
memory_lengths=500,5000
repeat=""

die() {
    echo "bench.sh: $*" >&2
    exit 2
}
while [ $# -gt 0 ]; do
    case "$1" in
    --length) length="${2:?--length needs metres}"; shift 2 ;;
    --kinds) kinds="${2:?--kinds needs a list}"; shift 2 ;;
    --threads) threads="${2:?--threads needs a count}"; shift 2 ;;
    --out) out="${2:?--out needs a directory}"; shift 2 ;;
    --seed) seed="${2:?--seed needs a number}"; shift 2 ;;
    --method) method="${2:?--method needs umbral or paper}"; shift 2 ;;
    --scaling) scaling=1; shift ;;
    --memory) memory=1; shift ;;
    --memory-lengths) memory_lengths="${2:?--memory-lengths needs A,B}"; shift 2 ;;
    --repeat) repeat="${2:?--repeat needs a count}"; shift 2 ;;
    -h | --help) sed -n '2,32p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) die "unknown argument $1 (see --help)" ;;
    esac
done
[[ "$length" =~ ^[0-9]+([.][0-9]+)?$ ]] || die "--length: not a number: $length"
[[ "$threads" =~ ^[1-9][0-9]*$ ]] || die "--threads: not a positive integer: $threads"
# The 5 km memory street takes minutes a run: once, unless asked.
[ -n "$repeat" ] || { [ "$memory" = 1 ] && repeat=1 || repeat=2; }
[[ "$repeat" =~ ^[1-9][0-9]*$ ]] || die "--repeat: not a positive integer: $repeat"
[[ "$memory_lengths" =~ ^[0-9]+,[0-9]+$ ]] || die "--memory-lengths: expected A,B"
kinds="${kinds//,/ }"

mkdir -p "$out"
cargo build --release --locked --bin umbral --example read_speed >&2
bin=target/release/umbral
reader=target/release/examples/read_speed
gnu_time=/usr/bin/time
[ -x "$gnu_time" ] || gnu_time=""
tsv="$out/bench.tsv"
[ -s "$tsv" ] || printf 'date\tkind\tlength_m\tthreads\tmethod\tpoints\tdecode_s\tdiagnose_s\tdiagnose_Mpts_s\tpeak_rss_MB\tratio\n' >"$tsv"

# street KIND LENGTH -> prints the street's directory (simulated if missing).
street() {
    local dir="$out/street-$1-${2}m-seed$seed"
    if [ ! -s "$dir/truth.json" ]; then
        echo "simulating $1, $2 m, seed $seed into $dir ..." >&2
        "$bin" --quiet simulate --kind "$1" --length "$2" --seed "$seed" -o "$dir" >&2
    fi
    echo "$dir"
}

# run_once DIR THREADS RES LOG -> sets one_s one_mb (one diagnosis)
run_once() {
    local dir="$1" n="$2" res="$3" log="$4" start
    rm -rf "$res"
    local cmd=("$bin" --quiet --threads "$n" diagnose "$dir/cloud.laz"
        -t "$dir/trajectory.csv" -o "$res" --method "$method")
    if [ -n "$gnu_time" ]; then
        "$gnu_time" -v -o "$log" "${cmd[@]}" >/dev/null
        one_s=$(awk -F': ' '/Elapsed \(wall clock\)/ {
            n = split($2, t, ":"); s = 0; for (i = 1; i <= n; i++) s = s * 60 + t[i]; print s }' "$log")
        one_mb=$(awk -F': ' '/Maximum resident set size/ {printf "%.0f", $2 / 1024}' "$log")
    else
        start=$(date +%s.%N)
        "${cmd[@]}" >/dev/null
        one_s=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN {printf "%.3f", b - a}')
        one_mb=$(grep -m1 '"peak_rss_bytes"' "$res/summary.json" | tr -dc '0-9' |
            awk '{ if ($1 == "") print "0"; else printf "%.0f", $1 / 1048576 }')
    fi
}

# measure DIR THREADS -> sets points decode_s diag_s rss_mb (best of
# $repeat for both times, the largest RSS)
measure() {
    local dir="$1" n="$2" line res log k
    line=$("$reader" "$dir/cloud.laz" 50000 "$repeat" "$n")
    points=$(sed -E 's/.*: ([0-9]+) points in ([0-9.]+) s.*/\1/' <<<"$line")
    decode_s=$(sed -E 's/.*: ([0-9]+) points in ([0-9.]+) s.*/\2/' <<<"$line")
    res="$out/run-$(basename "$dir")-t$n"
    log="$out/time-$(basename "$dir")-t$n.txt"
    diag_s=""
    rss_mb=0
    for ((k = 1; k <= repeat; k++)); do
        run_once "$dir" "$n" "$res" "$log"
        diag_s=$(awk -v a="$diag_s" -v b="$one_s" 'BEGIN {if (a == "" || b < a) print b; else print a}')
        rss_mb=$(awk -v a="$rss_mb" -v b="$one_mb" 'BEGIN {if (b > a) print b; else print a}')
    done
}

header() {
    printf '%-9s %8s %3s %11s %9s %10s %9s %9s %7s\n' kind length thr points decode_s diagnose_s Mpts/s RSS_MB ratio
}

# row KIND LENGTH THREADS: measures and prints one row.
row() {
    local dir
    dir=$(street "$1" "$2")
    measure "$dir" "$3"
    local mpts ratio
    mpts=$(awk -v p="$points" -v s="$diag_s" 'BEGIN {printf "%.2f", p / s / 1e6}')
    ratio=$(awk -v a="$diag_s" -v b="$decode_s" 'BEGIN {printf "%.2f", a / b}')
    printf '%-9s %6s m %3s %11s %9.2f %10.2f %9s %9s %7s\n' \
        "$1" "$2" "$3" "$points" "$decode_s" "$diag_s" "$mpts" "$rss_mb" "$ratio"
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$(date -u +%FT%TZ)" "$1" "$2" "$3" \
        "$method" "$points" "$decode_s" "$diag_s" "$mpts" "$rss_mb" "$ratio" >>"$tsv"
}

echo "# $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg), method $method, seed $seed"
if [ "$memory" = 1 ]; then
    short="${memory_lengths%,*}"
    long="${memory_lengths#*,}"
    echo "# --memory: $short m and $long m streets; long (see the header of this script)" >&2
    header
    row straight "$short" "$threads"
    rss_short=$rss_mb
    row straight "$long" "$threads"
    awk -v a="$rss_mb" -v b="$rss_short" -v l="$long" -v s="$short" \
        'BEGIN {printf "RSS(%s m) / RSS(%s m) = %.2f (target <= 1.2)\n", l, s, a / b}'
elif [ "$scaling" = 1 ]; then
    header
    for k in $kinds; do
        row "$k" "$length" 1
        d1=$diag_s r1=$decode_s
        row "$k" "$length" 2
        awk -v a="$d1" -v b="$diag_s" -v c="$r1" -v d="$decode_s" -v k="$k" \
            'BEGIN {printf "%s: speed-up 1 -> 2 threads: diagnose %.2fx (target >= 1.8), decode %.2fx\n", k, a / b, c / d}'
    done
else
    header
    for k in $kinds; do
        row "$k" "$length" "$threads"
    done
fi
echo "rows appended to $tsv" >&2
