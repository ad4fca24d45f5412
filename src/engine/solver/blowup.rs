//! Blow-up detection: a run stops at the first step where the state is unphysical, with
//! one message naming the step, time, particle, quantity and the likely cause.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Why and where a run blew up.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BlowUp {
    /// Step number.
    pub step: u64,
    /// Simulated time (s).
    pub time: f64,
    /// Identity of the worst particle, when one is to blame.
    pub particle: Option<u32>,
    /// The quantity that left its bounds.
    pub quantity: String,
    /// Its value.
    pub value: f64,
    /// The bound it crossed.
    pub limit: f64,
    /// The likely cause, with a suggestion.
    pub cause: String,
}

impl fmt::Display for BlowUp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "blew up at step {} (t = {:.6} s)", self.step, self.time)?;
        if let Some(p) = self.particle {
            write!(f, ", particle {p}")?;
        }
        write!(
            f,
            ": {} = {:.6e} (limit {:.3e}); likely cause: {}",
            self.quantity, self.value, self.limit, self.cause
        )
    }
}

/// Thresholds of the detector.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// Largest plausible speed (m/s).
    pub max_speed: f32,
    /// Largest plausible |ρ/ρ0 − 1|.
    pub max_density_deviation: f32,
    /// Smallest plausible time step (s).
    pub min_dt: f32,
}
