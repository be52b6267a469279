#!/usr/bin/env bash
# Soak run of BENCHMARKS.md: orientd (release, snapshot durability) under a
# steady load from orient-load for DURATION seconds, with the daemon's
# resident memory and open files sampled every 15 s. Fails if the harness fails.
# Usage: [TRANSPORT=http|shm] crates/orient-load/bench/soak.sh [duration_s=600] [streams=100] [rate_hz=100] [batch=10]
set -euo pipefail
cd "$(dirname "$0")/../../.."
DUR=${1:-600}; STREAMS=${2:-100}; RATE=${3:-100}; BATCH=${4:-10}; TRANSPORT=${TRANSPORT:-http}
case "$TRANSPORT" in
  http) DAEMON_SHM=(--no-shm); LOAD_SHM=(--transport http) ;;
  shm) DAEMON_SHM=(--shm-prefix "soak-$$"); LOAD_SHM=(--transport shm --shm-prefix "soak-$$") ;;
  *) echo "TRANSPORT must be http or shm" >&2; exit 2 ;;
esac
BIN=${CARGO_TARGET_DIR:-target}/release
cargo build --workspace --release --bins -q
T=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
"$BIN"/orientd --listen 127.0.0.1:0 "${DAEMON_SHM[@]}" --durability snapshot --data-dir "$T/data" --log warn >"$T/out" 2>"$T/err" &
PID=$!
for _ in $(seq 100); do grep -q listening "$T/out" 2>/dev/null && break; sleep 0.05; done
URL=$(sed -n 's|listening on ||p' "$T/out")
echo "t_s,rss_kib,open_files" >"$T/rss.csv"
( start=$(date +%s); while kill -0 $PID 2>/dev/null; do
    echo "$(( $(date +%s) - start )),$(awk '/VmRSS/ {print $2}' /proc/$PID/status),$(ls /proc/$PID/fd | wc -l)" >>"$T/rss.csv"; sleep 15; done ) &
"$BIN"/orient-load --url "$URL" "${LOAD_SHM[@]}" --streams "$STREAMS" --rate-hz "$RATE" --batch "$BATCH" \
  --motion coning --duration-s "$DUR" --json "$T/soak.json" --progress never | tee "$T/summary.txt"
echo "daemon RSS (KiB) over time: $T/rss.csv"
awk -F, 'NR==2 {first=$2; ff=$3} NR>1 {last=$2; lf=$3; if ($2>max) max=$2; if ($3>mf) mf=$3} END {printf "RSS first=%d KiB last=%d KiB max=%d KiB; open files first=%d last=%d max=%d\n", first, last, max, ff, lf, mf}' "$T/rss.csv"
echo "report: $T/soak.json"
