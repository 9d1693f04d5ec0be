#!/usr/bin/env bash
# Soak: a long simulated street at reduced density, diagnosed to completion
# with its resident memory polled, then diagnosed again, killed with
# SIGKILL halfway through its stretches and resumed with --resume; the
# resumed outputs must equal the uninterrupted run's byte for byte
# (summary.json: all but its "run" block, which holds timings).
#
#   scripts/soak.sh [--length M] [--density-scale F] [--seed S] [--threads N] [--work DIR]
#
# Defaults: 5000 m, density scale 0.1, seed 1, all threads, a temporary
# work directory (kept, its path printed). Prints a figures table; the RSS
# samples are in WORK/rss-full.csv, WORK/rss-killed.csv and
# WORK/rss-resumed.csv (seconds; VmRSS, RssAnon and RssFile in kB).
# Needs python3 (to count journal records and compare summaries).
# Exit 0 when the resumed outputs match, 1 when they do not.
set -euo pipefail
cd "$(dirname "$0")/.."

length=5000
density=0.1
seed=1
threads=""
work=""
while [ $# -gt 0 ]; do
    case "$1" in
        --length) length="$2"; shift 2 ;;
        --density-scale) density="$2"; shift 2 ;;
        --seed) seed="$2"; shift 2 ;;
        --threads) threads="--threads $2"; shift 2 ;;
        --work) work="$2"; shift 2 ;;
        *) echo "soak.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
work="${work:-$(mktemp -d)}"
mkdir -p "$work"
command -v python3 >/dev/null || { echo "soak.sh: python3 missing" >&2; exit 2; }

cargo build --release --locked >&2
bin="$PWD/target/release/umbral"
street="$work/street"

# Whole records in a journal record file ("UJR1", u32 length, u64 checksum, payload).
records() {
    python3 - "$1" <<'EOF'
import struct, sys
try:
    b = open(sys.argv[1], 'rb').read()
except OSError:
    print(0); sys.exit()
at = n = 0
while len(b) >= at + 16 and b[at:at + 4] == b'UJR1':
    (ln,) = struct.unpack_from('<I', b, at + 4)
    if len(b) < at + 16 + ln:
        break
    at += 16 + ln
    n += 1
print(n)
EOF
}

# Seconds since the `date +%s.%N` time $1.
since() {
    awk -v a="$1" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }'
}

# Polls the resident memory of pid $1 once a second into $2 until it
# exits: VmRSS, and its anonymous (heap) and file-backed (the binary, the
# memory-mapped input) parts, in kB.
poll_rss() {
    local pid="$1" csv="$2" t0
    t0=$(date +%s.%N)
    echo "seconds,rss_kb,anon_kb,file_kb" >"$csv"
    while kill -0 "$pid" 2>/dev/null; do
        local rss
        rss=$(awk '/^VmRSS:/ {r = $2} /^RssAnon:/ {a = $2} /^RssFile:/ {f = $2}
                   END {if (r != "") print r "," a "," f}' "/proc/$pid/status" 2>/dev/null || true)
        [ -n "$rss" ] && echo "$(since "$t0"),$rss" >>"$csv"
        sleep 1
    done
}

if [ ! -f "$street/cloud.laz" ]; then
    echo "simulating ${length} m at density scale ${density} into $street" >&2
    t=$(date +%s)
    "$bin" --quiet $threads simulate --out "$street" --length "$length" \
        --density-scale "$density" --seed "$seed" >"$work/simulate.txt"
    echo "simulated in $(( $(date +%s) - t )) s" >&2
fi

# `exec`: the background job's pid ($!) is umbral's own, so kill -9 hits it.
diag() {
    exec "$bin" --quiet $threads diagnose "$street/cloud.laz" --trajectory "$street/trajectory.csv" --out "$1" "${@:2}"
}

# 1. Uninterrupted, RSS polled.
rm -rf "$work/full"
t=$(date +%s.%N)
(diag "$work/full") >"$work/full.txt" 2>&1 &
pid=$!
poll_rss "$pid" "$work/rss-full.csv"
wait "$pid"
full_s=$(since "$t")
stretches=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['counts']['stretches'])" "$work/full/summary.json")

# 2. Killed with SIGKILL once half of the stretches are committed.
rm -rf "$work/killed"
half=$(( stretches / 2 ))
t=$(date +%s.%N)
(diag "$work/killed") >"$work/killed.txt" 2>&1 &
pid=$!
poll_rss "$pid" "$work/rss-killed.csv" &
poller=$!
while [ "$(records "$work/killed/.umbral-journal/stretches.bin")" -lt "$half" ]; do
    kill -0 "$pid" 2>/dev/null || { echo "soak.sh: the run ended before it was killed" >&2; exit 1; }
    sleep 0.5
done
kill -9 "$pid"
wait "$pid" 2>/dev/null || true
wait "$poller" 2>/dev/null || true
killed_s=$(since "$t")
if [ -f "$work/killed/summary.json" ]; then
    echo "soak.sh: the run finished before kill -9 reached it" >&2
    exit 1
fi
committed=$(records "$work/killed/.umbral-journal/stretches.bin")
journal_bytes=$(stat -c %s "$work/killed/.umbral-journal/stretches.bin")

# 3. Resumed.
t=$(date +%s.%N)
(diag "$work/killed" --resume) >"$work/resumed.txt" 2>&1 &
pid=$!
poll_rss "$pid" "$work/rss-resumed.csv"
wait "$pid" || { echo "soak.sh: the resumed run failed (see $work/resumed.txt)" >&2; exit 1; }
resume_s=$(since "$t")

# Compare.
same=yes
for f in "$work/full"/*; do
    n=$(basename "$f")
    if [ "$n" = summary.json ]; then
        python3 - "$f" "$work/killed/$n" <<'EOF' || { echo "differs: $n" >&2; same=no; }
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
a.pop('run'); b.pop('run')
sys.exit(0 if a == b else 1)
EOF
    elif ! cmp -s "$f" "$work/killed/$n"; then
        echo "differs: $n" >&2
        same=no
    fi
done
[ "$(ls -A "$work/full" | sort)" = "$(ls -A "$work/killed" | sort)" ] || { echo "file sets differ" >&2; same=no; }

python3 - "$work" "$length" "$density" "$stretches" "$full_s" "$killed_s" "$committed" \
    "$journal_bytes" "$resume_s" "$same" <<'EOF'
import csv, json, sys
work, length, density, stretches, full_s, killed_s, committed, jbytes, resume_s, same = sys.argv[1:]
s = json.load(open(f"{work}/full/summary.json"))
rows = list(csv.DictReader(open(f"{work}/rss-full.csv")))
n = len(rows)
def q(col, a, b):
    part = rows[int(n * a):max(int(n * b), int(n * a) + 1)]
    return max(int(r[col] or 0) for r in part) / 1024 if part else float('nan')
quarters = lambda col: " / ".join(f"{q(col, k / 4, (k + 1) / 4):.0f}" for k in range(4))
print(f"street                 {length} m, density scale {density}, {s['counts']['points_read']} points, {stretches} stretches")
print(f"uninterrupted run      {float(full_s):.1f} s, peak RSS {s['run']['peak_rss_bytes'] / 2**20:.0f} MB (VmHWM)")
print(f"RSS by quarter of run  {quarters('rss_kb')} MB (max of 1 s samples, {n} samples)")
print(f"  anonymous (heap)     {quarters('anon_kb')} MB")
print(f"  file-backed          {quarters('file_kb')} MB")
print(f"killed run             SIGKILL after {float(killed_s):.1f} s, {committed} of {stretches} stretches committed, journal {int(jbytes) / 2**20:.1f} MB")
res = [int(r['rss_kb'] or 0) for r in csv.DictReader(open(f"{work}/rss-resumed.csv"))]
print(f"resumed run            {float(resume_s):.1f} s, peak RSS {max(res, default=0) / 1024:.0f} MB (max of 1 s samples)")
print(f"outputs identical      {same}")
EOF
echo "work directory: $work" >&2
[ "$same" = yes ]
