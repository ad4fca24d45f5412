//! The cubic cell structure of the paper ("collecting").
//!
//! Cells of edge `L` tile the computational box. Points are binned by a counting sort (no
//! hash map): for every cell we keep where its points start in a cell-ordered array, so a
//! cell's points are contiguous in memory and three cells adjacent along x form one
//! contiguous run. Two groups of points share the grid: *dynamic* points (fluid), re-sorted
//! every step, and *static* points (walls), sorted once whenever the grid changes.
use serde::{Deserialize, Serialize};

use crate::par;
use glam::Vec3A;
use rayon::prelude::*;
use std::ops::Range;

/// Rings up to which the trimmed visitors test cells one by one (beyond, they visit the
/// whole block).
pub(crate) const GAP_RINGS: usize = 4;

/// Sentinel cell id for a point outside the grid.
pub(crate) const OUTSIDE: u32 = u32::MAX;

/// Below this many points collecting's counting sort runs on one thread whatever the pool:
/// its loops are then too short for a fork-join to pay. Criterion medians of the sort alone
/// (`cargo bench -p sphlab-peers --profile perf --bench collecting`, two sessions): 62–65 µs
/// on 1 thread against 86–106 µs on 2 at 10 648 points, 0.63 ms against 0.61–0.65 ms at
/// 97 336.
pub(crate) const PARALLEL_SORT_MIN: usize = 100_000;

/// A uniform cell grid over an axis-aligned box.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CellGrid {
    lo: Vec3A,
    cell: f32,
    inv_cell: f32,
    dims: [usize; 3],
    /// `dyn_start[c]..dyn_start[c + 1]`: the dynamic points of cell `c` (cell-ordered index).
    dyn_start: Vec<u32>,
    /// Same for the static group; indices relative to the start of the static group.
    static_start: Vec<u32>,
    /// Scratch for the counting sort (cell id of each point), reused every step.
    cell_ids: Vec<u32>,
    /// Scratch: each point's provisional rank in its cell.
    rank: Vec<u32>,
    /// Scratch: per-cell counters of the counting sort.
    #[serde(skip)]
    counters: par::Counters,
    /// Scratch: sums of blocks of cells for the scan.
    block_sums: Vec<u32>,
    /// Scratch: the cell of each slot of the sorted order.
    key: Vec<u32>,
    /// Counts the binnings of the static group (and the reshapes that void them), so that
    /// copies of the static points know when they are stale.
    static_epoch: u64,
}

impl CellGrid {
    /// A grid of cells of edge `cell` covering `[lo, hi]`.
    pub fn new(lo: Vec3A, hi: Vec3A, cell: f32) -> Self {
        let mut grid = CellGrid {
            lo,
            cell,
            inv_cell: 1.0 / cell,
            dims: [1; 3],
            dyn_start: Vec::new(),
            static_start: Vec::new(),
            cell_ids: Vec::new(),
            rank: Vec::new(),
            counters: par::Counters::default(),
            block_sums: Vec::new(),
            key: Vec::new(),
            static_epoch: 0,
        };
        grid.reshape(lo, hi, cell);
        grid
    }

    /// Change the box or the cell edge. Buffers are kept; the static group must be re-binned.
    pub fn reshape(&mut self, lo: Vec3A, hi: Vec3A, cell: f32) {
        let ext = (hi - lo).max(Vec3A::splat(cell));
        self.lo = lo;
        self.cell = cell;
        self.inv_cell = 1.0 / cell;
        let d = |e: f32| ((e / cell).ceil() as usize).max(1);
        self.dims = [d(ext.x), d(ext.y), d(ext.z)];
        let n = self.num_cells() + 1;
        self.dyn_start.clear();
        self.dyn_start.resize(n + 1, 0);
        self.static_start.clear();
        self.static_start.resize(n + 1, 0);
        self.static_epoch += 1;
    }

    /// Bytes held by the grid's arrays, for memory reports.
    pub fn bytes(&self) -> usize {
        4 * (self.dyn_start.capacity()
            + self.static_start.capacity()
            + self.cell_ids.capacity()
            + self.rank.capacity()
            + self.counters.len()
            + self.block_sums.capacity()
            + self.key.capacity())
    }

    /// Changes whenever the static group is binned again (or the grid reshaped), i.e. whenever
    /// the cell order of the static points may have changed.
    pub fn static_epoch(&self) -> u64 {
        self.static_epoch
    }

    /// Cell edge `L`.
    pub fn cell_edge(&self) -> f32 {
        self.cell
    }

    /// Number of cells along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Total number of cells.
    pub fn num_cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Integer cell coordinates of `p`, or `None` outside the grid.
    #[inline]
    pub fn coords(&self, p: Vec3A) -> Option<[usize; 3]> {
        let f = (p - self.lo) * self.inv_cell;
        if !(f.x >= 0.0 && f.y >= 0.0 && f.z >= 0.0) {
            return None; // also rejects NaN
        }
        let c = [f.x as usize, f.y as usize, f.z as usize];
        (c[0] < self.dims[0] && c[1] < self.dims[1] && c[2] < self.dims[2]).then_some(c)
    }

    /// Cell coordinates of `p`, clamped into the grid (for query points just outside).
    #[inline]
    pub fn coords_clamped(&self, p: Vec3A) -> [usize; 3] {
        let f = ((p - self.lo) * self.inv_cell).max(Vec3A::ZERO);
        [
            (f.x as usize).min(self.dims[0] - 1),
            (f.y as usize).min(self.dims[1] - 1),
            (f.z as usize).min(self.dims[2] - 1),
        ]
    }

    /// Linear id of a cell.
    #[inline]
    pub fn id(&self, c: [usize; 3]) -> usize {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// Lower corner of a cell.
    #[inline]
    pub fn cell_lo(&self, c: [usize; 3]) -> Vec3A {
        self.lo + Vec3A::new(c[0] as f32, c[1] as f32, c[2] as f32) * self.cell
    }

    /// Linear id of the cell holding `p`, or [`OUTSIDE`]; [`CellGrid::coords`] without
    /// the saturating float-to-integer conversions, because the sorts call it for every
    /// point of every step.
    #[inline(always)]
    fn cell_id_of(&self, p: Vec3A) -> u32 {
        let f = (p - self.lo) * self.inv_cell;
        // Rejects NaN too.
        if !f.cmpge(Vec3A::ZERO).all() {
            return OUTSIDE;
        }
        let [nx, ny, nz] = self.dims;
        // Clamped to the grid's (small) extent, so the conversion below is in range.
        let f = f.min(Vec3A::new(nx as f32, ny as f32, nz as f32));
        // SAFETY: each lane is finite, at least 0 and at most the dimension (< 2^32).
        let [x, y, z] = unsafe {
            [
                f.x.to_int_unchecked::<u32>() as usize,
                f.y.to_int_unchecked::<u32>() as usize,
                f.z.to_int_unchecked::<u32>() as usize,
            ]
        };
        if x < nx && y < ny && z < nz {
            (x + nx * (y + ny * z)) as u32
        } else {
            OUTSIDE
        }
    }

    /// Bin the dynamic group by counting sort. Writes into `perm` the cell-ordered
    /// permutation (`perm[k]` = old index of the point that goes to slot `k`), with the points
    /// outside the grid last, and returns how many are inside. The caller reorders its arrays.
    pub fn sort_dynamic(&mut self, pos: &[Vec3A], perm: &mut Vec<u32>) -> usize {
        self.counting_sort(pos, Group::Dynamic, perm, false)
    }

    /// Like [`CellGrid::sort_dynamic`], but points outside the grid (with finite
    /// coordinates) are kept, binned into the nearest boundary cell. This is the work the
    /// solver does when retiring is switched off (`Skips::retire == false`), to measure what
    /// retiring saves; non-finite points still go last.
    pub fn sort_dynamic_keep_outside(&mut self, pos: &[Vec3A], perm: &mut Vec<u32>) -> usize {
        self.counting_sort(pos, Group::Dynamic, perm, true)
    }

    /// Bin the static group (walls); same contract as [`CellGrid::sort_dynamic`].
    pub fn sort_static(&mut self, pos: &[Vec3A], perm: &mut Vec<u32>) -> usize {
        self.counting_sort(pos, Group::Static, perm, false)
    }

    fn counting_sort(
        &mut self,
        pos: &[Vec3A],
        group: Group,
        perm: &mut Vec<u32>,
        keep_outside: bool,
    ) -> usize {
        // One bucket per cell plus one for "outside", the last.
        let outside = self.num_cells() as u32;
        let mut ids = std::mem::take(&mut self.cell_ids);
        let mut rank = std::mem::take(&mut self.rank);
        ids.resize(pos.len(), 0);
        rank.resize(pos.len(), 0);
        self.counters.fit(outside as usize + 1);
        let bucket_of = |this: &Self, p: Vec3A| {
            let c = this.cell_id_of(p);
            if c != OUTSIDE {
                c
            } else if keep_outside && p.is_finite() {
                this.id(this.coords_clamped(p)) as u32
            } else {
                outside
            }
        };
        // One thread counts without atomics (about 1.4 times faster alone), and its ranks
        // are in point order, so the scatter needs no fix-up; the output is the same. Few
        // points are sorted that way on any thread count.
        let serial = rayon::current_num_threads() == 1 || pos.len() < PARALLEL_SORT_MIN;
        if serial {
            for ((id, r), &p) in ids.iter_mut().zip(rank.iter_mut()).zip(pos) {
                *id = bucket_of(self, p);
                *r = self.counters.bump_mut(*id as usize);
            }
        } else {
            let (this, counters) = (&*self, &self.counters);
            ids.par_chunks_mut(par::POINT_BLOCK)
                .zip(rank.par_chunks_mut(par::POINT_BLOCK))
                .zip(pos.par_chunks(par::POINT_BLOCK))
                .for_each(|((ids, rank), pos)| {
                    for ((id, r), &p) in ids.iter_mut().zip(rank.iter_mut()).zip(pos) {
                        *id = bucket_of(this, p);
                        *r = counters.bump(*id as usize);
                    }
                });
        }
        let start = match group {
            Group::Dynamic => &mut self.dyn_start,
            Group::Static => {
                self.static_epoch += 1;
                &mut self.static_start
            }
        };
        self.counters.take_scan(start, &mut self.block_sums, serial);
        perm.resize(pos.len(), 0);
        par::scatter_stable(&ids, &rank, start, perm, &mut self.key, serial);
        let inside = start[outside as usize] as usize;
        self.cell_ids = ids;
        self.rank = rank;
        inside
    }

    /// Dynamic points of the cells `first..=last` (consecutive ids), as a cell-ordered range.
    #[inline]
    pub fn dyn_range(&self, first: usize, last: usize) -> Range<usize> {
        self.dyn_start[first] as usize..self.dyn_start[last + 1] as usize
    }

    /// Static points of the cells `first..=last`, relative to the static group's start.
    #[inline]
    pub fn static_range(&self, first: usize, last: usize) -> Range<usize> {
        self.static_start[first] as usize..self.static_start[last + 1] as usize
    }

    /// Number of dynamic points in cell `c`.
    #[inline]
    pub fn dyn_count(&self, c: usize) -> u32 {
        self.dyn_start[c + 1] - self.dyn_start[c]
    }

    /// Number of static points in cell `c`.
    #[inline]
    pub fn static_count(&self, c: usize) -> u32 {
        self.static_start[c + 1] - self.static_start[c]
    }

    /// Visit the x-runs of cells within Chebyshev distance `k` of cell `c`: for each (y, z)
    /// row of the block, the first and last cell id of the run (consecutive in memory).
    #[inline]
    pub fn for_each_run(&self, c: [usize; 3], k: usize, mut f: impl FnMut(usize, usize)) {
        let [nx, ny, nz] = self.dims;
        let x0 = c[0].saturating_sub(k);
        let x1 = (c[0] + k).min(nx - 1);
        for z in c[2].saturating_sub(k)..=(c[2] + k).min(nz - 1) {
            for y in c[1].saturating_sub(k)..=(c[1] + k).min(ny - 1) {
                let row = nx * (y + ny * z);
                f(row + x0, row + x1);
            }
        }
    }

    /// Like [`CellGrid::for_each_run`], but only the cells that can hold a point closer than
    /// `r` to `p` (in cell `c`): each (y, z) row's run is trimmed to the cells whose box is
    /// nearer than `r`, and a row with none is skipped. With cells of edge `r` this drops about
    /// 30% of the 27 cells' candidates. The bound is widened by a relative 1e-5, as in
    /// [`CellGrid::for_each_run_reaching`]; beyond [`GAP_RINGS`] rings it visits the whole
    /// block.
    #[inline(always)]
    pub fn for_each_run_within(
        &self,
        p: Vec3A,
        c: [usize; 3],
        k: usize,
        r: f32,
        mut f: impl FnMut(usize, usize),
    ) {
        if k > GAP_RINGS {
            return self.for_each_run(c, k, f);
        }
        let r2 = r * r * (1.0 + 1e-5);
        let gx = self.window_gaps(p, c, k, 0);
        let gy = self.window_gaps(p, c, k, 1);
        let gz = self.window_gaps(p, c, k, 2);
        let [nx, ny, _] = self.dims;
        let w = 2 * k + 1;
        for (dz, &gz) in gz[..w].iter().enumerate() {
            if gz >= r2 {
                continue; // also the window's slots outside the grid (infinite gaps)
            }
            for (dy, &gy) in gy[..w].iter().enumerate() {
                // The row is out of reach or outside the grid (tested before the subtraction,
                // which gives NaN for an infinite radius and an infinite gap).
                if gz + gy >= r2 {
                    continue;
                }
                let rest = r2 - gz - gy;
                if gx[k] >= rest {
                    continue;
                }
                // Gaps rise away from p's cell on both sides, so the cells out of reach at
                // either end of the run are counted without a data-dependent loop.
                let left = gx[..k].iter().filter(|&&g| g >= rest).count();
                let right = gx[k + 1..w].iter().filter(|&&g| g >= rest).count();
                let row = nx * (c[1] + dy - k + ny * (c[2] + dz - k));
                // Slots outside the grid count as out of reach, so both ends are inside.
                f(row + c[0] + left - k, row + c[0] + k - right);
            }
        }
    }

    /// Like [`CellGrid::for_each_run_within`], with a radius per cell: cell `id` is visited
    /// when its box is nearer to `p` than `reach2(id).sqrt()` (e.g. the largest cut-off of
    /// the cell's points), and the visited cells of a row are passed on as maximal runs.
    ///
    /// The test is on squared gaps between `p` and the cell slabs, with no square root or
    /// float-to-index conversion, because it runs for every cell of every point; `reach2` is
    /// widened by a relative 1e-5, so no point at `|p − q|² < reach²` in float arithmetic is
    /// missed.
    #[inline(always)]
    pub fn for_each_run_reaching(
        &self,
        p: Vec3A,
        c: [usize; 3],
        k: usize,
        reach2: impl Fn(usize) -> f32,
        mut f: impl FnMut(usize, usize),
    ) {
        let widen = 1.0 + 1e-5;
        if k > GAP_RINGS {
            // Rare (an exact knn cut-off beyond four cells): test each cell's box directly.
            return self.for_each_run(c, k, |a, b| {
                for id in a..=b {
                    if self.dist2_to_cell(p, id) < reach2(id) * widen {
                        f(id, id);
                    }
                }
            });
        }
        let gx = self.window_gaps(p, c, k, 0);
        let gy = self.window_gaps(p, c, k, 1);
        let gz = self.window_gaps(p, c, k, 2);
        let [nx, ny, _] = self.dims;
        let w = 2 * k + 1;
        for (dz, &gz) in gz[..w].iter().enumerate() {
            for (dy, &gy) in gy[..w].iter().enumerate() {
                let base = gz + gy;
                if base == f32::INFINITY {
                    continue; // a slot outside the grid
                }
                let row = nx * (c[1] + dy - k + ny * (c[2] + dz - k));
                let mut open = None;
                for (t, &gx) in gx[..w].iter().enumerate() {
                    // Slots outside the grid have infinite gaps and never hold a cell id.
                    let near = gx < f32::INFINITY && {
                        let id = row + c[0] + t - k;
                        gx + base < reach2(id) * widen
                    };
                    match (near, open) {
                        (true, None) => open = Some(row + c[0] + t - k),
                        (false, Some(a)) => {
                            f(a, row + c[0] + t - k - 1);
                            open = None;
                        }
                        _ => {}
                    }
                }
                if let Some(a) = open {
                    f(a, row + (c[0] + k).min(nx - 1));
                }
            }
        }
    }

    /// Squared gaps from `p` to the slabs of the `2k + 1` cells centred on `c` along `axis`
    /// (0 inside a slab, infinite for the slots outside the grid).
    #[inline(always)]
    fn window_gaps(
        &self,
        p: Vec3A,
        c: [usize; 3],
        k: usize,
        axis: usize,
    ) -> [f32; 2 * GAP_RINGS + 1] {
        let mut g = [f32::INFINITY; 2 * GAP_RINGS + 1];
        let first = c[axis].saturating_sub(k);
        let last = (c[axis] + k).min(self.dims[axis] - 1);
        for i in first..=last {
            let lo = self.lo[axis] + i as f32 * self.cell;
            let d = (lo - p[axis]).max(p[axis] - (lo + self.cell)).max(0.0);
            g[i + k - c[axis]] = d * d;
        }
        g
    }

    /// Visit the x-runs of the cells at Chebyshev distance exactly `k` from `c` (a shell).
    pub fn for_each_shell_run(&self, c: [usize; 3], k: usize, mut f: impl FnMut(usize, usize)) {
        if k == 0 {
            let id = self.id(c);
            f(id, id);
            return;
        }
        let [nx, ny, nz] = self.dims;
        let (cx, cy, cz) = (c[0] as isize, c[1] as isize, c[2] as isize);
        let k = k as isize;
        let inside = |v: isize, n: usize| v >= 0 && v < n as isize;
        for z in cz - k..=cz + k {
            if !inside(z, nz) {
                continue;
            }
            for y in cy - k..=cy + k {
                if !inside(y, ny) {
                    continue;
                }
                let row = nx as isize * (y + ny as isize * z);
                let on_face = (z - cz).abs() == k || (y - cy).abs() == k;
                if on_face {
                    let x0 = (cx - k).max(0);
                    let x1 = (cx + k).min(nx as isize - 1);
                    f((row + x0) as usize, (row + x1) as usize);
                } else {
                    for x in [cx - k, cx + k] {
                        if inside(x, nx) {
                            f((row + x) as usize, (row + x) as usize);
                        }
                    }
                }
            }
        }
    }

    /// Smallest distance from `p` (inside cell `c`) to the outside of the block of cells
    /// within Chebyshev distance `k`: every point farther than this lies outside the block.
    /// Returns infinity when the block already covers the whole grid.
    #[inline]
    pub fn guaranteed_radius(&self, p: Vec3A, c: [usize; 3], k: usize) -> f32 {
        let lo = self.cell_lo(c);
        let mut g = f32::INFINITY;
        for a in 0..3 {
            if c[a] >= k {
                g = g.min(p[a] - lo[a] + k as f32 * self.cell);
            }
            if c[a] + k < self.dims[a] - 1 {
                g = g.min(lo[a] + (k + 1) as f32 * self.cell - p[a]);
            }
        }
        g
    }

    /// Whether the block within distance `k` of `c` spans the whole grid.
    pub fn block_covers_grid(&self, c: [usize; 3], k: usize) -> bool {
        (0..3).all(|a| c[a] <= k && c[a] + k >= self.dims[a] - 1)
    }

    /// Squared distance from `p` to the box of cell `id`.
    #[inline]
    pub fn dist2_to_cell(&self, p: Vec3A, id: usize) -> f32 {
        let nx = self.dims[0];
        let ny = self.dims[1];
        let c = [id % nx, (id / nx) % ny, id / (nx * ny)];
        let lo = self.cell_lo(c);
        let hi = lo + Vec3A::splat(self.cell);
        let d = (lo - p).max(p - hi).max(Vec3A::ZERO);
        d.length_squared()
    }
}

#[derive(Clone, Copy)]
enum Group {
    Dynamic,
    Static,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A xorshift generator of uniform numbers in [0, 1), the same sequence in every test.
    fn uniform() -> impl FnMut() -> f32 {
        let mut s = 0x2545_f491_4f6c_dd1d_u64;
        move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    #[test]
    fn counting_sort_groups_cells_and_puts_outside_last() {
        let mut g = CellGrid::new(Vec3A::ZERO, Vec3A::splat(1.0), 0.25);
        let pos = vec![
            Vec3A::new(0.9, 0.9, 0.9),
            Vec3A::new(0.1, 0.1, 0.1),
            Vec3A::new(2.0, 0.0, 0.0),
            Vec3A::new(0.15, 0.05, 0.2),
        ];
        let mut perm = Vec::new();
        let inside = g.sort_dynamic(&pos, &mut perm);
        assert_eq!(inside, 3);
        assert_eq!(perm, vec![1, 3, 0, 2]);
        assert_eq!(g.dyn_count(0), 2);
        assert_eq!(g.dyn_count(g.id([3, 3, 3])), 1);
    }

    /// The serial (one thread) and the parallel sort give the stable order by cell, with
    /// points outside (and NaN) last, also after the points moved.
    #[test]
    fn sort_is_the_stable_order_on_any_thread_count() {
        let mut next = uniform();
        // Enough points for the parallel sort.
        let mut pos: Vec<Vec3A> = (0..PARALLEL_SORT_MIN + 20000)
            .map(|_| Vec3A::new(next() * 1.1 - 0.05, next(), next() * 0.5))
            .collect();
        pos[17] = Vec3A::NAN;
        for round in 0..2 {
            let mut results = Vec::new();
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let mut g = CellGrid::new(Vec3A::ZERO, Vec3A::new(1.0, 1.0, 0.5), 0.05);
                let mut perm = Vec::new();
                let inside = pool.install(|| g.sort_dynamic(&pos, &mut perm));
                results.push((inside, perm, g.dyn_start.clone()));
            }
            let g = CellGrid::new(Vec3A::ZERO, Vec3A::new(1.0, 1.0, 0.5), 0.05);
            let key = |i: u32| match g.cell_id_of(pos[i as usize]) {
                OUTSIDE => u32::MAX,
                c => c,
            };
            let mut want: Vec<u32> = (0..pos.len() as u32).collect();
            want.sort_by_key(|&i| key(i));
            let inside = want.iter().filter(|&&i| key(i) != u32::MAX).count();
            for (got_inside, perm, _) in &results {
                assert_eq!((*got_inside, perm), (inside, &want), "round {round}");
            }
            assert_eq!(results[0].2, results[1].2);
            // Move every point a little, as a step does, starting from the sorted order.
            pos = want.iter().map(|&i| pos[i as usize]).collect();
            for p in &mut pos {
                *p += Vec3A::new(next() - 0.5, next() - 0.5, next() - 0.5) * 0.02;
            }
        }
    }

    #[test]
    fn shell_runs_cover_the_block_once() {
        let g = CellGrid::new(Vec3A::ZERO, Vec3A::splat(1.0), 0.1);
        let c = [1, 5, 8];
        let mut block = Vec::new();
        g.for_each_run(c, 2, |a, b| block.extend(a..=b));
        let mut shells = Vec::new();
        for k in 0..=2 {
            g.for_each_shell_run(c, k, |a, b| shells.extend(a..=b));
        }
        block.sort();
        shells.sort();
        assert_eq!(block, shells);
    }

    /// Every cell holding a point nearer than the radius is visited, once, and only cells
    /// of the block are: for points inside the grid and for points outside it (clamped).
    #[test]
    fn trimmed_visits_keep_every_cell_within_reach() {
        let g = CellGrid::new(Vec3A::ZERO, Vec3A::new(1.0, 0.8, 0.6), 0.1);
        let mut next = uniform();
        for trial in 0..400 {
            let p = Vec3A::new(next() * 1.2 - 0.1, next() * 1.0 - 0.1, next() * 0.8 - 0.1);
            let c = g.coords_clamped(p);
            let k = 1 + trial % 3;
            let r = 0.1 * k as f32 * (0.5 + next());
            let per_cell = |id: usize| (0.03 * (id % 7) as f32 + r * 0.5).powi(2);
            let mut block = Vec::new();
            g.for_each_run(c, k, |a, b| block.extend(a..=b));
            // An infinite radius visits the whole block (the paper's search).
            let mut all = Vec::new();
            g.for_each_run_within(p, c, k, f32::INFINITY, |a, b| all.extend(a..=b));
            assert_eq!(all, block);
            let (mut within, mut reaching) = (Vec::new(), Vec::new());
            g.for_each_run_within(p, c, k, r, |a, b| within.extend(a..=b));
            g.for_each_run_reaching(p, c, k, per_cell, |a, b| reaching.extend(a..=b));
            for (visited, reach2) in [
                (&mut within, &(|_| r * r) as &dyn Fn(usize) -> f32),
                (&mut reaching, &per_cell),
            ] {
                let n = visited.len();
                visited.sort_unstable();
                visited.dedup();
                assert_eq!(visited.len(), n, "a cell was visited twice");
                assert!(visited.iter().all(|id| block.contains(id)));
                for &id in &block {
                    if g.dist2_to_cell(p, id) < reach2(id) {
                        assert!(visited.contains(&id), "cell {id} within reach skipped");
                    }
                }
            }
        }
    }
}
