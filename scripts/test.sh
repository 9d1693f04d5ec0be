#!/usr/bin/env bash
# The test command (README "Test"): formatting, every test, then lints.
# Real third-party data is read from ../shared/data beside the checkout.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
# cargo's rustc probes read /dev/null as their stdin: if it has been
# replaced by a regular file (see .ci/run), every build fails with a
# confusing "failed to run rustc" error. Say so plainly instead.
if [ ! -c /dev/null ]; then
  echo "scripts/test.sh: /dev/null is not the null device (a program replaced it with a regular file); as root: rm -f /dev/null && mknod -m 666 /dev/null c 1 3" >&2
  exit 1
fi
cargo test --locked --all-targets
cargo test --locked --doc
cargo clippy --all-targets --locked -- -D warnings
