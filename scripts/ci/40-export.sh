#!/usr/bin/env bash
# CI step: real clients of the export formats.
#   1. sample files of a procedural duet (every format, rig and option) from the export crate's
#      example, with index.json saying what each holds (45-blender.sh checks them against it);
#   2. the Khronos glTF-Validator: 0 errors and 0 warnings on every .gltf, .glb, .vrma and .vrm
#      sample (it does not know the VRMC_ extensions: it reports them as infos);
#   3. the JSON document against openapi.yaml's `Dance` schema (ajv, JSON Schema 2020-12);
#   4. three.js GLTFLoader in headless Debian Chromium (playwright-core) loads the GLB, plays the
#      animation, checks that both dancers move and are visible, and saves a screenshot (our duet,
#      the Mixamo-named one with root bones, and the duet retargeted onto two characters);
#   5. three-vrm in the same Chromium plays each dancer's .vrma on its .vrm mannequin and checks
#      every humanoid bone against the JSON document's joint positions (1 mm).
# Artifacts: target/ci-artifacts/export/ (samples, index.json, preview.png),
# target/ci-artifacts/three-playback*.png, target/ci-artifacts/three-vrm.png.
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
  node "$CLIENTS/validate.mjs" "$SAMPLES"/*.gltf "$SAMPLES"/*.glb "$SAMPLES"/*.vrma "$SAMPLES"/*.vrm
check "JSON document matches openapi.yaml#/components/schemas/Dance" 60 \
  node "$CLIENTS/check-schema.mjs" openapi.yaml "$SAMPLES/duet.json"
check "three.js GLTFLoader plays the GLB in Chromium" 300 \
  node "$CLIENTS/three-playback.mjs" "$SAMPLES/duet.glb" "$ARTIFACTS/three-playback.png"
check "three.js plays the Mixamo-named GLB with root bones" 300 \
  node "$CLIENTS/three-playback.mjs" "$SAMPLES/duet-mixamo-root-bone.glb" "$ARTIFACTS/three-playback-mixamo.png"
check "three.js plays the duet retargeted onto two characters (Mixamo GLB, VRM)" 300 \
  node "$CLIENTS/three-playback.mjs" "$SAMPLES/duet-on-characters.glb" "$ARTIFACTS/three-playback-characters.png"
check "three-vrm plays each dancer's .vrma on its .vrm mannequin at the JSON positions" 300 \
  node "$CLIENTS/three-vrm.mjs" "$SAMPLES" "$ARTIFACTS/three-vrm.png"
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
