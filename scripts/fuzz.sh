#!/usr/bin/env bash
# Runs umbral's cargo-fuzz targets (fuzz/, see docs/reliability.md,
# "Fuzzing"): installs cargo-fuzz if it is missing, builds every target,
# then runs each for SECS seconds of fuzzing (default 60), one after the
# other. Fails on the first crash, leak-free timeout or out-of-memory and
# prints the path of the input that caused it (replay it with
# `cargo fuzz run -s none -O -a TARGET PATH`).
#
#   scripts/fuzz.sh [--time SECS] [TARGET...]      (targets: las trajectory config)
#
# libFuzzer grows a working corpus in fuzz/target/corpus/TARGET (kept
# between runs, never committed); the committed seeds in fuzz/corpus/TARGET
# are only read. Builds use the one stable toolchain: no sanitizer (-s none;
# safe Rust), with debug assertions and overflow checks (-a).
set -euo pipefail
cd "$(dirname "$0")/.."

secs=60
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --time)
      [ $# -ge 2 ] || { echo "scripts/fuzz.sh: --time needs a number of seconds" >&2; exit 2; }
      secs="$2"
      shift 2
      ;;
    --time=*)
      secs="${1#--time=}"
      shift
      ;;
    -h|--help)
      sed -n '2,15p' "$0"
      exit 0
      ;;
    -*)
      echo "scripts/fuzz.sh: unknown option $1" >&2
      exit 2
      ;;
    *)
      targets+=("$1")
      shift
      ;;
  esac
done
case "$secs" in
  ''|*[!0-9]*) echo "scripts/fuzz.sh: --time wants whole seconds, not '$secs'" >&2; exit 2 ;;
esac
[ ${#targets[@]} -gt 0 ] || targets=(las trajectory config)

# The version this was set up with; --locked: its own tested dependencies.
CARGO_FUZZ_VERSION=0.13.2
if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "scripts/fuzz.sh: installing cargo-fuzz $CARGO_FUZZ_VERSION" >&2
  cargo install cargo-fuzz --locked --version "$CARGO_FUZZ_VERSION"
fi

# -O: optimised; -a: debug assertions and overflow checks on, so that an
# arithmetic overflow on bad input is found too. 16 codegen units build
# several times faster on 2 cores for a small loss of fuzzing speed.
build_flags=(-s none -O -a --codegen-units 16)
# The LAZ decoder runs on rayon; one worker thread per fuzzing process.
export RAYON_NUM_THREADS=1

for t in "${targets[@]}"; do
  if [ ! -f "fuzz/fuzz_targets/$t.rs" ]; then
    echo "scripts/fuzz.sh: no fuzz target '$t' (fuzz/fuzz_targets/$t.rs)" >&2
    exit 2
  fi
done

cargo fuzz build "${build_flags[@]}"

status=0
for t in "${targets[@]}"; do
  work="fuzz/target/corpus/$t"
  artifacts="fuzz/artifacts/$t"
  log="fuzz/target/fuzz-$t.log"
  mkdir -p "$work" "$artifacts"
  echo "== fuzzing $t for ${secs}s (log: $log)"
  set +e
  # -timeout: an input that runs longer than 10 s is a failure (a hang);
  # -rss_limit_mb: so is one that makes the process grow beyond 2 GiB.
  cargo fuzz run "${build_flags[@]}" "$t" "$work" "fuzz/corpus/$t" -- \
    -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 \
    -artifact_prefix="$artifacts/" -print_final_stats=1 >"$log" 2>&1
  rc=$?
  set -e
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -n 1 || true)
  units=$(find "$work" -type f | wc -l)
  if [ "$rc" -ne 0 ]; then
    crash=$(grep -o "Test unit written to [^ ]*" "$log" | tail -n 1 | sed 's/Test unit written to //')
    if [ -z "$crash" ]; then
      # Killed by a signal (SIGSEGV: a stack overflow): libFuzzer wrote no
      # unit, but the input is the target's last scratch file (fuzz/src/lib.rs),
      # in the newest umbral-fuzz-PID directory; keep a copy as the artifact.
      scratch=$(ls -td /dev/shm/umbral-fuzz-*/ "${TMPDIR:-/tmp}"/umbral-fuzz-*/ 2>/dev/null | head -n 1 || true)
      last=$( [ -n "$scratch" ] && ls -t "$scratch" | head -n 1 || true)
      if [ -n "$last" ]; then
        crash="$artifacts/signal-$(date +%Y%m%d-%H%M%S)-$last"
        cp "$scratch$last" "$crash"
      fi
    fi
    echo "scripts/fuzz.sh: target $t FAILED (exit $rc) after ${execs:-?} executions" >&2
    grep -m 5 -E "panicked at|ERROR: libFuzzer|SUMMARY" "$log" >&2 || tail -n 20 "$log" >&2
    echo "scripts/fuzz.sh: crash input: ${crash:-see $log}" >&2
    status=1
    break
  fi
  echo "   $t: ${execs:-?} executions in ${secs}s, ${cov:-cov: ?} edges, corpus $units inputs"
done
exit "$status"
