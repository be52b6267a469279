-- wrk script: replays pre-generated consecutive sample batches (bench_bodies)
-- into one stream per wrk thread (use as many connections as threads, -c = -t,
-- so each stream's batches arrive in order). After the K batches the thread
-- moves on to its next stream, wrk-<thread>-<cycle>, and starts over; the
-- streams are created beforehand by create_streams.py.
-- Env: BODIES=dir, FORMAT=json|pb, K=batches, N=samples per batch,
-- PREFIX=stream name prefix (default wrk).
local K = tonumber(os.getenv("K") or "50")
local N = tonumber(os.getenv("N") or "1000")
local fmt = os.getenv("FORMAT") or "json"
local dir = os.getenv("BODIES") or "bench-bodies"
local prefix = os.getenv("PREFIX") or "wrk"
local counter = 0

function setup(thread)
  counter = counter + 1
  thread:set("tid", counter)
end

function init(args)
  bodies = {}
  for b = 0, K - 1 do
    local name = (fmt == "pb") and string.format("%s/pb_%d.bin", dir, b) or string.format("%s/json_%d.json", dir, b)
    local f = assert(io.open(name, "rb"))
    bodies[b + 1] = f:read("*a")
    f:close()
  end
  ctype = (fmt == "pb") and "application/x-protobuf" or "application/json"
  k = 0
  cycle = 0
end

function request()
  if k == 0 then
    cycle = cycle + 1
    path = string.format("/v1/streams/%s-%d-%d", prefix, tid, cycle)
    k = 1
  end
  local body = bodies[k]
  k = k + 1
  if k > K then k = 0 end
  return wrk.format("POST", path .. "/samples", {["Content-Type"] = ctype}, body)
end

function done(summary, latency, requests)
  local posts = summary.requests
  io.write(string.format("RESULT samples_per_s=%.0f requests=%d http_errors=%d p50_us=%d p99_us=%d\n",
    posts * N / (summary.duration / 1e6), summary.requests,
    summary.errors.status, latency:percentile(50), latency:percentile(99)))
end
