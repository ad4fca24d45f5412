#!/usr/bin/env bash
# Build CompactNSearch (C++, not a Rust crate) with this folder's driver and time it on the
# peer benchmarks' lattices: 125k and 1M points, r = 2.0·d and 2.4·d, 1 and 2 threads.
#
#   bash benches/peers/compactnsearch/run.sh [COMPACTNSEARCH_SOURCE_DIR]
#
# Without a source folder it clones github.com/InteractiveComputerGraphics/CompactNSearch at
# the commit below (needs git, g++ with OpenMP and network access). Run it right after
# `cargo bench -p sphlab-peers` on an otherwise idle machine: only figures of one sitting compare.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
commit=99fa1fe
work="${TMPDIR:-/tmp}/sphlab-compactnsearch"
src="${1:-}"
if [ -z "$src" ]; then
    src="$work/src"
    if [ ! -d "$src" ]; then
        git clone -q https://github.com/InteractiveComputerGraphics/CompactNSearch "$src"
    fi
    git -C "$src" checkout -q "$commit"
fi
mkdir -p "$work"
# -O3 as its CMake Release build; -march=native so that it may vectorise for this CPU as
# sphlab's filter does; no FMA contraction, so the jittered points are bitwise sphlab's.
g++ -std=c++17 -O3 -DNDEBUG -march=native -ffp-contract=off -fopenmp \
    -I "$src/include" "$src/src/CompactNSearch.cpp" "$here/main.cpp" -o "$work/cns_bench"
for size in 50 100; do
    for r in 2.0 2.4; do
        for threads in 1 2; do
            OMP_NUM_THREADS=$threads "$work/cns_bench" "$size" "$r" 10
        done
    done
done
