#!/usr/bin/env bash
# CI step: everything about shipping that can be checked without a Docker engine.
#   hadolint (Dockerfile), shellcheck (entrypoint and CI scripts), the Kubernetes manifests
#   against the Kubernetes JSON schemas (strict: unknown fields fail), compose.yaml against the
#   compose-spec schema, every DUODANCE_* variable the files set being a real `duodance serve`
#   setting, the Dockerfile's COPY sources and build-stage workspace (docker/tests/
#   build_context_test.py), and the entrypoint's tests (a stub, then the real server).
#   Idempotent; the tools come from PyPI into target/ci-tools.
set -euo pipefail
cd "$(dirname "$0")/../.."
# Oldest Kubernetes minor the manifests must work on (preStop `sleep` needs 1.30).
KUBERNETES_VERSION=1.30.0
TOOLS=target/ci-tools/venv
BIN=${DUODANCE_BIN:-target/release/duodance}

if [ ! -x "$TOOLS/bin/python" ]; then python3 -m venv "$TOOLS"; fi
timeout 300 "$TOOLS/bin/pip" install -q --disable-pip-version-check -r docker/lint-requirements.txt
[ -x "$BIN" ] || timeout 1800 cargo build --release --locked -p duodance

passed=0
failed=0
check() { # check NAME COMMAND…: programs get a time bound; the local functions only grep
  local name=$1; shift
  [ "$(type -t "$1")" = function ] || set -- timeout 120 "$@"
  if "$@"; then
    passed=$((passed + 1)); echo "ok   $name"
  else
    failed=$((failed + 1)); echo "FAIL $name"
  fi
}

manifests=()
for file in docker/k8s/*.yaml; do
  [ "$(basename "$file")" = kustomization.yaml ] || manifests+=("$file")
done

# kustomization.yaml lists exactly the manifests of the folder.
kustomization_is_complete() {
  local listed
  listed=$(sed -n 's/^  - \(.*\.yaml\)$/docker\/k8s\/\1/p' docker/k8s/kustomization.yaml | sort)
  diff <(printf '%s\n' "${manifests[@]}" | sort) <(echo "$listed")
}

# Every DUODANCE_* name the image, compose file and manifests set is a flag's variable in
# `duodance serve --help`, so a renamed flag cannot silently leave a deployment on defaults.
settings_exist() {
  local known used unknown
  known=$("$BIN" serve --help | grep -o 'env: DUODANCE_[A-Z0-9_]*' | cut -d' ' -f2 | sort -u)
  used=$(grep -ho 'DUODANCE_[A-Z0-9][A-Z0-9_]*' docker/Dockerfile docker/compose.yaml "${manifests[@]}" | sort -u)
  unknown=$(comm -23 <(echo "$used") <(echo "$known"))
  if [ -n "$unknown" ]; then echo "not settings of duodance serve: $unknown"; return 1; fi
}

check "hadolint docker/Dockerfile" "$TOOLS/bin/hadolint" --config docker/.hadolint.yaml docker/Dockerfile
check "shellcheck" "$TOOLS/bin/shellcheck" docker/entrypoint.sh docker/tests/*.sh docker/bench/*.sh \
  scripts/ci/20-docs.sh scripts/ci/50-web.sh scripts/ci/60-docker-lint.sh scripts/ci/70-s3.sh \
  scripts/gen-cli-docs.sh server/web/vendor/vendor-three.sh
check "kubernetes schemas (strict, $KUBERNETES_VERSION)" \
  "$TOOLS/bin/kubernetes-validate" --strict --quiet -k "$KUBERNETES_VERSION" "${manifests[@]}"
check "kustomization lists every manifest" kustomization_is_complete
check "compose-spec schema" "$TOOLS/bin/check-jsonschema" --builtin-schema vendor.compose-spec docker/compose.yaml
check "DUODANCE_* names are serve settings" settings_exist
check "Dockerfile COPY sources and build-stage workspace" python3 docker/tests/build_context_test.py
check "entrypoint tests" docker/tests/entrypoint_test.sh
check "entrypoint runs the real server" docker/tests/entrypoint_live_test.sh "$BIN"

echo "docker lint: $passed passed, $failed failed"
[ "$failed" = 0 ]
