//! The `force-density` phase: densities, wall states, the momentum equation and the time
//! step's bounds, over the lists of the `neighbors` phase.

use super::*;

impl Solver {
    /// Whether the grad-h terms apply: asked for, and the cut-off follows the N-th
    /// neighbour (knn).
    pub(super) fn grad_h_on(&self) -> bool {
        self.params.grad_h && self.search.settings.method == Method::Knn
    }

    /// The density mode that runs: knn_smooth's h–ρ iteration gives summation densities
    /// whatever `sph.density` says.
    pub fn density_mode(&self) -> DensityMode {
        if self.search.settings.method == Method::KnnSmooth {
            DensityMode::Summation
        } else {
            self.params.density
        }
    }

    /// force-density: densities (summation, or the continuity equation advanced by `dt`
    /// at the new positions with the half-step velocities), pressures, wall pressures,
    /// accelerations.
    pub(super) fn force_density(&mut self, dt: f32) {
        // The split update did the first half before the drift.
        let rho_step = if self.split_density() { 0.5 * dt } else { dt };
        let gradh = self.grad_h_on();
        let smooth = self.search.settings.method == Method::KnnSmooth;
        let density = self.density_mode();
        let loops = self.pair_loops;
        let p = &mut self.particles;
        let n = p.n_active;
        let params = &self.params;
        let search = &self.search;
        let (lists, uniform) = pair_setup(search);
        let s = &mut self.scratch;
        let walls = &search.wall_rows;
        // Pack (x, ρ) of the fluid and of the walls that touch it: the only particles the
        // lists reference.
        s.packed.fit(p.pos.len());
        s.packed.pack_xr(0..n, &p.pos, &p.rho);
        {
            let xr = par::DisjointSlots::new(&mut s.packed.xr);
            walls.par_iter().with_min_len(1024).for_each(|&w| {
                let w = w as usize;
                // SAFETY: the wall rows are distinct.
                unsafe { xr.set(w, p.pos[w].extend(p.rho[w])) };
            });
        }
        let bounds = with_pair_kernel!(params.kernel, uniform, |k| {
            match density {
                DensityMode::Summation => {
                    // knn_smooth: the h–ρ iteration of the neighbors phase gave the densities
                    // (own radius, `ρ_i = m·n_i`); the symmetrised pass fills the kernel
                    // gradients of the force pass only.
                    let out = if smooth {
                        s.rho_sym.resize(n, 0.0);
                        &mut s.rho_sym[..n]
                    } else {
                        &mut p.rho[..n]
                    };
                    forces::summation_density(
                        loops,
                        k,
                        params.kernel,
                        params.mass,
                        &s.packed.xr,
                        pair::Support {
                            cutoff: &p.cutoff,
                            lists,
                        },
                        &mut s.cache,
                        out,
                    )
                }
                DensityMode::Continuity => {
                    advance_continuity(loops, k, params, p, lists, s, rho_step, false)
                }
            }
            if gradh {
                grad_h_density(params, p, search, &mut s.grad_h, rho_step);
            }
            // Positions are packed already: only the new densities go in.
            s.packed.xr[..n]
                .par_iter_mut()
                .zip(p.rho[..n].par_iter())
                .with_min_len(4096)
                .for_each(|(x, &r)| x.w = r);
            forces::fluid_pressure(
                params,
                density == DensityMode::Summation,
                smooth.then(|| &s.omega[..n]),
                &p.rho[..n],
                &p.vel[..n],
                &mut p.pressure[..n],
                &mut s.packed.vp[..n],
            );
            let fields = fields(p);
            boundary::wall_pressure(k, params, fields, &search.wall_lists, walls, &mut s.walls);
            // Laminar viscosity at no-slip walls reads each wall's velocity `2v_wall − ṽ`.
            let wall_vel = params.slip == Slip::NoSlip && params.viscosity > 0.0;
            if wall_vel {
                s.wall_vel.resize(p.pos.len(), Vec3A::ZERO);
            }
            {
                let off = p.n_fluid;
                let pressure = par::DisjointSlots::new(&mut p.pressure);
                let rho = par::DisjointSlots::new(&mut p.rho);
                let xr = par::DisjointSlots::new(&mut s.packed.xr);
                let vp = par::DisjointSlots::new(&mut s.packed.vp);
                let vel = par::DisjointSlots::new(&mut s.wall_vel);
                walls
                    .par_iter()
                    .zip(s.walls.par_iter())
                    .with_min_len(1024)
                    .for_each(|(&w, ws)| {
                        let (pw, rw) = (ws.pressure, ws.density);
                        let w = w as usize;
                        // The dissipative terms mirror the fluid velocity in the normal of
                        // the wall's surface (the tank's or an obstacle's).
                        let n = p.wall_normal[w - off];
                        // SAFETY: the wall rows are distinct, and the fluid's slots
                        // (below them) are not touched here.
                        unsafe {
                            pressure.set(w, pw);
                            rho.set(w, rw);
                            xr.set(w, p.pos[w].extend(rw));
                            vp.set(w, n.extend(pw / (rw * rw)));
                            if wall_vel {
                                vel.set(w, ws.velocity);
                            }
                        }
                    });
            }
            forces::fluid_forces(
                loops,
                k,
                params,
                &s.packed,
                pair::Support {
                    cutoff: &p.cutoff,
                    lists,
                },
                &s.cache,
                &s.wall_vel,
                &mut p.acc[..n],
                &mut s.bounds,
            )
        });
        if smooth {
            grad_h::with_kernel!(params.kernel, |k| springel2002::add_forces(
                k,
                params.mass,
                &s.packed.xr,
                &s.packed.vp,
                &p.cutoff,
                lists,
                &mut p.acc[..n]
            ));
        }
        if gradh {
            // Field by field: `acc` is written while the others are read.
            let fields = pair::Fields {
                pos: &p.pos,
                vel: &p.vel,
                rho: &p.rho,
                pressure: &p.pressure,
                cutoff: &p.cutoff,
            };
            grad_h::with_kernel!(params.kernel, |k| s.grad_h.add_forces(
                k,
                params.mass,
                &fields,
                lists,
                &mut p.acc[..n]
            ));
        }
        self.bounds = bounds;
        s.cache_valid = true;
    }
}

/// The partner lists of a pass, and the constant cut-off when the method has one (the pair
/// kernel is then the plain one).
pub(super) fn pair_setup(search: &NeighborSearch) -> (pair::Partners<'_>, Option<f32>) {
    let lists = pair::Partners {
        fluid: &search.interactions,
        walls: &search.walls,
    };
    let uniform = (search.settings.method == Method::Rcut).then_some(search.settings.rcut);
    (lists, uniform)
}

/// The particle fields the pair passes read.
pub(super) fn fields(p: &Particles) -> pair::Fields<'_> {
    pair::Fields {
        pos: &p.pos,
        vel: &p.vel,
        rho: &p.rho,
        pressure: &p.pressure,
        cutoff: &p.cutoff,
    }
}

/// The grad-h terms' geometry and density rate; with continuity density, `ρ += step·rate`
/// (summation density already follows the cut-offs).
pub(super) fn grad_h_density(
    params: &SphParams,
    p: &mut Particles,
    search: &NeighborSearch,
    g: &mut grad_h::GradH,
    step: f32,
) {
    let n = p.n_active;
    let fields = fields(p);
    let (lists, _) = pair_setup(search);
    grad_h::with_kernel!(params.kernel, |k| g.density_rate(
        k,
        params.mass,
        &fields,
        lists,
        &search.directed,
        n
    ));
    if params.density == DensityMode::Continuity {
        // (grad-h runs with knn only, whose density mode is the parameter's)
        p.rho[..n]
            .par_iter_mut()
            .zip(g.drho[..n].par_iter())
            .with_min_len(4096)
            .for_each(|(r, d)| *r += *d * step);
    }
}

/// The continuity equation's rate into `drho` and `ρ += step·dρ/dt` over the lists and the
/// packed positions (`cached`: the kernel gradients of the last pass are reused).
#[allow(clippy::too_many_arguments)]
pub(super) fn advance_continuity<P: pair::PairKernel>(
    loops: PairLoops,
    k: P,
    params: &SphParams,
    p: &mut Particles,
    lists: pair::Partners<'_>,
    s: &mut Scratch,
    step: f32,
    cached: bool,
) {
    let n = p.n_active;
    forces::continuity_rate(
        loops,
        k,
        params,
        pair::Continuity {
            xr: &s.packed.xr,
            vel: &p.vel,
            cutoff: &p.cutoff,
            lists,
        },
        &mut s.cache,
        &mut s.grad,
        &mut p.drho[..n],
        cached,
    );
    p.rho[..n]
        .par_iter_mut()
        .zip(p.drho[..n].par_iter())
        .with_min_len(4096)
        .for_each(|(r, d)| *r += *d * step);
}
