-- wrk script: POST a short clip to /v1/dances with a new seed per request (so every request
-- generates instead of hitting the result store), and count answers by status.
-- Environment: LOADTEST_CLIP (path of the audio file), LOADTEST_STEPS (DDIM steps).

local clip_path = os.getenv("LOADTEST_CLIP")
local steps = os.getenv("LOADTEST_STEPS") or "4"
local file = assert(io.open(clip_path, "rb"))
wrk.method = "POST"
wrk.body = file:read("*a")
file:close()
wrk.headers["Content-Type"] = "application/octet-stream"

local threads = {}
local thread_count = 0

function setup(thread)
  thread_count = thread_count + 1
  thread:set("thread_index", thread_count)
  table.insert(threads, thread)
end

function init(args)
  seed = thread_index * 1000000
  ok, too_many, unavailable, other = 0, 0, 0, 0
end

function request()
  seed = seed + 1
  return wrk.format(nil, "/v1/dances?steps=" .. steps .. "&seed=" .. seed)
end

function response(status, headers, body)
  if status >= 200 and status < 300 then ok = ok + 1
  elseif status == 429 then too_many = too_many + 1
  elseif status == 503 then unavailable = unavailable + 1
  else other = other + 1 end
end

function done(summary, latency, requests)
  local counts = { ok = 0, too_many = 0, unavailable = 0, other = 0 }
  for _, thread in ipairs(threads) do
    for name, _ in pairs(counts) do
      counts[name] = counts[name] + (thread:get(name) or 0)
    end
  end
  local seconds = summary.duration / 1e6
  local errors = summary.errors
  io.write(string.format(
    "RESULT requests=%d seconds=%.1f throughput_rps=%.2f p50_ms=%.0f p95_ms=%.0f p99_ms=%.0f max_ms=%.0f " ..
    "s2xx=%d s429=%d s503=%d sother=%d socket_errors=%d timeouts=%d\n",
    summary.requests, seconds, summary.requests / seconds,
    latency:percentile(50) / 1000, latency:percentile(95) / 1000, latency:percentile(99) / 1000,
    latency.max / 1000, counts.ok, counts.too_many, counts.unavailable, counts.other,
    errors.connect + errors.read + errors.write, errors.timeout))
end
