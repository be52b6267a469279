#!/usr/bin/env bash
# The headline table of BENCHMARKS.md §6: every transport × 1, 100, 10,000
# streams (and shm × 1,000), each against a fresh release daemon
# (--durability none), coning motion, --pace max, 10 s, batch 100, 8
# connections, 4 freshness streams. Prints one markdown row per run and keeps
# the JSON reports in OUT (default: a new temp dir).
#   crates/orient-load/bench/headline.sh [OUT]
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT=${1:-$(mktemp -d /tmp/orient-headline.XXXXXX)}
mkdir -p "$OUT"
cargo build --workspace --release --bins -q
BIN=${CARGO_TARGET_DIR:-target}/release
echo "commit $(git rev-parse --short HEAD), $(nproc) CPUs, load average: $(cut -d' ' -f1-3 /proc/loadavg), reports in $OUT" >&2
echo "| transport | streams | accepted samples/s | p99 freshness | p99 request | max attitude error | harness cores | machine busy |"
echo "|---|---|---|---|---|---|---|---|"
run() { # NAME STREAMS TRANSPORT [ENCODING]
  local name=$1 n=$2 transport=$3 enc=${4:-json} d="$OUT/$1-$2" shm
  mkdir -p "$d"
  if [ "$transport" = shm ]; then shm=(--shm-prefix "olh-$$-$n"); else shm=(--no-shm); fi
  "$BIN"/orientd --listen 127.0.0.1:0 --durability none --data-dir "$d/data" --log warn "${shm[@]}" >"$d/out" 2>"$d/err" &
  local pid=$!
  for _ in $(seq 100); do grep -q listening "$d/out" 2>/dev/null && break; sleep 0.05; done
  local url; url=$(sed -n 's/^listening on //p' "$d/out")
  local args=(--url "$url" --transport "$transport" --streams "$n" --batch 100 --pace max --duration-s 10
    --connections 8 --freshness-streams 4 --progress never --json "$d/report.json")
  if [ "$transport" = shm ]; then args+=("${shm[@]}"); else args+=(--encoding "$enc"); fi
  local rc=0
  "$BIN"/orient-load "${args[@]}" >"$d/summary.txt" 2>&1 || rc=$?
  kill -TERM "$pid"; wait "$pid" || true
  python3 - "$d/report.json" "$name" "$n" "$rc" <<'PY'
import json, sys
r = json.load(open(sys.argv[1])); name, n, rc = sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
ok = "" if r["correctness"]["passed"] and rc == 0 else f" (FAILED, exit {rc})"
ms = lambda us: f"{us/1000:.2f} ms" if us >= 1000 else f"{us:.0f} µs"
print(f"| {name}{ok} | {n:,} | {r['samples']['accepted_per_s']/1e6:.2f} M | {ms(r['freshness_us']['p99'])} "
      f"| {ms(r['latency_us']['p99'])} | {r['correctness']['max_truth_error_rad']:.1e} rad "
      f"| {r['cpu']['harness_cores']:.2f} | {100*r['cpu']['machine_busy_fraction']:.0f} % |")
PY
}
for n in 1 100 10000; do
  run "HTTP JSON" "$n" http json
  run "HTTP protobuf" "$n" http protobuf
  run "shm" "$n" shm
  if [ "$n" = 100 ]; then run "shm" 1000 shm; fi
done
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
