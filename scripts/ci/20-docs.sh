#!/usr/bin/env bash
# CI step: the committed CLI and configuration reference (docs/cli.md) matches the code.
set -euo pipefail
cd "$(dirname "$0")/../.."
timeout 1800 scripts/gen-cli-docs.sh --check
