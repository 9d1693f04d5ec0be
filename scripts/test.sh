#!/usr/bin/env bash
# The test command (README "Test"): formatting, every test, then lints.
# Real third-party data is read from ../shared/data beside the checkout.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
# The tests build before clippy: on a fresh target directory, cargo's
# rustc target probe for the test build failed here in most runs that
# came right after a clippy build, and never before one. It has also been
# seen to fail now and then (rustc compiled a stray
# diagnostic text as its stdin source; twice in a row once), and cargo
# caches that failure in target/.rustc_info.json. Clear it and try again,
# up to five times; a real build error fails every attempt.
for attempt in 1 2 3 4 5; do
  if cargo test --locked --all-targets --no-run; then
    break
  fi
  if [ "$attempt" = 5 ]; then
    exit 1
  fi
  echo "scripts/test.sh: test build failed (attempt $attempt); clearing cargo's rustc probe cache and trying again" >&2
  rm -f target/.rustc_info.json
  sleep 2
done
cargo test --locked --all-targets
cargo test --locked --doc
cargo clippy --all-targets --locked -- -D warnings
