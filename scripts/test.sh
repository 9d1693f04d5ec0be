#!/usr/bin/env bash
# The test command (README "Test"): formatting, lints, then every test.
# Real third-party data is read from ../shared/data beside the checkout.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
cargo clippy --all-targets --locked -- -D warnings
# On a fresh target directory, cargo's rustc target probe right after the
# clippy build has been seen here to fail (rustc compiled a stray diagnostic
# text as its stdin source), and cargo caches that failure in
# target/.rustc_info.json for every later run. A real build error fails the
# second attempt too; a failed probe does not.
if ! cargo test --locked --all-targets --no-run; then
  echo "scripts/test.sh: test build failed; clearing cargo's rustc probe cache and trying once more" >&2
  rm -f target/.rustc_info.json
  cargo test --locked --all-targets --no-run
fi
cargo test --locked --all-targets
cargo test --locked --doc
