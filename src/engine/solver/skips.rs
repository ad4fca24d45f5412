//! Work the solver leaves out because nothing uses its result (issue: "skip what the scene
//! does not need"). Every skip is on by default; `--no-skip` switches them all off so that a
//! benchmark (`sphlab bench skip`) can measure what they save. Results of the fluid that stays
//! in the domain do not depend on the switch.

use serde::{Deserialize, Serialize};

/// Which unneeded work to skip.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Skips {
    /// Retire fluid particles that leave the domain (the side gap's outflow): they are no
    /// longer moved, searched, computed or logged. Off: they stay active, binned into the
    /// nearest boundary cell, and keep falling.
    pub retire: bool,
    /// Bin the static walls once per grid shape. Off: re-sort them with the fluid every step.
    pub static_walls: bool,
    /// Compute the statistics that only feed logging and summaries (energies, neighbour and
    /// cut-off statistics) when someone reads them, not every step; the blow-up checks still
    /// run every step. Off: every step.
    pub lazy_stats: bool,
    /// Classify and reorder per-particle exit markers only in a scene with openings or an
    /// open top. Off: always.
    pub exits_only_when_needed: bool,
    /// Loggers: send the per-particle cut-off radii only when they change (knn every
    /// frame, rcut once per value). Off: every frame.
    pub constant_cutoff_once: bool,
    /// Neighbour search: skip the cells out of reach of a particle (trimmed rcut rows, the
    /// knn guaranteed-radius shortcut, per-cell reach in the knn union). Off: every cell of
    /// the 27 is scanned, as the paper does. The lists are the same.
    pub far_cells: bool,
}

impl Skips {
    /// Every skip on (the default).
    pub const ALL: Skips = Skips {
        retire: true,
        static_walls: true,
        lazy_stats: true,
        exits_only_when_needed: true,
        constant_cutoff_once: true,
        far_cells: true,
    };
    /// Every skip off: the reference for `sphlab bench skip`.
    pub const NONE: Skips = Skips {
        retire: false,
        static_walls: false,
        lazy_stats: false,
        exits_only_when_needed: false,
        constant_cutoff_once: false,
        far_cells: false,
    };
}

impl Default for Skips {
    fn default() -> Self {
        Skips::ALL
    }
}
