//! Neighbour search: the cell structure ("collecting") and the two methods of the paper
//! ("neighbors"): constant cut-off radius (`rcut`) and constant number of neighbours (`knn`).
//!
//! The search knows nothing of SPH. It sees points in a cell-ordered array made of two
//! groups (dynamic = fluid, static = walls, see [`Layout`]) and fills, for each dynamic
//! point, its *interaction partners*: for `rcut` the points with `r_ij < rcut`, for `knn`
//! the points with `r_ij < max(rcut_i, rcut_j)`, which is exactly the union of "j is among
//! the N nearest of i" and "i is among the N nearest of j". That union is what makes the
//! symmetrised kernel of eq. (1) conserve momentum although the N-nearest lists are not
//! symmetric (paper §3.1). Dynamic and static partners go to two lists; the walls' own
//! lists (their fluid partners) are the transpose of the second, so walls are never
//! searched.

pub mod brute;
pub mod cloud;
pub mod filter;
pub(crate) mod grid;
pub mod knn;
pub(crate) mod lists;
pub(crate) mod params;
pub mod periodic;
pub(crate) mod rcut;
pub mod verlet;

use glam::Vec3A;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f32::consts::PI;

pub use grid::CellGrid;
pub use lists::NeighborLists;

/// What a search pass reads: the grid, the positions (also loaded into the filter), the
/// layout of dynamic and static points, and whether far cells may be skipped.
#[derive(Clone, Copy)]
pub(crate) struct Search<'a> {
    pub(crate) grid: &'a CellGrid,
    pub(crate) pos: &'a [Vec3A],
    pub(crate) filter: &'a filter::Filter,
    pub(crate) layout: Layout,
    pub(crate) skip_far_cells: bool,
    /// knn selection: static points are candidates for the N nearest.
    pub(crate) walls_count: bool,
    /// The static points' cut-offs differ (periodic images), so that a cell's largest one
    /// must be found point by point.
    pub(crate) static_cutoffs_vary: bool,
}

impl<'a> Search<'a> {
    fn new(
        grid: &'a CellGrid,
        filter: &'a filter::Filter,
        pos: &'a [Vec3A],
        layout: Layout,
        skip_far_cells: bool,
    ) -> Search<'a> {
        Search {
            grid,
            pos,
            filter,
            layout,
            skip_far_cells,
            walls_count: true,
            static_cutoffs_vary: false,
        }
    }
}

/// Which neighbour-search method is used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Constant cut-off radius (paper's method A).
    #[default]
    Rcut,
    /// Constant number of neighbours (paper's methods B and C, by `cell_factor`).
    Knn,
    /// Constant number of neighbours the smooth way: each support radius solves
    /// `(4π/3)·R_i³·Σ_j W(r_ij, R_i) = N` (Springel & Hernquist 2002), found by Newton–Raphson
    /// on candidate lists; the physics adds the Ω grad-h terms
    /// ([`crate::sph::springel2002`]).
    #[serde(rename = "knn_smooth")]
    KnnSmooth,
}

impl Method {
    /// Name used in files, flags and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Method::Rcut => "rcut",
            Method::Knn => "knn",
            Method::KnnSmooth => "knn_smooth",
        }
    }

    /// Every method, in the order of files, flags and the panel.
    pub const ALL: [Method; 3] = [Method::Rcut, Method::Knn, Method::KnnSmooth];

    /// The method of this name (`rcut`, `knn`, `knn_smooth`).
    pub fn parse(name: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.name() == name.trim())
    }

    /// The other method (the panel's side-by-side partner, `compare`'s default pair): rcut
    /// and knn are each other's; knn_smooth's is knn, from which it differs in the cut-off.
    pub fn other(self) -> Method {
        match self {
            Method::Rcut => Method::Knn,
            Method::Knn | Method::KnnSmooth => Method::Rcut,
        }
    }

    /// Whether each particle has its own cut-off radius set by N (knn and knn_smooth).
    pub fn per_particle(self) -> bool {
        self != Method::Rcut
    }
}

/// The neighbour settings of a run. `neighbors` counts the particle itself, as in eq. (2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NeighborSettings {
    /// The method.
    pub method: Method,
    /// N, the number of neighbours in `knn` mode (the particle itself included).
    pub neighbors: usize,
    /// The constant cut-off radius of `rcut` mode (m).
    pub rcut: f32,
    /// Cell edge as a multiple of `rcut` (rcut mode; of `rcut + s` with kept lists, so that
    /// a build still scans 27 cells) or of `rN` (knn mode, eq. 2).
    pub cell_factor: f32,
    /// knn only: widen the search where needed so lists equal the true N nearest (kept
    /// lists are exact whatever this says).
    pub exact: bool,
    /// knn only: replace each cut-off radius by a weighted average of its own and its N
    /// nearest neighbours' (one pass), so that it no longer follows a single neighbour.
    pub smooth_cutoff: bool,
    /// knn only: wall particles are candidates for the N nearest (the paper); `false`
    /// selects the N nearest fluid particles and takes walls only as partners.
    pub walls_count: bool,
    /// Lists kept across steps ([`verlet`]): the skin as a share of rcut (rcut) or of rN
    /// (knn); 0 searches afresh every step, as the paper does.
    pub skin: f32,
}

/// The thinnest skin (as a share of rcut or rN) that keeps lists: the proofs of
/// [`verlet`] need a margin well above the rounding of f32 distances, so thinner skins
/// search afresh every step.
pub const MIN_SKIN: f32 = 1e-3;

/// The radius of a sphere holding `n` particle volumes: `4/3·π·r³ = N·V` (paper eq. 2).
pub fn radius_for_count(n: usize, particle_volume: f32) -> f32 {
    (3.0 * n as f32 * particle_volume / (4.0 * PI)).cbrt()
}

/// Inverse of eq. (2): how many particle volumes fit in a sphere of radius `r`.
pub fn count_for_radius(r: f32, particle_volume: f32) -> f32 {
    4.0 / 3.0 * PI * r * r * r / particle_volume
}

impl NeighborSettings {
    /// `rN` of eq. (2) for this N.
    pub fn r_n(&self, particle_volume: f32) -> f32 {
        radius_for_count(self.neighbors, particle_volume)
    }

    /// Cell edge L: `cell_factor·rcut` for rcut, `cell_factor·rN` for knn. With kept lists
    /// rcut searches `rcut + s` at a build, and L is `cell_factor·(rcut + s)`, so that the
    /// build still scans 27 cells.
    pub fn cell_edge(&self, particle_volume: f32) -> f32 {
        match self.method {
            Method::Rcut => self.cell_factor * (self.rcut + self.skin_length(particle_volume)),
            Method::Knn | Method::KnnSmooth => self.cell_factor * self.r_n(particle_volume),
        }
    }

    /// The skin `s` of kept lists in metres: `skin·rcut` (rcut) or `skin·rN` (knn); 0 below
    /// [`MIN_SKIN`].
    pub fn skin_length(&self, particle_volume: f32) -> f32 {
        if self.skin < MIN_SKIN {
            return 0.0;
        }
        match self.method {
            Method::Rcut => self.skin * self.rcut,
            Method::Knn | Method::KnnSmooth => self.skin * self.r_n(particle_volume),
        }
    }

    /// Cut-off radius given to static (wall) points, which do not select neighbours
    /// themselves: the constant rcut, or rN in knn mode.
    pub fn static_cutoff(&self, particle_volume: f32) -> f32 {
        match self.method {
            Method::Rcut => self.rcut,
            Method::Knn | Method::KnnSmooth => self.r_n(particle_volume),
        }
    }
}

/// Where the two groups of points live in the position array.
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    /// Dynamic points inside the grid occupy `0..n_dynamic` (cell-ordered).
    pub n_dynamic: usize,
    /// Static points occupy `static_offset..static_offset + n_static` (cell-ordered).
    pub static_offset: usize,
    /// Number of static points.
    pub n_static: usize,
}

/// What the `knn` search reports every step (paper §3.3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KnnReport {
    /// Dynamic points with fewer than N candidates in their 27 cells.
    pub fewer_than_n: usize,
    /// Dynamic points whose N-th neighbour is farther than the cell edge L, so that their
    /// list may differ from the true N nearest.
    pub beyond_cell: usize,
    /// Dynamic points for which the `exact` option widened the search.
    pub widened: usize,
    /// Largest cut-off radius found.
    pub max_cutoff_bits: u32,
}

impl KnnReport {
    /// Largest cut-off radius found among the dynamic points.
    pub fn max_cutoff(&self) -> f32 {
        f32::from_bits(self.max_cutoff_bits)
    }
}

/// Both methods behind one interface, with every buffer kept between steps.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct NeighborSearch {
    /// Current settings (may change between steps).
    pub settings: NeighborSettings,
    /// The cell grid ("collecting").
    pub grid: CellGrid,
    /// Dynamic (fluid) interaction partners of each dynamic point (symmetric pair set).
    /// With lists kept across steps, each row is the first part of its stored row, whose
    /// other entries are the row's other kept candidates: one array holds both.
    pub interactions: NeighborLists,
    /// Static (wall) partners of each dynamic point (kept like `interactions`).
    pub walls: NeighborLists,
    /// The static points that have at least one dynamic partner (absolute indices).
    pub wall_rows: Vec<u32>,
    /// Dynamic partners of each of `wall_rows` (the transpose of `walls`).
    pub wall_lists: NeighborLists,
    wall_counts: Vec<u32>,
    /// knn only: the N−1 nearest other points of each row, `stride = N−1` entries per row
    /// (their lengths only, unless [`Self::keep_directed`] or the smoothed cut-off reads
    /// them).
    pub directed: knn::DirectedLists,
    /// Keep the entries of [`Self::directed`] for a reader outside the search (the grad-h
    /// terms, the benchmarks' comparisons). On by default; the solver turns it off when
    /// nothing of its reads them, which saves N−1 indices per fluid particle.
    #[serde(default = "keep_by_default")]
    pub keep_directed: bool,
    /// knn only: inexactness counts of the last search.
    pub report: KnnReport,
    /// Skip the cells that no pair within reach can lie in (on by default; the lists are the
    /// same either way). Off, every cell of the 27 (or of the rings) is scanned and every
    /// knn row selects from its whole block, as the paper ran both methods, so that its
    /// Figs. 6–7 can be timed as it ran them (`Skips::far_cells`, `--no-skip`).
    pub skip_far_cells: bool,
    /// The candidate filter: a structure-of-arrays copy of the positions (the dynamic group
    /// refreshed at each search, the static one when re-binned), and the implementation
    /// (AVX-512 or scalar) of the distance tests.
    pub filter: filter::Filter,
    /// The lists kept across steps and the counts of builds and reuses.
    pub verlet: verlet::Verlet,
    /// Volume of one particle (m³), for rN of eq. (2) and the skin of knn.
    pub particle_volume: f32,
    /// When the static group holds periodic images ([`periodic`]) rather than walls: the
    /// dynamic point each static point copies (empty: walls). An image takes its point's
    /// cut-off, and its reach, once they are known.
    #[serde(default)]
    pub images: Vec<u32>,
    knn_scratch: knn::Scratch,
}

impl NeighborSearch {
    /// A search over the box `[lo, hi]` with the given settings.
    pub fn new(settings: NeighborSettings, lo: Vec3A, hi: Vec3A, particle_volume: f32) -> Self {
        let grid = CellGrid::new(lo, hi, settings.cell_edge(particle_volume));
        NeighborSearch {
            settings,
            grid,
            interactions: NeighborLists::default(),
            walls: NeighborLists::default(),
            wall_rows: Vec::new(),
            wall_lists: NeighborLists::default(),
            wall_counts: Vec::new(),
            directed: knn::DirectedLists::default(),
            keep_directed: true,
            report: KnnReport::default(),
            skip_far_cells: true,
            filter: filter::Filter::default(),
            verlet: verlet::Verlet::default(),
            particle_volume,
            images: Vec::new(),
            knn_scratch: knn::Scratch::default(),
        }
    }

    /// Bytes held by the search's scratch buffers (the grid's counting sort, the walls'
    /// transpose) and by the kept lists, for memory reports; the lists and the filter report
    /// theirs.
    pub fn scratch_bytes(&self) -> usize {
        self.grid.bytes() + 4 * self.wall_counts.capacity() + self.verlet.bytes()
    }

    /// Rings of cells around a point's cell that the rcut search must scan: 1 (27 cells)
    /// when `L ≥ rcut`, more for smaller cells.
    pub fn rcut_rings(&self) -> usize {
        rings_for(self.settings.rcut, self.grid.cell_edge())
    }

    /// Find the interaction partners of the `layout.n_dynamic` dynamic points, and the
    /// transposed lists of the walls they touch. `cutoff` (indexed like `pos`) receives each
    /// dynamic point's cut-off radius; its static part must hold
    /// [`NeighborSettings::static_cutoff`].
    pub fn find(&mut self, pos: &[Vec3A], layout: Layout, cutoff: &mut [f32]) {
        let n_dyn = layout.n_dynamic;
        let epoch = self.grid.static_epoch();
        self.filter.load(pos, layout, epoch);
        let skin = self.skin_length();
        match self.settings.method {
            Method::Rcut => {
                let rcut = self.settings.rcut;
                cutoff[..n_dyn].iter_mut().for_each(|c| *c = rcut);
                self.image_cutoffs(layout, cutoff);
                self.report = KnnReport::default();
                let q = Search::new(&self.grid, &self.filter, pos, layout, self.skip_far_cells);
                if skin > 0.0 {
                    // The candidates within rcut + s are stored; the partners come first.
                    let rings = rings_for(rcut + skin, self.grid.cell_edge());
                    let (fluid, walls) = (&mut self.interactions, &mut self.walls);
                    rcut::fixed_radius(&q, rcut + skin, rings, fluid, walls);
                    verlet::keep_within(&q, rcut, fluid, walls);
                } else {
                    let rings = self.rcut_rings();
                    rcut::fixed_radius(&q, rcut, rings, &mut self.interactions, &mut self.walls);
                }
            }
            Method::Knn => {
                // Kept lists start from the true N nearest (see `verlet`).
                let exact = self.settings.exact || skin > 0.0;
                self.select_nearest(pos, layout, cutoff, exact);
                self.image_cutoffs(layout, cutoff);
                let static_cut = if layout.n_static > 0 {
                    cutoff[layout.static_offset]
                } else {
                    0.0
                };
                if skin > 0.0 {
                    let reach = &mut self.verlet.reach;
                    reach.resize(pos.len(), 0.0);
                    reach[..n_dyn].copy_from_slice(&cutoff[..n_dyn]);
                }
                if self.settings.smooth_cutoff {
                    self.smooth_cutoffs(pos, layout, cutoff);
                }
                let mut q = Search::new(&self.grid, &self.filter, pos, layout, self.skip_far_cells);
                q.static_cutoffs_vary = !self.images.is_empty();
                if skin > 0.0 {
                    let v = &mut self.verlet;
                    let reach = &mut v.reach;
                    reach[..n_dyn]
                        .par_iter_mut()
                        .zip(cutoff[..n_dyn].par_iter())
                        .with_min_len(4096)
                        .for_each(|(r, &c)| *r = r.max(c) + skin);
                    let far = walls_reach(reach, layout, static_cut + skin);
                    let far = image_reach(&self.images, reach, layout, far);
                    let rings = rings_for(far, self.grid.cell_edge());
                    let (fluid, walls) = (&mut self.interactions, &mut self.walls);
                    knn::union_lists(&q, reach, rings, &mut self.knn_scratch, fluid, walls);
                    verlet::keep_union(&q, cutoff, fluid, walls);
                } else {
                    let rings = self.union_rings(static_cut);
                    knn::union_lists(
                        &q,
                        cutoff,
                        rings,
                        &mut self.knn_scratch,
                        &mut self.interactions,
                        &mut self.walls,
                    );
                }
            }
            Method::KnnSmooth => {
                // The N-th distance bounds the search for the smooth radius: candidates are
                // kept within `SMOOTH_REACH` times it, plus the skin.
                self.select_nearest(pos, layout, cutoff, true);
                self.image_cutoffs(layout, cutoff);
                let static_cut = if layout.n_static > 0 {
                    cutoff[layout.static_offset]
                } else {
                    0.0
                };
                let v = &mut self.verlet;
                let reach = &mut v.reach;
                reach.resize(pos.len(), 0.0);
                reach[..n_dyn]
                    .par_iter_mut()
                    .zip(cutoff[..n_dyn].par_iter())
                    .with_min_len(4096)
                    .for_each(|(r, &c)| *r = SMOOTH_REACH * c + skin);
                let far = walls_reach(reach, layout, static_cut + skin);
                let far = image_reach(&self.images, reach, layout, far);
                let rings = rings_for(far, self.grid.cell_edge());
                let mut q = Search::new(&self.grid, &self.filter, pos, layout, self.skip_far_cells);
                q.static_cutoffs_vary = !self.images.is_empty();
                let (fluid, walls) = (&mut self.interactions, &mut self.walls);
                knn::union_lists(&q, reach, rings, &mut self.knn_scratch, fluid, walls);
            }
        }
        self.verlet.builds += 1;
        if skin > 0.0 {
            self.verlet.built(self.settings, layout, epoch, pos);
        } else {
            self.verlet.invalidate();
        }
        if self.settings.method != Method::KnnSmooth {
            self.transpose_walls(layout);
        }
    }

    /// knn_smooth: the candidates of each dynamic point (fluid and walls) and the bound of
    /// each support radius, `SMOOTH_REACH` times the N-th distance at the last build
    /// (indexed like the positions). Every point nearer than the bound is a candidate: at
    /// a build the candidates reach a skin farther, and lists are kept only while no point
    /// has moved half the skin. The caller solves for the radii within the bounds and then
    /// calls [`Self::keep_smooth`].
    /// The candidates are the partner lists' stored rows (each row's partners and, behind
    /// them, its other candidates).
    pub fn smooth_candidates(&self) -> (&NeighborLists, &NeighborLists, &[f32], f32) {
        let v = &self.verlet;
        (
            &self.interactions,
            &self.walls,
            &v.reach,
            self.skin_length(),
        )
    }

    /// knn_smooth: the interaction lists `r_ij < max(R_i, R_j)` from the candidates, for the
    /// support radii in `cutoff`; `capped` rows (whose radius is its bound) are reported in
    /// [`KnnReport::fewer_than_n`].
    pub fn keep_smooth(&mut self, pos: &[Vec3A], layout: Layout, cutoff: &[f32], capped: usize) {
        let q = Search::new(&self.grid, &self.filter, pos, layout, self.skip_far_cells);
        verlet::keep_union(&q, cutoff, &mut self.interactions, &mut self.walls);
        let n_dyn = layout.n_dynamic;
        let max = cutoff[..n_dyn]
            .par_iter()
            .with_min_len(4096)
            .copied()
            .reduce(|| 0.0, f32::max);
        self.report.fewer_than_n = capped;
        self.report.max_cutoff_bits = max.to_bits();
        self.transpose_walls(layout);
    }

    /// The skin of kept lists in metres (0: none).
    pub fn skin_length(&self) -> f32 {
        self.settings.skin_length(self.particle_volume)
    }

    /// Whether the lists of the last build may be kept for the points `pos` (checked before
    /// collecting, which reorders the points only at a build): see [`verlet`].
    pub fn may_keep(&mut self, pos: &[Vec3A], layout: Layout) -> bool {
        // Periodic images are made afresh with the positions: their lists cannot be kept.
        if !self.images.is_empty() {
            return false;
        }
        let skin = self.skin_length();
        let epoch = self.grid.static_epoch();
        let q = Search::new(&self.grid, &self.filter, pos, layout, self.skip_far_cells);
        self.verlet.may_keep(&q, self.settings, epoch, skin)
    }

    /// The lists for the points `pos` from the kept candidates, after [`Self::may_keep`]
    /// said yes. Returns false when a knn re-selection cannot be proved to be the true N
    /// nearest; the caller must then collect and [`Self::find`] afresh.
    pub fn refresh(&mut self, pos: &[Vec3A], layout: Layout, cutoff: &mut [f32]) -> bool {
        let n_dyn = layout.n_dynamic;
        // The kept lists read `pos` directly: the filter's copy is refreshed at builds.
        let skin = self.skin_length();
        let keep_directed = self.directed_kept();
        let v = &mut self.verlet;
        let q = Search::new(&self.grid, &self.filter, pos, layout, self.skip_far_cells);
        match self.settings.method {
            Method::KnnSmooth => {
                // Every non-candidate is at least `reach_i − 2δ` away, and `may_keep`
                // ensured 2δ < s(1 − 10⁻³): the bounds `reach_i − s` are covered.
                v.reuses += 1;
                return true;
            }
            Method::Rcut => {
                let rcut = self.settings.rcut;
                verlet::keep_within(&q, rcut, &mut self.interactions, &mut self.walls);
            }
            Method::Knn => {
                let mut qs = q;
                qs.walls_count = self.settings.walls_count;
                let (report, excess) = knn::reselect(
                    &qs,
                    &self.interactions,
                    &self.walls,
                    self.settings.neighbors,
                    &v.reach,
                    // A little less than s − 2δ, so that rounding cannot drop a neighbour.
                    skin - 2.0 * v.moved * (1.0 + 1e-3) - 1e-3 * skin,
                    // A row's N-th distance moves by at most twice a step's largest
                    // displacement; the band guesses it from the last step's.
                    BAND * v.stepped + 1e-3 * skin,
                    keep_directed,
                    &mut self.directed,
                    &mut cutoff[..n_dyn],
                    &mut self.knn_scratch,
                );
                if !v.selection_holds(excess, skin) {
                    v.invalidate();
                    v.fallbacks += 1;
                    return false;
                }
                if self.settings.smooth_cutoff {
                    knn::smooth_cutoffs(pos, &self.directed, cutoff, n_dyn, &mut self.knn_scratch);
                    let reach = &v.reach;
                    let excess = cutoff[..n_dyn]
                        .par_iter()
                        .zip(reach[..n_dyn].par_iter())
                        .with_min_len(4096)
                        .map(|(&c, &r)| c - r)
                        .reduce(|| f32::NEG_INFINITY, f32::max);
                    if !v.selection_holds(excess, skin) {
                        v.invalidate();
                        v.fallbacks += 1;
                        return false;
                    }
                }
                self.report = report;
                verlet::keep_union(&q, cutoff, &mut self.interactions, &mut self.walls);
            }
        }
        self.verlet.reuses += 1;
        self.transpose_walls(layout);
        true
    }

    /// Whether the directed lists' entries are kept: asked for, or read by the smoothed
    /// cut-off or knn_smooth.
    fn directed_kept(&self) -> bool {
        self.keep_directed
            || self.settings.smooth_cutoff
            || self.settings.method == Method::KnnSmooth
    }

    /// knn only: the N−1 nearest of each dynamic point into [`Self::directed`] and its
    /// cut-off radius into `cutoff`, without the interaction lists (for benchmarks against
    /// plain kNN searches).
    pub fn find_nearest(&mut self, pos: &[Vec3A], layout: Layout, cutoff: &mut [f32]) -> KnnReport {
        self.filter.load(pos, layout, self.grid.static_epoch());
        self.select_nearest(pos, layout, cutoff, self.settings.exact)
    }

    /// [`Self::find_nearest`] on the positions already in the filter.
    fn select_nearest(
        &mut self,
        pos: &[Vec3A],
        layout: Layout,
        cutoff: &mut [f32],
        exact: bool,
    ) -> KnnReport {
        let mut q = Search::new(&self.grid, &self.filter, pos, layout, self.skip_far_cells);
        q.walls_count = self.settings.walls_count;
        self.report = knn::select_nearest(
            &q,
            self.settings.neighbors,
            exact,
            self.directed_kept(),
            &mut self.directed,
            &mut cutoff[..layout.n_dynamic],
            &mut self.knn_scratch,
        );
        self.report
    }

    /// Periodic images take their points' cut-offs (after the dynamic rows selected theirs).
    fn image_cutoffs(&self, layout: Layout, cutoff: &mut [f32]) {
        let off = layout.static_offset;
        for (k, &o) in self.images.iter().enumerate() {
            cutoff[off + k] = cutoff[o as usize];
        }
    }

    /// knn: the cut-off field smoothed over the N nearest ([`knn::smooth_cutoffs`]).
    fn smooth_cutoffs(&mut self, pos: &[Vec3A], layout: Layout, cutoff: &mut [f32]) {
        knn::smooth_cutoffs(
            pos,
            &self.directed,
            cutoff,
            layout.n_dynamic,
            &mut self.knn_scratch,
        );
    }

    /// Build the walls' lists as the transpose of the dynamic points' wall partners (the
    /// pair relation is symmetric in both methods). Serial and in increasing point order, so
    /// deterministic; its cost is proportional to the fluid–wall pairs only.
    fn transpose_walls(&mut self, layout: Layout) {
        let off = layout.static_offset;
        self.wall_counts.clear();
        self.wall_counts.resize(layout.n_static, 0);
        let w = &self.walls;
        for &j in w.entries() {
            self.wall_counts[j as usize - off] += 1;
        }
        self.wall_rows.clear();
        self.wall_rows.extend(
            self.wall_counts
                .iter()
                .enumerate()
                .filter(|(_, c)| **c > 0)
                .map(|(k, _)| (k + off) as u32),
        );
        // Turn counts into cursors at each wall row's start.
        let rows = &self.wall_rows;
        let counts = &mut self.wall_counts;
        let idx = self
            .wall_lists
            .set_from_counts(rows.iter().map(|&r| counts[r as usize - off]));
        let mut at = 0;
        for &r in rows {
            let c = &mut counts[r as usize - off];
            let n = *c;
            *c = at;
            at += n;
        }
        for i in 0..layout.n_dynamic {
            for &j in w.row(i) {
                let c = &mut counts[j as usize - off];
                idx[*c as usize] = i as u32;
                *c += 1;
            }
        }
    }

    /// Rings a `knn` union pass scans: 1 unless `exact` found cut-offs beyond one cell.
    pub fn union_rings(&self, static_cutoff: f32) -> usize {
        if self.settings.exact {
            rings_for(
                self.report.max_cutoff().max(static_cutoff),
                self.grid.cell_edge(),
            )
        } else {
            1
        }
    }
}

/// The static points' part of a candidate reach (`walls`, each wall's cut-off plus the skin),
/// and the farthest reach of a live row or a wall. Retired slots keep the reach of an older
/// build and are not counted.
fn walls_reach(reach: &mut [f32], layout: Layout, walls: f32) -> f32 {
    let off = layout.static_offset;
    reach[off..off + layout.n_static].fill(walls);
    reach[..layout.n_dynamic]
        .par_iter()
        .with_min_len(4096)
        .copied()
        .reduce(|| 0.0, f32::max)
        .max(walls)
}

/// Periodic images take their points' reach (after [`walls_reach`] gave them the walls');
/// the farthest reach is then a live row's. Without images, `far` as it was.
fn image_reach(images: &[u32], reach: &mut [f32], layout: Layout, far: f32) -> f32 {
    if images.is_empty() {
        return far;
    }
    let off = layout.static_offset;
    for (k, &o) in images.iter().enumerate() {
        reach[off + k] = reach[o as usize];
    }
    reach[..layout.n_dynamic]
        .iter()
        .copied()
        .fold(0.0, f32::max)
}

/// knn_smooth: the support radius is bounded by this multiple of the N-th neighbour's
/// distance (at the last build), and candidates are searched that far (plus the skin). The
/// smooth radius lies below that distance in a lattice (0.91 times it for N = 35) and at a
/// flat free surface, where both grow alike; a particle nearly alone cannot gather N in the
/// kernel-weighted sense within any radius near its N-th distance and keeps the bound,
/// counted in [`KnnReport::fewer_than_n`].
pub const SMOOTH_REACH: f32 = 1.3;

/// The knn re-selection's band ([`knn::reselect`]) in steps' largest displacements: twice
/// bounds the change of a row's N-th distance over one step, the rest is room for a step
/// that moved farther than the last.
const BAND: f32 = 3.0;

/// Rings of cells of edge `cell` needed to reach a radius `r`.
pub fn rings_for(r: f32, cell: f32) -> usize {
    ((r / cell) * (1.0 - 1e-6)).ceil().max(1.0) as usize
}

/// [`NeighborSearch::keep_directed`] of a checkpoint written before it existed.
fn keep_by_default() -> bool {
    true
}
