//! The five timed phases of a step, named as in the paper (§6).

use serde::{Deserialize, Serialize};
use std::ops::{AddAssign, Index, IndexMut};

/// A phase of the solver loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// New positions and velocities.
    Moving = 0,
    /// Cell lists.
    Collecting = 1,
    /// Neighbour lists.
    Neighbors = 2,
    /// Densities and accelerations.
    ForceDensity = 3,
    /// Kinetic energy and the other statistics.
    Stats = 4,
}

impl Phase {
    /// All phases in loop order.
    pub const ALL: [Phase; 5] = [
        Phase::Moving,
        Phase::Collecting,
        Phase::Neighbors,
        Phase::ForceDensity,
        Phase::Stats,
    ];

    /// The paper's name.
    pub fn name(self) -> &'static str {
        PHASE_NAMES[self as usize]
    }
}

/// The phase names, in loop order.
pub const PHASE_NAMES: [&str; 5] = [
    "moving",
    "collecting",
    "neighbors",
    "force-density",
    "stats",
];

/// Seconds spent in each phase (of one step, or summed over a run), indexed by [`Phase`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseTimes([f64; 5]);

impl PhaseTimes {
    /// Build from a function of the phase.
    pub fn from_fn(mut f: impl FnMut(Phase) -> f64) -> PhaseTimes {
        PhaseTimes(Phase::ALL.map(&mut f))
    }

    /// Sum over the phases.
    pub fn total(&self) -> f64 {
        self.0.iter().sum()
    }

    /// Each phase with its time, in loop order.
    pub fn iter(&self) -> impl Iterator<Item = (Phase, f64)> + '_ {
        Phase::ALL.into_iter().zip(self.0)
    }

    /// Every time transformed (e.g. to milliseconds per step).
    pub fn map(&self, f: impl Fn(f64) -> f64) -> PhaseTimes {
        PhaseTimes(self.0.map(f))
    }

    /// The phase that took longest.
    pub fn max(&self) -> f64 {
        self.0.iter().copied().fold(0.0, f64::max)
    }
}

impl Index<Phase> for PhaseTimes {
    type Output = f64;
    fn index(&self, p: Phase) -> &f64 {
        &self.0[p as usize]
    }
}

impl IndexMut<Phase> for PhaseTimes {
    fn index_mut(&mut self, p: Phase) -> &mut f64 {
        &mut self.0[p as usize]
    }
}

impl AddAssign for PhaseTimes {
    fn add_assign(&mut self, o: PhaseTimes) {
        for (a, b) in self.0.iter_mut().zip(o.0) {
            *a += b;
        }
    }
}
