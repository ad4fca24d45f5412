#!/usr/bin/env bash
# Two sphlab builds timed against each other on a machine whose speed drifts: both run
# `bench scaling` at once, one thread each, pinned to cores 0 and 1, the cores swapped every
# round, so that a drift of the host slows both alike. Prints, per variant and phase, the
# paired median of B/A over the rounds and its range (run A against itself to see the noise).
#
#   benches/ab-pinned.sh ROUNDS BIN_A BIN_B [bench scaling flags, e.g. --fluid 100000 --variants B]
#
# Needs `taskset` (util-linux) and python3. The scenario is the dam break; flags after the two
# binaries go to `bench scaling` (`--thread-counts 1 --rounds 1 --min-time 2` are set here).
# Each binary writes into out/ab-pinned/{a,b}; a developed flow (`--from T`) reads its state
# there, so build it once per binary first (or copy a state whose key matches). Raw lines go
# to out/ab-pinned/rounds.txt.
set -euo pipefail
ROUNDS=${1:?rounds}
A=${2:?binary A}
B=${3:?binary B}
shift 3
OUT=out/ab-pinned
mkdir -p "$OUT/a" "$OUT/b"
command -v taskset >/dev/null || { echo "ab-pinned: taskset is not installed" >&2; exit 2; }
: > "$OUT/rounds.txt"
for r in $(seq "$ROUNDS"); do
  if [ $((r % 2)) = 1 ]; then ca=0; cb=1; else ca=1; cb=0; fi
  taskset -c $ca "$A" bench scaling scenarios/dam_break.toml --thread-counts 1 --rounds 1 \
    --min-time 2 "$@" --out "$OUT/a" 2>&1 | grep "pair loops:" | sed "s/^/a $r /" > "$OUT/a.part" &
  taskset -c $cb "$B" bench scaling scenarios/dam_break.toml --thread-counts 1 --rounds 1 \
    --min-time 2 "$@" --out "$OUT/b" 2>&1 | grep "pair loops:" | sed "s/^/b $r /" > "$OUT/b.part" &
  wait
  cat "$OUT/a.part" "$OUT/b.part" >> "$OUT/rounds.txt"
done
python3 - "$OUT/rounds.txt" <<'PY'
import collections, re, statistics, sys
runs = collections.defaultdict(dict)
for line in open(sys.argv[1]):
    side, rnd = line.split()[:2]
    variant = re.search(r", ([A-Z]), ", line).group(1)
    t = dict(re.findall(r"(moving|collecting|neighbors|force-density|stats) ([\d.]+)", line))
    t["step"] = re.search(r"pair loops: ([\d.]+) ms", line).group(1)
    runs[(variant, rnd)][side] = {k: float(v) for k, v in t.items()}
for variant in sorted({v for v, _ in runs}):
    pairs = [p for (v, _), p in runs.items() if v == variant and len(p) == 2]
    for phase in ["step", "neighbors", "force-density"]:
        q = [p["b"][phase] / p["a"][phase] for p in pairs]
        print(f"{variant} {phase:13s} B/A paired median {statistics.median(q):.3f} "
              f"(range {min(q):.3f}-{max(q):.3f}, {len(q)} rounds)")
PY
