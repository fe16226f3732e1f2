#!/usr/bin/env bash
# Tests docker/entrypoint.sh without an image: command dispatch and worker sizing against a stub
# `duodance` and fake cgroup files, and the health check against small local HTTP servers.
# Run: docker/tests/entrypoint_test.sh   (prints "N passed, N failed"; exit 1 on any failure)
set -uo pipefail
cd "$(dirname "$0")/../.." || exit 1
ENTRYPOINT=docker/entrypoint.sh
# shellcheck source=docker/tests/lib.sh
. docker/tests/lib.sh
work=$(mktemp -d)
server_pids=()
cleanup() {
  for pid in "${server_pids[@]}"; do kill "$pid" 2>/dev/null; done
  rm -rf "$work"
}
trap cleanup EXIT

passed=0
failed=0
check() { # check NAME EXPECTED ACTUAL
  if [ "$2" = "$3" ]; then
    passed=$((passed + 1)); echo "ok   $1"
  else
    failed=$((failed + 1)); echo "FAIL $1: expected '$2', got '$3'"
  fi
}

# A stub `duodance` that prints what it was asked to do.
cat >"$work/duodance" <<'EOF'
#!/usr/bin/env bash
echo "args=[$*] workers=${DUODANCE_WORKERS:-unset}"
EOF
chmod +x "$work/duodance"
run() { DUODANCE_BIN="$work/duodance" DUODANCE_CGROUP_CPU_MAX="$work/cpu.max" "$ENTRYPOINT" "$@"; }

echo "300000 100000" >"$work/cpu.max"
check "no arguments serve with workers = CPU quota" "args=[serve] workers=3" "$(unset DUODANCE_WORKERS; run)"
check "serve flags are passed through" "args=[serve --listen 0.0.0.0:9000] workers=3" \
  "$(unset DUODANCE_WORKERS; run serve --listen 0.0.0.0:9000)"
check "bare flags mean serve" "args=[serve --workers 1] workers=3" "$(unset DUODANCE_WORKERS; run --workers 1)"
check "an explicit DUODANCE_WORKERS wins" "args=[serve] workers=5" "$(DUODANCE_WORKERS=5 run serve)"
echo "150000 100000" >"$work/cpu.max"
check "a fractional quota rounds down" "args=[serve] workers=1" "$(unset DUODANCE_WORKERS; run)"
echo "20000 100000" >"$work/cpu.max"
check "a quota under one CPU still gets one worker" "args=[serve] workers=1" "$(unset DUODANCE_WORKERS; run)"
echo "max 100000" >"$work/cpu.max"
check "no quota uses every core" "args=[serve] workers=$(nproc)" "$(unset DUODANCE_WORKERS; run)"
rm "$work/cpu.max"
check "no cgroup file uses every core" "args=[serve] workers=$(nproc)" "$(unset DUODANCE_WORKERS; run)"
check "other subcommands go to duodance unchanged" "args=[generate song.mp3 --out d.glb] workers=unset" \
  "$(unset DUODANCE_WORKERS; run generate song.mp3 --out d.glb)"
check "programs on PATH run as themselves" "$(uname -s)" "$(run uname -s)"

# Health check: a one-route HTTP server answering /healthz with a chosen status.
# Runs in this shell (not in $(…), which would wait for the server's stdout to close).
start_server() { # start_server STATUS; its port is then in $work/port.STATUS
  local port_file="$work/port.$1"
  python3 - "$1" "$port_file" >/dev/null 2>&1 <<'EOF' &
import http.server, sys
status, port_file = int(sys.argv[1]), sys.argv[2]
class Handler(http.server.BaseHTTPRequestHandler):
    def do_GET(self):
        self.send_response(status if self.path == "/healthz" else 404)
        self.send_header("Content-Length", "0")
        self.end_headers()
    def log_message(self, *args):
        pass
server = http.server.HTTPServer(("127.0.0.1", 0), Handler)
open(port_file, "w").write(str(server.server_port))
server.serve_forever()
EOF
  server_pids+=($!)
  for _ in $(seq 100); do [ -s "$port_file" ] && break; sleep 0.05; done
}
start_server 200
start_server 503
healthy_port=$(cat "$work/port.200")
sick_port=$(cat "$work/port.503")
health() { DUODANCE_LISTEN=$1 "$ENTRYPOINT" healthcheck 2>/dev/null && echo healthy || echo unhealthy; }
check "healthcheck passes on 200" healthy "$(health "127.0.0.1:$healthy_port")"
check "healthcheck reads a 0.0.0.0 listen address as loopback" healthy "$(health "0.0.0.0:$healthy_port")"
check "healthcheck fails on 503" unhealthy "$(health "127.0.0.1:$sick_port")"
# A port that was just free: nothing listens there.
closed_port=$(free_port)
check "healthcheck fails when nothing listens" unhealthy "$(health "127.0.0.1:$closed_port")"

echo "entrypoint: $passed passed, $failed failed"
[ "$failed" = 0 ]
