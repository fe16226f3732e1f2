#!/usr/bin/env bash
# Entry point of the DuoDance image (docker/Dockerfile).
#   serve [FLAGS] | FLAGS…   run `duodance serve`, sizing the worker pool to the container's CPU
#                            limit unless DUODANCE_WORKERS is set
#   healthcheck              exit 0 if and only if GET /healthz answers 200 (Docker HEALTHCHECK)
#   PROGRAM [ARGS]           a program on PATH (bash, …) runs as is
#   SUBCOMMAND [ARGS]        anything else goes to `duodance` (generate, beats, --help, …)
# Tested without an image by docker/tests/entrypoint_test.sh.
set -euo pipefail

DUODANCE_BIN=${DUODANCE_BIN:-duodance}
# cgroup v2 CPU limit: "QUOTA PERIOD" in microseconds, or "max PERIOD" for no limit.
CGROUP_CPU_MAX=${DUODANCE_CGROUP_CPU_MAX:-/sys/fs/cgroup/cpu.max}
HEALTHCHECK_TIMEOUT_S=${DUODANCE_HEALTHCHECK_TIMEOUT_S:-3}

# Whole CPUs this container may use: the cgroup quota rounded down (at least 1), else every core.
# A worker keeps about one core busy, so more workers than this only adds latency.
cpu_limit() {
  local quota period
  if [ -r "$CGROUP_CPU_MAX" ] && read -r quota period <"$CGROUP_CPU_MAX" && [ "$quota" != max ]; then
    local cpus=$((quota / period))
    echo $((cpus > 0 ? cpus : 1))
  else
    nproc
  fi
}

serve() {
  export DUODANCE_WORKERS=${DUODANCE_WORKERS:-$(cpu_limit)}
  exec "$DUODANCE_BIN" serve "$@"
}

# GET /healthz on the address the server listens on (DUODANCE_LISTEN, HOST:PORT or [V6]:PORT),
# with bash's /dev/tcp so the image needs no HTTP client.
healthcheck() {
  local listen=${DUODANCE_LISTEN:-127.0.0.1:8080}
  local port=${listen##*:}
  local host=${listen%:*}
  host=${host#[}
  host=${host%]}
  case "$host" in "" | 0.0.0.0) host=127.0.0.1 ;; "::") host=::1 ;; esac
  local status_line
  # shellcheck disable=SC2016  # $0, $1 and $line belong to the inner shell.
  if ! status_line=$(timeout "$HEALTHCHECK_TIMEOUT_S" bash -c '
      exec 3<>"/dev/tcp/$0/$1"
      printf "GET /healthz HTTP/1.1\r\nHost: %s\r\nConnection: close\r\n\r\n" "$0" >&3
      IFS= read -r line <&3 && printf "%s" "$line"' "$host" "$port" 2>/dev/null); then
    echo "unhealthy: no answer from $host:$port" >&2
    return 1
  fi
  status_line=${status_line%$'\r'}
  case "$status_line" in
    "HTTP/1."[01]" 200"*) return 0 ;;
    *) echo "unhealthy: $host:$port answered '$status_line'" >&2; return 1 ;;
  esac
}

first=${1:-serve}
case "$first" in
  serve) shift $(($# > 0 ? 1 : 0)); serve "$@" ;;
  -*) serve "$@" ;;
  healthcheck) healthcheck ;;
  *)
    if command -v "$first" >/dev/null 2>&1; then exec "$@"; fi
    exec "$DUODANCE_BIN" "$@"
    ;;
esac
