#!/usr/bin/env bash
# CI step: the committed CLI and configuration reference (docs/cli.md) matches the code, and the
# API docs build without warnings (a public doc that links a private item is a dead link).
set -euo pipefail
cd "$(dirname "$0")/../.."
timeout 1800 scripts/gen-cli-docs.sh --check
RUSTDOCFLAGS="-D warnings" timeout 1800 cargo doc --workspace --no-deps --release --locked --quiet
echo "cargo doc: no warnings"
