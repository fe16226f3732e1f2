# Sourced (not run) by scripts that need a live `duodance serve` on loopback: CI steps and the
# load test. Run from the repository root, after `cargo build --release -p duodance`.
#
#   start_server ARGS...   picks a free port ($port), a fresh data dir ($data_dir) and log ($log),
#                          starts the server ($server = its pid) with ARGS, stops it and removes
#                          both on exit, and returns once /readyz answers (or exits 1 with the log).

start_server() {
  port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  data_dir=$(mktemp -d)
  log=$(mktemp)
  target/release/duodance serve --listen "127.0.0.1:$port" --data-dir "$data_dir" "$@" >"$log" 2>&1 &
  server=$!
  trap stop_server EXIT
  for _ in $(seq 1 120); do
    curl -fsS "http://127.0.0.1:$port/readyz" >/dev/null 2>&1 && return 0
    kill -0 "$server" 2>/dev/null || { echo "the server exited:"; cat "$log"; exit 1; }
    sleep 0.5
  done
  echo "the server never became ready:"
  cat "$log"
  exit 1
}

stop_server() {
  kill "$server" 2>/dev/null || true
  wait "$server" 2>/dev/null || true
  rm -rf "$data_dir" "$log"
}
