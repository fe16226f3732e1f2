#!/usr/bin/env bash
# CI step: the web page at / in a real browser (Debian's chromium driven by playwright-core):
# upload a short song, see the progress, playback in sync with the music, downloads of every
# format; a screenshot lands in target/ci-artifacts/web-page.png. Also checks that the vendored
# three.js is byte-identical to its pinned npm package. Idempotent; installs what it needs.
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${DUODANCE_BIN:-target/release/duodance}

if ! command -v chromium >/dev/null; then
  timeout 600 apt-get update -qq
  DEBIAN_FRONTEND=noninteractive timeout 900 apt-get install -y -qq --no-install-recommends chromium
fi
timeout 300 server/web/vendor/vendor-three.sh --check
timeout 300 npm ci --prefix tests/web --no-audit --no-fund --loglevel=error
[ -x "$BIN" ] || timeout 1800 cargo build --release --locked -p duodance

cd tests/web
DUODANCE_BIN="$BIN" timeout 420 node --test --test-reporter=spec page.test.mjs
