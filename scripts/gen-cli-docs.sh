#!/usr/bin/env bash
# Writes docs/cli.md, the command-line and configuration reference, from the binary's own clap
# help, so the reference cannot drift from the code.
#   scripts/gen-cli-docs.sh           regenerate docs/cli.md
#   scripts/gen-cli-docs.sh --check   fail if docs/cli.md differs from what the code says (CI)
# Uses $DUODANCE_BIN or target/release/duodance, building the latter when missing.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${DUODANCE_BIN:-target/release/duodance}
OUT=docs/cli.md
MODE=${1:-write}
case "$MODE" in write|--check) ;; *) echo "usage: $0 [--check]" >&2; exit 2 ;; esac
[ -x "$BIN" ] || cargo build --release --locked -p duodance

# A clean environment, since clap prints the current value of every [env: …] variable that is
# set; and argv[0] = duodance, since clap's usage lines name the binary as it was called.
help_of() {
  # shellcheck disable=SC2016  # "$0" and "$@" belong to the inner shell.
  env -i PATH="$PATH" COLUMNS=100 bash -c 'exec -a duodance "$0" "$@"' "$BIN" "$@" --help
}

# Subcommand names from the "Commands:" section of the top-level help (without `help`).
subcommands() {
  help_of | awk '/^Commands:/ { listing = 1; next } listing && /^[^ ]/ { listing = 0 }
                 listing && $1 != "help" { print $1 }'
}

render() {
  echo "# Command-line and configuration reference"
  echo
  echo "Generated from the code by \`scripts/gen-cli-docs.sh\` (CI checks it is current: do not edit)."
  echo "Every \`serve\` flag can also be set by the environment variable shown as \`[env: …]\`, which is"
  echo "how the container image (\`docker/\`) is configured."
  echo
  echo "## \`duodance\`"
  echo
  echo '```text'
  help_of
  echo '```'
  local command
  for command in $(subcommands); do
    echo
    echo "## \`duodance $command\`"
    echo
    echo '```text'
    help_of "$command"
    echo '```'
  done
}

if [ "$MODE" = --check ]; then
  if ! diff -u "$OUT" <(render); then
    echo "$OUT is out of date: run scripts/gen-cli-docs.sh and commit the result" >&2
    exit 1
  fi
  echo "$OUT matches the code"
else
  render >"$OUT"
  echo "wrote $OUT"
fi
