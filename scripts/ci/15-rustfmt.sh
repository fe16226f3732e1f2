#!/usr/bin/env bash
# CI step: the Rust sources are formatted (rustfmt.toml: 120 columns). Fix with `cargo fmt --all`.
set -euo pipefail
cd "$(dirname "$0")/../.."
if ! cargo fmt --version >/dev/null 2>&1; then
  echo "rustfmt is not installed (rustup component add rustfmt): skipped"
  exit 0
fi
cargo fmt --all -- --check
