#!/usr/bin/env bash
# HTTP benchmarks of BENCHMARKS.md: orientd against the trivial axum baseline
# (examples/baseline_server.rs) in the same run, with wrk on the same machine.
# Usage: crates/orientd/bench/run.sh [duration_s=10]
set -euo pipefail
cd "$(dirname "$0")/../../.."
DUR=${1:-10}
command -v wrk >/dev/null || { echo "wrk not found: apt-get install wrk" >&2; exit 1; }
cargo build --release -q -p orientd --bin orientd --example baseline_server --example bench_bodies
T=$(mktemp -d)
BIN=${CARGO_TARGET_DIR:-target}/release
PIDS=()
start() { # name, command... — starts it in this shell (so it can be stopped) and sets ADDR
  local name=$1; shift
  "$@" >"$T/$name.out" 2>"$T/$name.err" &
  PIDS+=($!)
  for _ in $(seq 100); do grep -q listening "$T/$name.out" 2>/dev/null && break; sleep 0.05; done
  ADDR=$(sed -n 's|listening on http://||p' "$T/$name.out")
}
stop_all() { [ ${#PIDS[@]} -eq 0 ] || { kill "${PIDS[@]}" 2>/dev/null || true; wait "${PIDS[@]}" 2>/dev/null || true; PIDS=(); }; }
trap 'stop_all; rm -rf "$T"' EXIT
"$BIN"/examples/bench_bodies "$T/bodies" 1000 50 >/dev/null

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
for mode in none snapshot sync; do
  start "orientd-$mode" "$BIN"/orientd --listen 127.0.0.1:0 --no-shm --durability "$mode" --data-dir "$T/data-$mode" --log warn
  for fmt in json pb; do python3 crates/orientd/bench/create_streams.py "$ADDR" "wrk$fmt" 4 1500; done
  python3 crates/orientd/bench/create_streams.py "$ADDR" single 16 1
  for fmt in json pb; do
    echo -n "orientd durability=$mode format=$fmt batch=1000: "
    PREFIX="wrk$fmt" BODIES="$T/bodies" FORMAT=$fmt K=50 N=1000 wrk -t4 -c4 -d"${DUR}s" -s crates/orientd/bench/ingest.lua "http://$ADDR" | grep RESULT
  done
  echo -n "orientd durability=$mode single-sample c=16: "
  wrk -t16 -c16 -d"${DUR}s" --latency -s crates/orientd/bench/single.lua "http://$ADDR" | grep RESULT
  stop_all
done
start baseline "$BIN"/examples/baseline_server 127.0.0.1:0
for fmt in json pb; do
  echo -n "baseline format=$fmt batch=1000: "
  BODIES="$T/bodies" FORMAT=$fmt K=50 N=1000 wrk -t4 -c4 -d"${DUR}s" -s crates/orientd/bench/ingest.lua "http://$ADDR" | grep RESULT
done
echo -n "baseline single-sample c=16: "
wrk -t16 -c16 -d"${DUR}s" --latency -s crates/orientd/bench/single.lua "http://$ADDR" | grep RESULT
