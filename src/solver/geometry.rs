//! The tank as the solver sees it: where the walls are, where the openings are, and
//! whether a fluid particle is inside, has left through an opening, or has leaked.

use crate::scenario::Opening;
use glam::Vec3A;

/// Most openings a tank may have.
pub const MAX_OPENINGS: usize = 8;

/// Where a fluid particle is relative to the tank.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Where {
    /// Inside the tank (or above an open top).
    Inside,
    /// Outside, having crossed the wall plane through opening `k`.
    ThroughOpening(usize),
    /// Outside the side walls, having gone over their top (open tank): a splash, not a leak.
    OverTop,
    /// Outside, through a wall: a leak.
    Leaked,
}

/// Tank geometry.
#[derive(Clone, Debug)]
pub struct Geometry {
    /// Interior lower corner.
    pub tank_min: Vec3A,
    /// Interior upper corner.
    pub tank_max: Vec3A,
    /// Computational box.
    pub domain_lo: Vec3A,
    /// Computational box, upper corner.
    pub domain_hi: Vec3A,
    /// Whether the tank has walls at all.
    pub walls: bool,
    /// Whether the top is closed.
    pub lid: bool,
    /// Openings.
    pub openings: Vec<Opening>,
    /// How far beyond a wall face a particle may go before it counts as outside: half a
    /// spacing, the centre line of the first layer of wall particles.
    pub tolerance: f32,
}

impl Geometry {
    /// Whether the scene has openings.
    pub fn has_openings(&self) -> bool {
        !self.openings.is_empty()
    }

    /// Whether particles may legitimately leave the tank (through openings or over the top
    /// of open walls), so that exits must be tracked per particle.
    pub fn tracks_exits(&self) -> bool {
        self.walls && (self.has_openings() || !self.lid)
    }

    /// Classify a fluid position.
    #[inline]
    pub fn classify(&self, p: Vec3A) -> Where {
        if !self.walls {
            return Where::Inside;
        }
        let t = self.tolerance;
        let below = p.cmplt(self.tank_min - Vec3A::splat(t));
        let mut above = p.cmpgt(self.tank_max + Vec3A::splat(t));
        if !self.lid {
            above.set(2, false);
        }
        if !(below.any() || above.any()) {
            return Where::Inside;
        }
        if !self.lid && p.z > self.tank_max.z {
            return Where::OverTop;
        }
        for (k, o) in self.openings.iter().enumerate() {
            let (axis, high) = o.wall.axis();
            let crossed = if high {
                above.test(axis)
            } else {
                below.test(axis)
            };
            let [u, v] = o.wall.plane_axes();
            let within = p[u] >= o.min[0] - t
                && p[u] <= o.max[0] + t
                && p[v] >= o.min[1] - t
                && p[v] <= o.max[1] + t;
            if crossed && within {
                return Where::ThroughOpening(k);
            }
        }
        Where::Leaked
    }
}
