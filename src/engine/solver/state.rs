//! Particle storage as structure of arrays. Fluid particles come first, walls after them,
//! in one index space shared with the neighbour lists: `0..n_active` are the active fluid
//! particles in cell order, `n_active..n_fluid` the retired ones, `n_fluid..` the walls.
use serde::{Deserialize, Serialize};

use glam::Vec3A;

/// All particle fields.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Particles {
    /// Positions (fluid and walls).
    pub pos: Vec<Vec3A>,
    /// Velocities (zero for walls).
    pub vel: Vec<Vec3A>,
    /// Densities.
    pub rho: Vec<f32>,
    /// Pressures.
    pub pressure: Vec<f32>,
    /// Cut-off radii.
    pub cutoff: Vec<f32>,
    /// Fluid accelerations.
    pub acc: Vec<Vec3A>,
    /// Fluid density rates.
    pub drho: Vec<f32>,
    /// Fluid particle identities (their index in the initial state).
    pub id: Vec<u32>,
    /// Fluid: 0 inside the tank, `k + 1` after leaving through opening `k`.
    pub exited: Vec<u8>,
    /// Walls, by wall index (`i − n_fluid`): the unit normal of the surface, into the fluid.
    pub wall_normal: Vec<Vec3A>,
    /// Fluid slots (active and retired).
    pub n_fluid: usize,
    /// Active fluid particles.
    pub n_active: usize,
    /// Wall particles.
    pub n_wall: usize,
}

impl Particles {
    /// Index of the first wall particle.
    pub fn wall_offset(&self) -> usize {
        self.n_fluid
    }

    /// Positions of the active fluid particles.
    pub fn fluid_positions(&self) -> &[Vec3A] {
        &self.pos[..self.n_active]
    }

    /// Positions of the wall particles.
    pub fn wall_positions(&self) -> &[Vec3A] {
        &self.pos[self.n_fluid..]
    }

    /// Bytes held by the particle arrays (capacity).
    pub fn bytes(&self) -> usize {
        16 * (self.pos.capacity()
            + self.vel.capacity()
            + self.acc.capacity()
            + self.wall_normal.capacity())
            + 4 * (self.rho.capacity()
                + self.pressure.capacity()
                + self.cutoff.capacity()
                + self.drho.capacity()
                + self.id.capacity())
            + self.exited.capacity()
    }
}
