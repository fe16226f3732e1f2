#!/usr/bin/env bash
# Sets up everything DuoDance needs on a fresh Debian machine with Rust and Python 3.11:
# the ONNX Runtime library (from the pinned PyPI wheel), the Python training/evaluation venv, and a
# release build of the `duodance` binary. Idempotent: a second run only checks.
#   --no-python   skip the Python venv (serving needs none of it)
#   --serve       then start the server with the shipped default model (127.0.0.1:8080;
#                 any DUODANCE_* variable of `duodance serve --help` applies)
set -euo pipefail
cd "$(dirname "$0")/.."
WITH_PYTHON=1
SERVE=0
for arg in "$@"; do
  case "$arg" in
    --no-python) WITH_PYTHON=0 ;;
    --serve) SERVE=1 ;;
    *) echo "unknown option $arg" >&2; exit 2 ;;
  esac
done

# A fresh checkout grows to ~14 GB: the venv (torch from PyPI brings its CUDA wheels, ~7.5 GB) and
# the release build of the workspace and its tests (~6 GB). Say so up front rather than fail mid-pip.
free_kb=$(df -Pk . | awk 'NR == 2 { print $4 }')
if [ "${free_kb:-0}" -lt $((16 * 1024 * 1024)) ]; then
  echo "warning: $((free_kb / 1024 / 1024)) GB free here; setup and the tests need about 16 GB" >&2
fi

scripts/fetch-onnxruntime.sh

if [ "$WITH_PYTHON" = 1 ]; then
  VENV=model-export/.venv
  if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
  fi
  # requirements.txt pins every direct dependency; pip skips what is already satisfied.
  "$VENV/bin/pip" install -q -r model-export/requirements.txt
  # Make `python -m duodance_train.…` work from anywhere (an editable install without a build step).
  "$VENV/bin/python" -c 'import sys, sysconfig, pathlib; pathlib.Path(sysconfig.get_paths()["purelib"], "duodance_train.pth").write_text(sys.argv[1] + "\n")' "$PWD/model-export/src"
fi

cargo build --release --locked -p duodance
echo "setup done: target/release/duodance"
if [ "$SERVE" = 1 ]; then
  exec target/release/duodance serve
fi
