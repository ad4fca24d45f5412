// Times CompactNSearch (Hoetzlein-style compact hashing, Band et al.; the C++ search of
// SPlisHSPlasH) on the jittered lattices of `cargo bench -p sphlab-peers`: the same points
// (SplitMix64 jitter, seed 0x5EED2024, bitwise as benches/peers/src/lib.rs makes them), the
// same radii. CompactNSearch is not a Rust crate, so it cannot sit in the Criterion run; this
// driver reports the same statistic (median of 10 samples, in ms) for `run.sh` to print.
//
// Timed: `find_neighbors()` with `points_changed = true` (the hash table update and the query
// of every point into its per-point lists), on input already put in CompactNSearch's z-order
// (`z_sort` + `sort_field`, untimed): its own best case, as SPlisHSPlasH z-sorts every few
// steps. sphlab's timed `rcut` search includes its sort and reorder every time.
#include <CompactNSearch>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include <omp.h>

using CompactNSearch::NeighborhoodSearch;
using CompactNSearch::Real;

static_assert(sizeof(Real) == 4, "build without USE_DOUBLE: the peers run in f32");

struct SplitMix64 {
    uint64_t s;
    uint64_t next() {
        s += 0x9E3779B97F4A7C15ull;
        uint64_t z = s;
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }
    // Uniform in [0, 1) with 24 random bits, as `SplitMix64::unit_f32`.
    float unit() { return float(next() >> 40) * (1.0f / float(1ull << 24)); }
};

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s N_SIDE R_OVER_D [SAMPLES]\n", argv[0]);
        return 2;
    }
    const int n_side = std::atoi(argv[1]);
    const float r = float(std::atof(argv[2]));
    const int samples = argc > 3 ? std::atoi(argv[3]) : 10;
    const float jitter = 0.1f, spacing = 1.0f;

    SplitMix64 rng{0x5EED2024ull};
    std::vector<std::array<Real, 3>> x;
    x.reserve(size_t(n_side) * n_side * n_side);
    for (int k = 0; k < n_side; ++k)
        for (int j = 0; j < n_side; ++j)
            for (int i = 0; i < n_side; ++i) {
                std::array<Real, 3> c{float(i), float(j), float(k)};
                for (auto& v : c) {
                    const float u = rng.unit();
                    v = (v + jitter * (2.0f * u - 1.0f)) * spacing;
                }
                x.push_back(c);
            }

    NeighborhoodSearch nsearch(r, true);
    nsearch.add_point_set(x.front().data(), x.size(), true, true);
    nsearch.find_neighbors();
    nsearch.z_sort();
    nsearch.point_set(0).sort_field(x.data());
    nsearch.find_neighbors();  // untimed priming run on the sorted input

    uint64_t pairs = 0;
    const auto& ps = nsearch.point_set(0);
    for (unsigned i = 0; i < ps.n_points(); ++i) pairs += ps.n_neighbors(0, i);

    std::vector<double> ms;
    for (int s = 0; s < samples; ++s) {
        const auto t0 = std::chrono::steady_clock::now();
        nsearch.find_neighbors();
        const auto t1 = std::chrono::steady_clock::now();
        ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    }
    std::sort(ms.begin(), ms.end());
    const double median = samples % 2 ? ms[samples / 2] : 0.5 * (ms[samples / 2 - 1] + ms[samples / 2]);
    std::printf("compactnsearch points=%zu r=%.1fd threads=%d pairs=%llu median_ms=%.2f min_ms=%.2f max_ms=%.2f\n",
                x.size(), r, omp_get_max_threads(), (unsigned long long)pairs, median, ms.front(),
                ms.back());
    return 0;
}
