#!/usr/bin/env bash
# The whole test suite: the command README.md gives and .ci/run runs.
# 1. setup (idempotent), 2. Rust tests (release profile: the numeric code is slow unoptimised),
# 3. Python tests of model-export/, 4. every CI step in scripts/ci/ in name order (browser,
# validator, schemathesis, S3, docs checks), each bounded in time and installing what it needs.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
passed=0
failed=0
failures=()

step() {
  local name=$1; shift
  local t0=$(date +%s)
  echo "::: $name"
  if "$@"; then
    passed=$((passed + 1)); echo "::: $name passed ($(( $(date +%s) - t0 )) s)"
  else
    failed=$((failed + 1)); failures+=("$name"); echo "::: $name FAILED ($(( $(date +%s) - t0 )) s)"
  fi
}

scripts/setup.sh
step "cargo test" cargo test --workspace --release --locked --no-fail-fast
step "pytest model-export" bash -c 'cd model-export && OMP_NUM_THREADS=2 .venv/bin/python -m pytest -q'
for ci_step in scripts/ci/*.sh; do
  [ -e "$ci_step" ] || continue
  step "$(basename "$ci_step")" "$ci_step"
done

echo "total $(( $(date +%s) - start )) s"
[ ${#failures[@]} -eq 0 ] || echo "failed steps: ${failures[*]}"
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
