-- wrk script: single-sample JSON POSTs, one stream per wrk thread (-c = -t),
-- t_ns increasing by 1 ms per request, to single-<thread>-1 (created
-- beforehand by create_streams.py).
local counter = 0

function setup(thread)
  counter = counter + 1
  thread:set("tid", counter)
end

function init(args)
  t = 0
  path = string.format("/v1/streams/single-%d-1", tid)
end

function request()
  t = t + 1000000
  local body = string.format('{"samples":[{"t_ns":%d,"gyro":[0.1,0.2,0.3]}]}', t)
  return wrk.format("POST", path .. "/samples", {["Content-Type"] = "application/json"}, body)
end

function done(summary, latency, requests)
  io.write(string.format("RESULT requests_per_s=%.0f requests=%d http_errors=%d p50_us=%d p99_us=%d p999_us=%d\n",
    summary.requests / (summary.duration / 1e6), summary.requests, summary.errors.status,
    latency:percentile(50), latency:percentile(99), latency:percentile(99.9)))
end
