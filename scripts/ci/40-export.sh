#!/usr/bin/env bash
# CI step: real clients of the export formats.
#   1. sample files of a procedural duet (every format, rig and option) from the export crate's
#      example, with index.json saying what each holds (45-blender.sh checks them against it);
#   2. the Khronos glTF-Validator: 0 errors and 0 warnings on every .gltf and .glb sample;
#   3. the JSON document against openapi.yaml's `Dance` schema (ajv, JSON Schema 2020-12);
#   4. three.js GLTFLoader in headless Debian Chromium (playwright-core) loads the GLB, plays the
#      animation, checks that both dancers move and are visible, and saves a screenshot.
# Artifacts: target/ci-artifacts/export/ (samples, index.json, preview.png), target/ci-artifacts/three-playback*.png.
# Idempotent: installs Debian chromium and the pinned npm packages only when missing.
set -euo pipefail
cd "$(dirname "$0")/../.."
CLIENTS=tests/export
ARTIFACTS=target/ci-artifacts
SAMPLES=$ARTIFACTS/export

if [ ! -x /usr/bin/chromium ]; then
  timeout 300 apt-get update -qq
  DEBIAN_FRONTEND=noninteractive timeout 900 apt-get install -y -qq --no-install-recommends chromium
fi
if ! (cd "$CLIENTS" && npm ls --silent >/dev/null 2>&1); then
  (cd "$CLIENTS" && timeout 300 npm ci --no-audit --no-fund --silent)
fi
# Release profile: `cargo test --workspace --release` (scripts/test.sh) has built the example.
timeout 1200 cargo run --release --locked -q -p duodance-export --example write_samples -- "$SAMPLES" 10

passed=0
failed=0
check() { # check NAME SECONDS COMMAND…
  local name=$1 seconds=$2
  shift 2
  if timeout "$seconds" "$@"; then
    passed=$((passed + 1)); echo "ok   $name"
  else
    failed=$((failed + 1)); echo "FAIL $name"
  fi
}
check "glTF-Validator: 0 errors, 0 warnings" 120 \
  node "$CLIENTS/validate.mjs" "$SAMPLES"/*.gltf "$SAMPLES"/*.glb
check "JSON document matches openapi.yaml#/components/schemas/Dance" 60 \
  node "$CLIENTS/check-schema.mjs" openapi.yaml "$SAMPLES/duet.json"
check "three.js GLTFLoader plays the GLB in Chromium" 300 \
  node "$CLIENTS/three-playback.mjs" "$SAMPLES/duet.glb" "$ARTIFACTS/three-playback.png"
check "three.js plays the Mixamo-named GLB with root bones" 300 \
  node "$CLIENTS/three-playback.mjs" "$SAMPLES/duet-mixamo-root-bone.glb" "$ARTIFACTS/three-playback-mixamo.png"
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
