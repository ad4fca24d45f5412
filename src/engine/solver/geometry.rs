//! The tank as the solver sees it: where the walls are, where the openings are, and
//! whether a fluid particle is inside, has left through an opening, or has leaked.

use super::solid::{Solid, Triangle};
use glam::Vec3A;
use serde::{Deserialize, Serialize};

/// Most openings a tank may have.
pub const MAX_OPENINGS: usize = 8;

/// Which wall of the tank.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum Wall {
    /// The wall at `min.x`.
    #[serde(rename = "x-")]
    XMin,
    /// The wall at `max.x`.
    #[serde(rename = "x+")]
    XMax,
    /// The wall at `min.y`.
    #[serde(rename = "y-")]
    YMin,
    /// The wall at `max.y`.
    #[serde(rename = "y+")]
    YMax,
    /// The floor.
    #[serde(rename = "z-")]
    ZMin,
}

impl Wall {
    /// Normal axis (0, 1, 2) and whether the wall is on the high side.
    pub fn axis(self) -> (usize, bool) {
        match self {
            Wall::XMin => (0, false),
            Wall::XMax => (0, true),
            Wall::YMin => (1, false),
            Wall::YMax => (1, true),
            Wall::ZMin => (2, false),
        }
    }

    /// The two in-plane axes, in x, y, z order.
    pub fn plane_axes(self) -> [usize; 2] {
        match self.axis().0 {
            0 => [1, 2],
            1 => [0, 2],
            _ => [0, 1],
        }
    }
}

/// A rectangular gap in a wall, in the wall's in-plane coordinates (the other two axes,
/// in x, y, z order; e.g. y and z for `x+`).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Opening {
    /// The wall.
    pub wall: Wall,
    /// Lower corner in the wall plane (m).
    pub min: [f32; 2],
    /// Upper corner in the wall plane (m).
    pub max: [f32; 2],
}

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
#[derive(Clone, Debug, Serialize, Deserialize)]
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
    /// Obstacles: the lattice sites more than one site inside each (a fluid particle nearest
    /// to one has gone through the obstacle's wall particles: a leak).
    pub solids: Vec<Solid>,
    /// Obstacles: every lattice site inside each.
    pub obstacle_sites: Vec<Solid>,
    /// The lattice's spacing (site `(i, j, k)` is centred at `tank_min + (i + ½)·dx`).
    pub spacing: f32,
    /// The obstacles' names and surfaces, for the viewer.
    pub obstacles: Vec<(String, Vec<Triangle>)>,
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

    /// Whether `p` is deep inside an obstacle.
    #[inline]
    fn in_solid(&self, p: Vec3A) -> bool {
        if self.solids.is_empty() {
            return false;
        }
        let i = ((p - self.tank_min) / self.spacing).floor();
        let i = [i.x as i64, i.y as i64, i.z as i64];
        self.solids.iter().any(|s| s.contains(i))
    }

    /// Whether the lattice site nearest to `p` is solid: a wall particle's site of the tank
    /// (outside its interior, not above an open top) or of an obstacle.
    pub fn solid_at(&self, p: Vec3A) -> bool {
        let f = ((p - self.tank_min) / self.spacing).floor();
        let i = [f.x as i64, f.y as i64, f.z as i64];
        let n = ((self.tank_max - self.tank_min) / self.spacing).round();
        let n = [n.x as i64, n.y as i64, n.z as i64];
        let outside = (0..3).any(|a| i[a] < 0 || (i[a] >= n[a] && (a < 2 || self.lid)));
        (self.walls && outside) || self.obstacle_sites.iter().any(|s| s.contains(i))
    }

    /// The point of the discretised face nearest to `at` along the outward normal `n`: the
    /// lattice's solid ends half a spacing beyond its outermost wall particles, which may lie
    /// up to half a spacing from the face as given. Searched within two spacings, to a
    /// sixteenth of one; `at` itself when no face is found there.
    pub fn face_point(&self, at: Vec3A, n: Vec3A) -> Vec3A {
        let step = self.spacing / 16.0;
        let n = n.normalize_or_zero();
        if self.solid_at(at) {
            // Inside the discretised solid: out along n to the first fluid-side point.
            (1..=32)
                .map(|k| at + n * (k as f32 * step))
                .find(|p| !self.solid_at(*p))
                .unwrap_or(at)
        } else {
            // In the fluid: back along n to the solid, the face is the last fluid-side point.
            (1..=32)
                .map(|k| at - n * (k as f32 * step))
                .find(|p| self.solid_at(*p))
                .map_or(at, |p| p + n * step)
        }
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
            return if self.in_solid(p) {
                Where::Leaked
            } else {
                Where::Inside
            };
        }
        // An open tank's walls end with a row of wall particles centred half a spacing below
        // the rim: a particle above that row that is past a wall went over the rim, not
        // through the wall (the run-up at the dam break's far wall spills over the side
        // walls' top corners this way).
        if !self.lid && p.z > self.tank_max.z - t {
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
