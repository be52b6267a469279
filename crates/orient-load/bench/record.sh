#!/usr/bin/env bash
# BENCHMARKS.md "Recording": HTTP ingest with --record against the same run
# without it. Alternates plain / record ROUNDS times (default 3), each against
# a fresh release daemon (--durability none --no-shm): 100 streams, batches of
# 1,000 samples, protobuf, --pace max, 10 s, 8 connections. Prints one
# markdown row per run (accepted samples/s, the ratio to the plain run before
# it, bytes written per accepted sample, dropped batches) and keeps the
# reports in OUT (default: a new temp dir).
#   crates/orient-load/bench/record.sh [OUT] [ROUNDS]
# PROFILE=dev uses the dev build (target/debug) instead of release.
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT=${1:-$(mktemp -d /tmp/orient-record.XXXXXX)}
ROUNDS=${2:-3}
PROFILE=${PROFILE:-release}
mkdir -p "$OUT"
T=${CARGO_TARGET_DIR:-target}
if [ "$PROFILE" = release ]; then BIN=$T/release; else BIN=$T/debug; fi
cargo build --workspace --profile "$PROFILE" --bins -q
echo "commit $(git rev-parse --short HEAD), profile $PROFILE, $(nproc) CPUs, load average: $(cut -d' ' -f1-3 /proc/loadavg), reports in $OUT" >&2
echo "| run | accepted samples/s | vs. plain | bytes written / sample | dropped batches |"
echo "|---|---|---|---|---|"
plain=0
run() { # NAME ROUND [--record]
  local name=$1 round=$2 d="$OUT/$1-$2"
  shift 2
  mkdir -p "$d"
  local rec=()
  if [ "$name" = record ]; then rec=(--record "$d/rec"); fi
  $BIN/orientd --listen 127.0.0.1:0 --durability none --no-shm --data-dir "$d/data" --log warn "${rec[@]}" >"$d/out" 2>"$d/err" &
  local pid=$!
  for _ in $(seq 100); do grep -q listening "$d/out" 2>/dev/null && break; sleep 0.05; done
  local url; url=$(sed -n 's/^listening on //p' "$d/out")
  local rc=0
  $BIN/orient-load --url "$url" --streams 100 --batch 1000 --encoding protobuf --pace max \
    --duration-s 10 --connections 8 --freshness-streams 0 --keep-streams --progress never \
    --json "$d/report.json" >"$d/summary.txt" 2>&1 || rc=$?
  curl -s "$url/metrics" >"$d/metrics.txt" || true
  kill -TERM "$pid"; wait "$pid" || true
  local bytes=0
  if [ -d "$d/rec" ]; then bytes=$(du -sb "$d/rec" | cut -f1); fi
  python3 - "$d/report.json" "$name" "$rc" "$bytes" "$plain" "$d/metrics.txt" <<'PY' >"$d/row"
import json, re, sys
r = json.load(open(sys.argv[1])); name, rc, nbytes, plain = sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5])
ok = "" if r["correctness"]["passed"] and rc == 0 else f" (FAILED, exit {rc})"
rate = r["samples"]["accepted_per_s"]; acc = r["samples"]["accepted"]
m = re.search(r"^orientd_record_dropped_total (\d+)", open(sys.argv[6]).read(), re.M)
dropped = m.group(1) if m else "–"
ratio = f"{100*rate/plain:.0f} %" if name == "record" and plain > 0 else "–"
per = f"{nbytes/acc:.1f} B" if name == "record" and acc else "–"
print(f"| {name}{ok} | {rate/1e6:.2f} M | {ratio} | {per} | {dropped} |")
print(rate)
PY
  head -1 "$d/row"
  if [ "$name" = plain ]; then plain=$(tail -1 "$d/row"); fi
}
for round in $(seq "$ROUNDS"); do
  run plain "$round"
  run record "$round"
done
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
