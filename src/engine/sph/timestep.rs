//! Adaptive time step: CFL (acoustic), force and viscous criteria.

use serde::{Deserialize, Serialize};
/// Extremes gathered during the force pass that bound the next step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct StepBounds {
    /// Largest |a| of a fluid particle.
    pub max_accel: f32,
    /// Largest |v| of a fluid particle.
    pub max_speed: f32,
    /// Smallest smoothing length h = cut-off / 2 among fluid particles.
    pub min_h: f32,
}

impl StepBounds {
    /// Combine two partial bounds.
    pub(crate) fn merge(self, o: StepBounds) -> StepBounds {
        StepBounds {
            max_accel: self.max_accel.max(o.max_accel),
            max_speed: self.max_speed.max(o.max_speed),
            min_h: self.min_h.min(o.min_h),
        }
    }

    /// The neutral element of [`StepBounds::merge`].
    pub(crate) fn empty() -> StepBounds {
        StepBounds {
            max_accel: 0.0,
            max_speed: 0.0,
            min_h: f32::INFINITY,
        }
    }
}

/// `dt = CFL·min(h/(c + v_max), √(h/a_max))`, and `0.125·h²/ν` with laminar viscosity.
pub(crate) fn adaptive_dt(b: StepBounds, c: f32, nu: f32, cfl: f32) -> f32 {
    let h = b.min_h;
    let mut dt = h / (c + b.max_speed);
    if b.max_accel > 0.0 {
        dt = dt.min((h / b.max_accel).sqrt());
    }
    dt *= cfl;
    if nu > 0.0 {
        dt = dt.min(0.125 * h * h / nu);
    }
    dt
}
