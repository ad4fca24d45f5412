//! The `moving` phase: kick and drift, the classification of particles against the tank,
//! the first half of a split density update, and particle shifting.

use super::force_density::{advance_continuity, grad_h_density, pair_setup};
use super::*;

impl Solver {
    /// Whether the density is advanced in two halves (see [`crate::sph::DensityUpdate`]).
    pub(super) fn split_density(&self) -> bool {
        self.density_mode() == DensityMode::Continuity
            && self.params.density_update == DensityUpdate::Split
    }

    /// The first half of a split density update: `ρ += ½dt·D(x^n, v^½)` over the lists and
    /// the packed positions of the last force pass (still those of x^n: nothing has moved or
    /// been reordered since), its kernel gradients reused when they are still valid.
    pub(super) fn density_half_step(&mut self, dt: f32) {
        let gradh = self.grad_h_on();
        let p = &mut self.particles;
        let params = &self.params;
        let search = &self.search;
        let (lists, uniform) = pair_setup(search);
        let s = &mut self.scratch;
        // A checkpoint resumed with other pair loops may hold no cache for these lists.
        let cached = s.cache_valid && s.cache.holds(lists);
        let loops = self.pair_loops;
        with_pair_kernel!(params.kernel, uniform, |k| {
            advance_continuity(loops, k, params, p, lists, s, 0.5 * dt, cached)
        });
        if gradh {
            grad_h_density(params, p, search, &mut s.grad_h, 0.5 * dt);
        }
    }

    /// moving (first half): kick velocities by dt/2 (unless `kick` is false: the split
    /// density update kicks first), drift positions by dt, and classify particles against
    /// the tank.
    pub(super) fn drift(&mut self, dt: f32, kick: bool) {
        let p = &mut self.particles;
        let n = p.n_active;
        let half = 0.5 * dt;
        let geo = &self.geometry;
        let track = geo.tracks_exits() || !self.skips.exits_only_when_needed;
        let n_chunks = n.div_ceil(CHUNK_ROWS);
        self.scratch.moves.clear();
        self.scratch.moves.resize(n_chunks, MoveCounts::default());
        p.pos[..n]
            .par_chunks_mut(CHUNK_ROWS)
            .zip(p.vel[..n].par_chunks_mut(CHUNK_ROWS))
            .zip(p.acc[..n].par_chunks(CHUNK_ROWS))
            .zip(p.exited[..n].par_chunks_mut(CHUNK_ROWS))
            .zip(p.id[..n].par_chunks(CHUNK_ROWS))
            .zip(p.pressure[..n].par_chunks(CHUNK_ROWS))
            .zip(self.scratch.moves.par_iter_mut())
            .for_each(|((((((x, v), a), exited), id), pressure), counts)| {
                for k in 0..x.len() {
                    if kick {
                        v[k] += a[k] * half;
                    }
                    x[k] += v[k] * dt;
                    if exited[k] != 0 {
                        continue; // already outside through an opening
                    }
                    match geo.classify(x[k]) {
                        Where::Inside => {}
                        Where::ThroughOpening(o) if track => {
                            exited[k] = o as u8 + 1;
                            counts.exited[o] += 1;
                        }
                        Where::OverTop if track => {
                            exited[k] = OVER_TOP;
                            counts.over_top += 1;
                        }
                        _ => {
                            // A leak: count it, keep where it went, and take the particle
                            // out of the domain.
                            counts.leaked += 1;
                            counts
                                .first_leak
                                .get_or_insert((id[k], x[k], v[k], a[k], pressure[k]));
                            x[k] = Vec3A::splat(f32::INFINITY);
                        }
                    }
                }
            });
        for c in &self.scratch.moves {
            self.escaped += c.leaked;
            if let Some((id, x, v, a, pressure)) = c.first_leak
                && self.leaks.len() < MAX_LEAKS
            {
                self.leaks.push(Leak {
                    time: self.time + dt as f64,
                    id,
                    pos: x.to_array(),
                    vel: v.to_array(),
                    acc: a.to_array(),
                    pressure,
                });
            }
            self.over_top += c.over_top;
            for o in 0..MAX_OPENINGS {
                self.outflow[o] += c.exited[o];
            }
        }
    }

    /// moving (second half): kick velocities by dt/2 with the new forces.
    pub(super) fn kick(&mut self, dt: f32) {
        let p = &mut self.particles;
        let n = p.n_active;
        let half = 0.5 * dt;
        p.vel[..n]
            .par_iter_mut()
            .zip(p.acc[..n].par_iter())
            .with_min_len(4096)
            .for_each(|(v, a)| *v += *a * half);
    }

    /// moving (end): particle shifting ([`lind2012`]) over the lists and positions of the
    /// force pass; the kept kernel gradients are stale afterwards.
    pub(super) fn shift(&mut self, dt: f32) {
        let p = &mut self.particles;
        let n = p.n_active;
        let params = &self.params;
        let (lists, uniform) = pair_setup(&self.search);
        let s = &mut self.scratch;
        s.shift.resize(n, Vec3A::ZERO);
        let inputs = lind2012::Inputs {
            xr: &s.packed.xr,
            vel: &p.vel,
            cutoff: &p.cutoff,
            fluid: lists.fluid,
            walls: lists.walls,
        };
        with_pair_kernel!(params.kernel, uniform, |k| lind2012::displacements(
            k,
            inputs,
            params.mass,
            params.shifting_coefficient,
            dt,
            self.spacing,
            &mut s.shift[..n],
        ));
        p.pos[..n]
            .par_iter_mut()
            .zip(s.shift[..n].par_iter())
            .with_min_len(4096)
            .for_each(|(x, d)| *x += *d);
        // The next split density half-step reads the packed positions: the shifted ones, with
        // kernel gradients evaluated afresh.
        s.packed.pack_xr(0..n, &p.pos, &p.rho);
        s.cache_valid = false;
    }
}
