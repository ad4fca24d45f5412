//! Which lattice sites an obstacle covers: the plain data the scenario layer fills in from a
//! box or a closed mesh, and the solver reads to tell a leak through an obstacle's walls.

use glam::{Vec3, Vec3A};
use serde::{Deserialize, Serialize};

/// One triangle of an obstacle's surface (m).
pub type Triangle = [Vec3; 3];

/// Which lattice sites an obstacle covers, on a block of the lattice around its bounds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Solid {
    /// Lattice index (relative to the tank's first site) of the block's first site.
    pub origin: [i64; 3],
    /// Sites of the block along each axis.
    pub dims: [usize; 3],
    /// Per site, x fastest: inside the body.
    pub inside: Vec<bool>,
}

impl Solid {
    fn index(&self, i: [i64; 3]) -> Option<usize> {
        let mut idx = 0usize;
        for a in (0..3).rev() {
            let r = i[a] - self.origin[a];
            if r < 0 || r >= self.dims[a] as i64 {
                return None;
            }
            idx = idx * self.dims[a] + r as usize;
        }
        Some(idx)
    }

    /// Whether lattice site `i` (tank-relative) is inside the body.
    pub fn contains(&self, i: [i64; 3]) -> bool {
        self.index(i).is_some_and(|k| self.inside[k])
    }

    /// Whether site `i` is inside and at least `depth` sites from the surface: every site
    /// within that Chebyshev distance is inside too.
    pub fn deeper_than(&self, i: [i64; 3], depth: i64) -> bool {
        if !self.contains(i) {
            return false;
        }
        for dz in -depth..=depth {
            for dy in -depth..=depth {
                for dx in -depth..=depth {
                    if !self.contains([i[0] + dx, i[1] + dy, i[2] + dz]) {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// The sites at least `depth` sites deep (see [`Solid::deeper_than`]).
    pub fn eroded(&self, depth: i64) -> Solid {
        let inside = self.sites().map(|i| self.deeper_than(i, depth)).collect();
        Solid {
            origin: self.origin,
            dims: self.dims,
            inside,
        }
    }

    /// The unit outward normal of the body's surface near site `i`, from the gradient of its
    /// occupancy: minus the sum of the unit offsets to the inside sites within `reach` sites
    /// (a ball, so that no direction is favoured). Exact on a face, the bisector on an edge or
    /// corner; zero where the ball holds no surface (deep inside, or no body at all). `reach`
    /// must exceed the depth of the deepest wall site for every wall site to get a normal.
    pub fn outward_normal(&self, i: [i64; 3], reach: i64) -> Vec3A {
        let mut sum = Vec3A::ZERO;
        for dz in -reach..=reach {
            for dy in -reach..=reach {
                for dx in -reach..=reach {
                    let r2 = dx * dx + dy * dy + dz * dz;
                    if r2 == 0 || r2 > reach * reach {
                        continue;
                    }
                    if self.contains([i[0] + dx, i[1] + dy, i[2] + dz]) {
                        let d = Vec3A::new(dx as f32, dy as f32, dz as f32);
                        sum += d / (r2 as f32).sqrt();
                    }
                }
            }
        }
        (-sum).normalize_or_zero()
    }

    /// All sites of the block, as tank-relative indices.
    pub fn sites(&self) -> impl Iterator<Item = [i64; 3]> + '_ {
        let [nx, ny, nz] = self.dims.map(|d| d as i64);
        let o = self.origin;
        (0..nz).flat_map(move |k| {
            (0..ny).flat_map(move |j| (0..nx).map(move |i| [o[0] + i, o[1] + j, o[2] + k]))
        })
    }
}
