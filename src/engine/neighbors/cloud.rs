//! Neighbour search on a plain point cloud, with results in the caller's order: the entry
//! point for tests and benchmarks that compare sphlab's search with other libraries.

use super::{Layout, NeighborSearch, NeighborSettings};
use glam::Vec3A;

/// Neighbours of a point cloud, indexed like the input.
#[derive(Clone, Debug)]
pub struct CloudNeighbors {
    /// Interaction partners of each point, sorted by index.
    pub interactions: Vec<Vec<u32>>,
    /// knn only: the N−1 nearest others of each point, sorted by index (empty for rcut).
    pub nearest: Vec<Vec<u32>>,
    /// Cut-off radius of each point.
    pub cutoff: Vec<f32>,
    /// knn inexactness counts.
    pub report: super::KnnReport,
}

/// A reusable search over clouds: the cell-ordered copy and all buffers are kept.
#[derive(Clone, Debug)]
pub struct CloudSearch {
    /// The underlying search (grid and lists, in cell order).
    pub search: NeighborSearch,
    /// The points in cell order.
    pub sorted: Vec<Vec3A>,
    /// `perm[k]` = input index of the point in cell slot `k`.
    pub perm: Vec<u32>,
    /// Cut-off radius of each point in cell order.
    pub cutoff: Vec<f32>,
    particle_volume: f32,
}

impl CloudSearch {
    /// A search with `settings`; `particle_volume` sets rN for knn (eq. 2).
    pub fn new(settings: NeighborSettings, particle_volume: f32) -> Self {
        CloudSearch {
            search: NeighborSearch::new(settings, Vec3A::ZERO, Vec3A::ONE, particle_volume),
            sorted: Vec::new(),
            perm: Vec::new(),
            cutoff: Vec::new(),
            particle_volume,
        }
    }

    /// Build the grid over `points` and find all neighbours (in cell order).
    pub fn run(&mut self, points: &[Vec3A]) {
        let layout = self.prepare(points);
        self.search.find(&self.sorted, layout, &mut self.cutoff);
    }

    /// [`Self::run`] with `guess` (one per point, in the cell order of the last run of the
    /// same points) as the knn build's last cut-offs, as the solver's previous step gives
    /// them: the lists are the same whatever the guess, which the tests check.
    pub fn run_guessed(&mut self, points: &[Vec3A], guess: &[f32]) {
        let layout = self.prepare(points);
        assert_eq!(guess.len(), points.len(), "one guess per point");
        self.cutoff.copy_from_slice(guess);
        self.search.find(&self.sorted, layout, &mut self.cutoff);
    }

    /// knn only: build the grid and select the N−1 nearest of every point
    /// (`self.search.directed`, in cell order), without the symmetric interaction lists the
    /// SPH needs: the task of a plain kNN library.
    pub fn run_nearest(&mut self, points: &[Vec3A]) -> super::KnnReport {
        let layout = self.prepare(points);
        self.search
            .find_nearest(&self.sorted, layout, &mut self.cutoff)
    }

    /// Fit the grid to `points`, bin them and copy them in cell order.
    fn prepare(&mut self, points: &[Vec3A]) -> Layout {
        let (lo, hi) = points.iter().fold(
            (Vec3A::splat(f32::MAX), Vec3A::splat(f32::MIN)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        let cell = self.search.settings.cell_edge(self.particle_volume);
        // Pad the box by a fraction of a cell so that no point sits on the upper face.
        self.search
            .grid
            .reshape(lo, hi + Vec3A::splat(1e-3 * cell), cell);
        let inside = self.search.grid.sort_dynamic(points, &mut self.perm);
        debug_assert_eq!(inside, points.len());
        self.sorted.clear();
        self.sorted
            .extend(self.perm.iter().map(|&k| points[k as usize]));
        // Each cloud starts cold: a knn build would take a row's last cut-off as its first
        // guess, and the last cloud's cut-offs in cell order would warm-start a repeated
        // query of the same points (as a benchmark's iterations are) that no other library
        // gets. Zero skips the guess.
        self.cutoff.clear();
        self.cutoff.resize(points.len(), 0.0);
        Layout {
            n_dynamic: points.len(),
            static_offset: points.len(),
            n_static: 0,
        }
    }

    /// Results of the last [`Self::run`] in the input order.
    pub fn results(&self) -> CloudNeighbors {
        let n = self.sorted.len();
        let back = |row: &[u32]| {
            let mut v: Vec<u32> = row.iter().map(|&j| self.perm[j as usize]).collect();
            v.sort_unstable();
            v
        };
        let mut interactions = vec![Vec::new(); n];
        let mut cutoff = vec![0.0; n];
        let mut nearest = Vec::new();
        let knn = self.search.settings.method == super::Method::Knn;
        if knn {
            nearest = vec![Vec::new(); n];
        }
        for k in 0..n {
            let orig = self.perm[k] as usize;
            interactions[orig] = back(self.search.interactions.row(k));
            cutoff[orig] = self.cutoff[k];
            if knn {
                nearest[orig] = back(self.search.directed.row(k));
            }
        }
        CloudNeighbors {
            interactions,
            nearest,
            cutoff,
            report: self.search.report,
        }
    }
}

/// One-shot convenience: search `points` and return results in input order.
pub fn search_cloud(
    points: &[Vec3A],
    settings: NeighborSettings,
    particle_volume: f32,
) -> CloudNeighbors {
    let mut s = CloudSearch::new(settings, particle_volume);
    s.run(points);
    s.results()
}
