#!/usr/bin/env bash
# BENCHMARKS.md "Dashboard": the time of one `/v1/dashboard/streams` page
# request at 10,000 streams, for one or more orientd binaries, alternated
# ROUNDS times (default 3), each against a fresh daemon (--durability none
# --no-shm) holding 10,000 streams of 10 samples each (made by orient-load,
# --keep-streams). Per run, 300 back-to-back requests on one keep-alive
# connection for each of three pages: the first page (limit 50), the last
# page (offset 9950), and a filter matching 111 streams (`load-99`). Prints
# one markdown row per run and page: median and p90 ms, and the daemon's CPU
# per request.
#   crates/orient-load/bench/dashboard_list.sh [OUT] [ROUNDS] [ORIENTD ...]
# ORIENTD defaults to target/release/orientd; name two binaries (e.g. one
# built from an earlier commit) to compare them in the same run.
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT=${1:-$(mktemp -d /tmp/orient-dashlist.XXXXXX)}
ROUNDS=${2:-3}
shift $(($# < 2 ? $# : 2))
BINS=("$@")
[ ${#BINS[@]} -gt 0 ] || BINS=("${CARGO_TARGET_DIR:-target}/release/orientd")
mkdir -p "$OUT"
cargo build --workspace --release --bins -q
echo "commit $(git rev-parse --short HEAD), $(nproc) CPUs, load average: $(cut -d' ' -f1-3 /proc/loadavg), reports in $OUT" >&2
echo "| round | orientd | page | median | p90 | daemon CPU / request |"
echo "|---|---|---|---|---|---|"
run() { # ROUND BIN
  local round=$1 bin=$2 d="$OUT/$1-$(basename "$2")-$3"
  mkdir -p "$d"
  "$bin" --listen 127.0.0.1:0 --durability none --no-shm --data-dir "$d/data" --log warn >"$d/out" 2>"$d/err" &
  local pid=$!
  for _ in $(seq 100); do grep -q listening "$d/out" 2>/dev/null && break; sleep 0.05; done
  local url; url=$(sed -n 's/^listening on //p' "$d/out")
  "${CARGO_TARGET_DIR:-target}"/release/orient-load --url "$url" --streams 10000 --samples 10 --pace max --freshness-streams 0 \
    --keep-streams --progress never --json "$d/load.json" >"$d/load.txt" 2>&1
  python3 - "$url" "$pid" "$round" "$(basename "$bin")" <<'PY'
import http.client, os, statistics, sys, time, urllib.parse
url, pid, rnd, name = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
u = urllib.parse.urlsplit(url)
c = http.client.HTTPConnection(u.hostname, u.port)
tick = os.sysconf("SC_CLK_TCK")
def cpu():
    f = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / tick
for label, q in [("first 50", "offset=0&limit=50"), ("last 50", "offset=9950&limit=50"),
                 ("filter load-99", "filter=load-99&limit=50")]:
    c.request("GET", f"/v1/dashboard/streams?{q}"); r = c.getresponse(); body = r.read()
    assert r.status == 200, (r.status, body)
    times = []; c0 = cpu()
    for _ in range(300):
        t = time.perf_counter()
        c.request("GET", f"/v1/dashboard/streams?{q}"); r = c.getresponse(); r.read()
        times.append(time.perf_counter() - t)
        assert r.status == 200
    per = (cpu() - c0) / len(times)
    times.sort()
    print(f"| {rnd} | {name} | {label} | {1e3*statistics.median(times):.2f} ms "
          f"| {1e3*times[int(0.9*len(times))]:.2f} ms | {1e3*per:.2f} ms |")
PY
  kill -TERM "$pid"; wait "$pid" || true
}
for round in $(seq "$ROUNDS"); do
  i=0
  for b in "${BINS[@]}"; do run "$round" "$b" "$i"; i=$((i + 1)); done
done
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
