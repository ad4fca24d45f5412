#!/usr/bin/env bash
# The panel's memory over a long session: open `sphlab panel` on the default scene under a
# virtual display (Xvfb, Mesa's software Vulkan), sample its resident set every INTERVAL
# seconds for DURATION seconds, then stop it with SIGTERM (which finalises any recording).
#
#   benches/soak-panel.sh [DURATION_S] [INTERVAL_S] [-- extra panel flags, e.g. --memory-limit 1GB]
#
# Needs a viewer build (`cargo build`; the script uses target/debug/sphlab or $SPHLAB) and
# `apt-get install xvfb mesa-vulkan-drivers`. Writes out/soak/rss.csv (t_s, rss_mb), or
# $SOAK_OUT/rss.csv; SOAK_SCREEN sets the virtual screen (default 1920x1080), SOAK_DISPLAY its
# number (default 97).
set -euo pipefail
DURATION=${1:-1200}
INTERVAL=${2:-10}
shift $(( $# >= 2 ? 2 : $# ))
[ "${1:-}" = "--" ] && shift
BIN=${SPHLAB:-target/debug/sphlab}
OUT=${SOAK_OUT:-out/soak}
mkdir -p "$OUT"
command -v Xvfb >/dev/null || { echo "soak: Xvfb is not installed (apt-get install xvfb mesa-vulkan-drivers)" >&2; exit 2; }
[ -x "$BIN" ] || { echo "soak: $BIN not found; run cargo build first" >&2; exit 2; }
Xvfb ":${SOAK_DISPLAY:-97}" -screen 0 "${SOAK_SCREEN:-1920x1080}x24" >/dev/null 2>&1 &
XPID=$!
trap 'kill $XPID 2>/dev/null || true' EXIT
sleep 2
SPHLAB_MEMORY_LOG=1 DISPLAY=":${SOAK_DISPLAY:-97}" WGPU_BACKEND=${WGPU_BACKEND:-vulkan} "$BIN" panel "$@" > "$OUT/panel.log" 2>&1 &
PID=$!
echo "t_s,rss_mb" > "$OUT/rss.csv"
start=$(date +%s)
while kill -0 $PID 2>/dev/null; do
  now=$(( $(date +%s) - start ))
  rss=$(awk '/VmRSS/ {print $2}' /proc/$PID/status 2>/dev/null || echo 0)
  echo "$now,$(( rss / 1024 ))" >> "$OUT/rss.csv"
  [ "$now" -ge "$DURATION" ] && break
  sleep "$INTERVAL"
done
kill -TERM $PID 2>/dev/null || true
wait $PID 2>/dev/null || true
echo "soak: $(tail -n +2 "$OUT/rss.csv" | wc -l) samples in $OUT/rss.csv; last: $(tail -1 "$OUT/rss.csv"); peak: $(tail -n +2 "$OUT/rss.csv" | cut -d, -f2 | sort -n | tail -1) MB"
tail -2 "$OUT/panel.log"
