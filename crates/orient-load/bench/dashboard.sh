#!/usr/bin/env bash
# BENCHMARKS.md §10: does an open dashboard slow ingest? One release daemon
# (--durability none --no-shm), a 100-stream coning fleet at --pace max for
# 10 s per round (batch 100, 8 connections), rounds alternating without and
# with 3 headless Chromium dashboards open (each watching its own stream over
# the WebSocket, polling the list, health and forces as the page does), same
# daemon, same run. Prints one markdown row per round; reports kept in OUT.
#   crates/orient-load/bench/dashboard.sh [OUT] [ROUNDS]
# PROFILE=dev uses target/debug (the test profile) instead of a release build;
# NO_BUILD=1 runs the binaries already there.
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT=${1:-$(mktemp -d /tmp/orient-dashboard.XXXXXX)}
ROUNDS=${2:-3}
PROFILE=${PROFILE:-release}
mkdir -p "$OUT"
[ "${NO_BUILD:-}" = 1 ] || cargo build --profile "$PROFILE" -q -p orientd -p orient-load
BIN=target/$([ "$PROFILE" = dev ] && echo debug || echo "$PROFILE")
CHROMIUM=$(command -v chromium)
echo "commit $(git rev-parse --short HEAD), profile $PROFILE, $(nproc) CPUs, load average: $(cut -d' ' -f1-3 /proc/loadavg), $("$CHROMIUM" --version 2>/dev/null), reports in $OUT" >&2
"$BIN"/orientd --listen 127.0.0.1:0 --durability none --no-shm --data-dir "$OUT/data" --log warn >"$OUT/out" 2>"$OUT/err" &
DAEMON=$!
BROWSERS=()
cleanup() {
  for p in "${BROWSERS[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  kill -TERM "$DAEMON" 2>/dev/null || true
  wait 2>/dev/null || true
}
trap cleanup EXIT
for _ in $(seq 100); do grep -q listening "$OUT/out" 2>/dev/null && break; sleep 0.05; done
URL=$(sed -n 's/^listening on //p' "$OUT/out")
load() { # NAME
  "$BIN"/orient-load --url "$URL" --streams 100 --batch 100 --pace max --duration-s 10 \
    --connections 8 --freshness-streams 4 --keep-streams --progress never --json "$OUT/$1.json" \
    >"$OUT/$1.txt" 2>&1
}
open_dashboards() {
  for i in 0 1 2; do
    "$CHROMIUM" --headless=new --no-sandbox --disable-dev-shm-usage --use-angle=swiftshader \
      --enable-unsafe-swiftshader --no-first-run --disable-background-networking \
      --user-data-dir="$OUT/profile-$i" --window-size=1280,800 --remote-debugging-port=0 \
      "$URL/#stream=load-$i" >"$OUT/chromium-$i.log" 2>&1 &
    BROWSERS+=($!)
  done
  # Let the pages load and connect (the WebSocket gauge counts them).
  for _ in $(seq 600); do
    n=$(curl -s "$URL/v1/dashboard/health" | python3 -c 'import json,sys; print(json.load(sys.stdin)["ws_clients"])')
    [ "$n" -ge 3 ] && return 0
    sleep 0.1
  done
  echo "the dashboards did not connect" >&2
  exit 1
}
close_dashboards() {
  for p in "${BROWSERS[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${BROWSERS[@]}"; do wait "$p" 2>/dev/null || true; done
  BROWSERS=()
}
row() { # NAME DASHBOARDS
  python3 - "$OUT/$1.json" "$1" "$2" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
ok = "" if r["correctness"]["passed"] else " (FAILED)"
ms = lambda us: f"{us/1000:.2f} ms" if us >= 1000 else f"{us:.0f} µs"
print(f"| {sys.argv[2]}{ok} | {sys.argv[3]} | {r['samples']['accepted_per_s']/1e6:.2f} M | {ms(r['latency_us']['p99'])} "
      f"| {r['cpu']['harness_cores']:.2f} | {100*r['cpu']['machine_busy_fraction']:.0f} % |")
PY
}
load warmup # creates the streams the dashboards watch
echo "| round | dashboards | accepted samples/s | p99 request | harness cores | machine busy |"
echo "|---|---|---|---|---|---|"
for r in $(seq "$ROUNDS"); do
  load "r$r-without"; row "r$r-without" 0
  open_dashboards
  load "r$r-with"; row "r$r-with" 3
  close_dashboards
done
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
