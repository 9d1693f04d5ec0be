#!/usr/bin/env bash
# The test command (README "Test"): formatting, lints, then every test.
# Real third-party data is read from ../shared/data beside the checkout.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
cargo clippy --all-targets --locked -- -D warnings
cargo test --locked --all-targets
cargo test --locked --doc
