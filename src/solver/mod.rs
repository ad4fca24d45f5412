//! The solver loop: one step is the paper's five timed phases, `moving`, `collecting`,
//! `neighbors`, `force-density` and `stats`. The solver owns its state and every buffer;
//! loggers and user interfaces observe it between steps and never reach inside a step.

pub(crate) mod blowup;
pub(crate) mod geometry;
pub(crate) mod phases;
pub(crate) mod probes;
pub(crate) mod skips;
pub(crate) mod state;
pub mod stats;

pub use blowup::{BlowUp, Limits};
pub use geometry::{Geometry, MAX_OPENINGS, Where};
pub use phases::{PHASE_NAMES, Phase, PhaseTimes};
pub use skips::Skips;
pub use state::Particles;
pub use stats::StepStats;

use crate::neighbors::{Layout, Method, NeighborSearch, NeighborSettings};
use crate::par;
use crate::scenario::Scenario;
use crate::scenario::build::{self, Scene};
use crate::sph::timestep::{self, StepBounds};
use crate::sph::{DensityMode, DensityUpdate, Slip, SphParams, boundary, forces, grad_h};
use crate::with_pair_kernel;
use glam::Vec3A;
use rayon::prelude::*;
use std::time::Instant;

use crate::neighbors::lists::CHUNK_ROWS;

/// `Particles::exited` marker of a particle that went over the top of the walls.
pub const OVER_TOP: u8 = u8::MAX;

/// Per-chunk counts of the moving phase.
#[derive(Clone, Copy, Debug, Default)]
struct MoveCounts {
    leaked: usize,
    over_top: usize,
    exited: [usize; MAX_OPENINGS],
}

/// Reusable buffers, so a warmed-up step allocates nothing.
#[derive(Clone, Debug, Default)]
struct Scratch {
    perm: Vec<u32>,
    v3: Vec<Vec3A>,
    f: Vec<f32>,
    u: Vec<u32>,
    b: Vec<u8>,
    walls: Vec<boundary::WallState>,
    grad: Vec<Vec3A>,
    bounds: Vec<StepBounds>,
    moves: Vec<MoveCounts>,
    stats: Vec<stats::Partial>,
    cache: forces::PairCache,
    /// `cache` holds the kernel gradients of the current lists, positions, cut-offs and kernel.
    cache_valid: bool,
    packed: forces::Packed,
    grad_h: grad_h::GradH,
}

/// A weakly compressible SPH solver with a switchable neighbour search.
#[derive(Clone, Debug)]
pub struct Solver {
    /// Physical and numerical constants (may change between steps).
    pub params: SphParams,
    /// Particle state.
    pub particles: Particles,
    /// Neighbour search (grid, lists, settings).
    pub search: NeighborSearch,
    /// Tank geometry.
    pub geometry: Geometry,
    /// Particle spacing dx (m).
    pub spacing: f32,
    /// Simulated time (s).
    pub time: f64,
    /// Steps taken.
    pub step: u64,
    /// The next time step (s).
    pub dt: f32,
    /// Phase times of the last step.
    pub phases: PhaseTimes,
    /// Phase times summed over all steps.
    pub totals: PhaseTimes,
    /// Statistics of the last step (read them with [`Solver::stats`]).
    stats: StepStats,
    /// `stats` holds only the blow-up quantities of the last step (lazy statistics).
    stats_stale: bool,
    /// Work skipped because nothing uses it (all on by default).
    pub skips: Skips,
    /// Blow-up thresholds.
    pub limits: Limits,
    /// Height of the initial fluid (m), for speed scales.
    pub fluid_height: f32,
    /// Retired fluid particles (left the domain or the tank through an opening).
    pub retired: usize,
    /// Fluid particles that leaked through a wall.
    pub escaped: usize,
    /// Cumulative particles out through each opening.
    pub outflow: [usize; MAX_OPENINGS],
    /// Cumulative particles that splashed over the top of an open tank's walls.
    pub over_top: usize,
    initial_dt: f32,
    /// Depth below the surface of each fluid particle at the start, by id (hydrostatic
    /// initial state), kept until the first step so that a change of the constants before
    /// it rebuilds the initial densities.
    initial_depth: Vec<f32>,
    bounds: StepBounds,
    scratch: Scratch,
    /// Probes of the scenario.
    pub probes: probes::Probes,
}

impl Solver {
    /// Build the solver for a (validated) scenario.
    pub fn from_scenario(s: &Scenario) -> Solver {
        let scene = build::build(s);
        let params = s.sph_params();
        let settings = s.neighbor_settings();
        let geometry = Geometry {
            tank_min: scene.tank_min,
            tank_max: scene.tank_max,
            domain_lo: scene.domain_lo,
            domain_hi: scene.domain_hi,
            walls: s.tank.walls,
            lid: s.tank.lid,
            openings: s.tank.openings.clone(),
            tolerance: 0.5 * s.spacing,
            solids: scene.bodies.iter().map(|b| b.solid.eroded(1)).collect(),
            obstacle_sites: scene.bodies.iter().map(|b| b.solid.clone()).collect(),
            spacing: s.spacing,
            obstacles: scene
                .bodies
                .iter()
                .map(|b| (b.name.clone(), b.triangles.clone()))
                .collect(),
        };
        Solver::new(
            scene,
            params,
            settings,
            geometry,
            s.spacing,
            s.probes.clone(),
        )
    }

    /// Build a solver from particles and settings.
    pub fn new(
        scene: Scene,
        params: SphParams,
        settings: NeighborSettings,
        geometry: Geometry,
        spacing: f32,
        probe_specs: Vec<crate::scenario::Probe>,
    ) -> Solver {
        let nf = scene.fluid_pos.len();
        let nw = scene.wall_pos.len();
        let n = nf + nw;
        let volume = spacing * spacing * spacing;
        let mut particles = Particles {
            pos: scene
                .fluid_pos
                .iter()
                .chain(&scene.wall_pos)
                .copied()
                .collect(),
            vel: scene
                .fluid_vel
                .iter()
                .copied()
                .chain(std::iter::repeat_n(Vec3A::ZERO, nw))
                .collect(),
            rho: scene
                .fluid_rho
                .iter()
                .copied()
                .chain(std::iter::repeat_n(params.rho0, nw))
                .collect(),
            pressure: vec![0.0; n],
            cutoff: vec![settings.static_cutoff(volume); n],
            acc: vec![Vec3A::ZERO; nf],
            drho: vec![0.0; nf],
            id: (0..nf as u32).collect(),
            exited: vec![0; nf],
            n_fluid: nf,
            n_active: nf,
            n_wall: nw,
        };
        particles.pos.shrink_to_fit();
        let search = NeighborSearch::new(settings, scene.domain_lo, scene.domain_hi, volume);
        let g = params.gravity.length();
        let v_ref = 2.0 * (g * scene.fluid_height).sqrt();
        let mut solver = Solver {
            params,
            particles,
            search,
            geometry,
            spacing,
            time: 0.0,
            step: 0,
            dt: 0.0,
            phases: PhaseTimes::default(),
            totals: PhaseTimes::default(),
            stats: StepStats::default(),
            stats_stale: false,
            skips: Skips::ALL,
            limits: Limits {
                max_speed: (5.0 * v_ref).max(params.speed_of_sound),
                max_density_deviation: 0.3,
                min_dt: 0.0,
            },
            fluid_height: scene.fluid_height,
            retired: 0,
            escaped: 0,
            outflow: [0; MAX_OPENINGS],
            over_top: 0,
            initial_dt: 0.0,
            initial_depth: scene.fluid_depth.clone(),
            bounds: StepBounds::empty(),
            scratch: Scratch::default(),
            probes: probes::Probes::new(probe_specs),
        };
        solver.probes.place(&solver.geometry);
        solver.bin_walls();
        solver.collect();
        solver.find_neighbors();
        solver.prime();
        solver
    }

    /// Forces of the initial state, so the first kick has accelerations, and the first step.
    /// Twice: the density pass reads the walls' densities of the pass before (in a run, the
    /// last step's), which the first pass extrapolates from the initial fluid.
    fn prime(&mut self) {
        self.force_density(0.0);
        self.force_density(0.0);
        self.dt = self.next_dt();
        self.initial_dt = self.dt;
        self.limits.min_dt = 1e-3 * self.dt;
        let (st, _) = self.compute_stats(true);
        self.stats = st;
    }

    /// The statistics of the last step that are computed every step, whatever the skips:
    /// step, time, dt, density range, largest speed, active/retired/escaped counts and the
    /// knn report. The energies and neighbour statistics may be stale: use [`Solver::stats`].
    pub fn quick_stats(&self) -> &StepStats {
        &self.stats
    }

    /// Statistics of the last step. With lazy statistics (the default) the parts that only
    /// feed logging are computed here, on first read after a step, and timed under `stats`.
    pub fn stats(&mut self) -> &StepStats {
        if self.stats_stale {
            let t = Instant::now();
            let dt = self.stats.dt;
            let (mut st, _) = self.compute_stats(true);
            st.dt = dt;
            self.stats = st;
            self.stats_stale = false;
            let e = t.elapsed().as_secs_f64();
            self.phases[Phase::Stats] += e;
            self.totals[Phase::Stats] += e;
        }
        &self.stats
    }

    /// Particle volume dx³.
    pub fn particle_volume(&self) -> f32 {
        self.spacing * self.spacing * self.spacing
    }

    /// Reference speed 2·√(g·H) of the scene.
    pub fn reference_speed(&self) -> f32 {
        2.0 * (self.params.gravity.length() * self.fluid_height).sqrt()
    }

    /// Change the neighbour settings; takes effect at the next step. Positions,
    /// velocities and densities carry over. Only a changed cell edge re-bins the walls.
    pub fn set_neighbors(&mut self, settings: NeighborSettings) {
        // The lazy statistics of the last step read its neighbour lists through the current
        // settings: take them now, before the settings stop matching the lists.
        self.stats();
        let v = self.particle_volume();
        let old_edge = self.search.grid.cell_edge();
        self.search.settings = settings;
        self.scratch.cache_valid = false; // the walls' cut-off may change below
        let edge = settings.cell_edge(v);
        if edge != old_edge {
            self.search
                .grid
                .reshape(self.geometry.domain_lo, self.geometry.domain_hi, edge);
            self.bin_walls();
        }
        let wc = settings.static_cutoff(v);
        let off = self.particles.wall_offset();
        self.particles.cutoff[off..]
            .iter_mut()
            .for_each(|c| *c = wc);
    }

    /// Change the physical constants; takes effect at the next step. Before the first step a
    /// change of the rest density, the speed of sound or gravity rebuilds the initial state
    /// (particle mass, hydrostatic densities, the first forces and time step), so that a run
    /// always starts in the equilibrium of the constants it runs with.
    pub fn set_params(&mut self, params: SphParams) {
        let old = self.params;
        self.params = params;
        if old.kernel != params.kernel {
            self.scratch.cache_valid = false;
        }
        // The speed bound of the blow-up detector follows the speed of sound.
        self.limits.max_speed = (5.0 * self.reference_speed()).max(params.speed_of_sound);
        let state_changed = old.rho0 != params.rho0
            || old.speed_of_sound != params.speed_of_sound
            || old.gravity != params.gravity;
        if self.step == 0 && state_changed {
            self.rebuild_initial_state();
        } else if self.step == 0 && old != params {
            self.prime();
        }
    }

    /// The hydrostatic initial densities for the current constants, and the first forces.
    fn rebuild_initial_state(&mut self) {
        let p = &mut self.particles;
        let rho0 = self.params.rho0;
        self.params.mass = rho0 * self.spacing * self.spacing * self.spacing;
        let g = self.params.gravity.length();
        let b = self.params.stiffness();
        let depth = &self.initial_depth;
        p.rho[..p.n_active]
            .par_iter_mut()
            .zip(p.id[..p.n_active].par_iter())
            .with_min_len(4096)
            .for_each(|(r, &id)| {
                *r = build::hydrostatic_density(depth[id as usize], rho0, g, b);
            });
        let off = p.wall_offset();
        p.rho[off..].iter_mut().for_each(|r| *r = rho0);
        p.pressure.iter_mut().for_each(|x| *x = 0.0);
        self.prime();
    }

    /// Sort the walls into the cells (once per grid shape: walls do not move).
    fn bin_walls(&mut self) {
        let p = &mut self.particles;
        let off = p.n_fluid;
        let perm = &mut self.scratch.perm;
        self.search.grid.sort_static(&p.pos[off..], perm);
        permute(&mut p.pos[off..], perm, &mut self.scratch.v3);
        permute(&mut p.rho[off..], perm, &mut self.scratch.f);
        permute(&mut p.pressure[off..], perm, &mut self.scratch.f);
    }

    /// Advance one step. On a blow-up the state is left as it was found to be broken.
    pub fn step(&mut self) -> Result<(), BlowUp> {
        if self.step == 0 {
            self.initial_depth = Vec::new(); // only a change before the first step uses it
        }
        // The cost of keeping the workers warm (starting and ending the step's scope) is
        // timed too: as moving at the start and as stats at the end.
        let t0 = Instant::now();
        let (verdict, [t1, t2, t3, t4, t5], half) = par::with_warm_workers(|| self.step_phases());
        let t6 = Instant::now();
        // The first half of a split density update is a pair pass: timed as force-density.
        let half = half.as_secs_f64();
        self.phases = PhaseTimes::from_fn(|ph| match ph {
            Phase::Moving => (t1 - t0 + (t5 - t4)).as_secs_f64() - half,
            Phase::Collecting => (t2 - t1).as_secs_f64(),
            Phase::Neighbors => (t3 - t2).as_secs_f64(),
            Phase::ForceDensity => (t4 - t3).as_secs_f64() + half,
            Phase::Stats => (t6 - t5).as_secs_f64(),
        });
        self.totals += self.phases;
        verdict
    }

    /// The five phases; returns the verdict, the instants that end moving's first half,
    /// collecting, neighbors, force-density and moving's second half, and the time of the
    /// density half-step inside moving's first half.
    fn step_phases(&mut self) -> (Result<(), BlowUp>, [Instant; 5], std::time::Duration) {
        let dt = self.dt;
        let mut half = std::time::Duration::ZERO;
        if self.split_density() {
            self.kick(dt);
            let t = Instant::now();
            self.density_half_step(dt);
            half = t.elapsed();
            self.drift(dt, false);
        } else {
            self.drift(dt, true);
        }
        let t1 = Instant::now();
        // Kept lists index the points as they were binned at the last build: collecting
        // (which reorders them) runs only before a build.
        let keep = self.search.may_keep(&self.particles.pos, self.layout());
        if !keep {
            self.collect();
        }
        let t2 = Instant::now();
        if !(keep && self.refresh_neighbors()) {
            if keep {
                self.collect(); // a knn re-selection failed its check: build after all
            }
            self.find_neighbors();
        }
        let t3 = Instant::now();
        self.force_density(dt);
        let t4 = Instant::now();
        self.kick(dt);
        self.time += dt as f64;
        self.step += 1;
        let next = self.next_dt();
        let t5 = Instant::now();
        let full = !self.skips.lazy_stats;
        let (mut st, worst) = self.compute_stats(full);
        st.dt = dt;
        self.stats = st;
        self.stats_stale = !full;
        let verdict = self.check(&worst, next);
        self.dt = next;
        (verdict, [t1, t2, t3, t4, t5], half)
    }

    /// Whether the density is advanced in two halves (see [`crate::sph::DensityUpdate`]).
    fn split_density(&self) -> bool {
        self.params.density == DensityMode::Continuity
            && self.params.density_update == DensityUpdate::Split
    }

    /// The first half of a split density update: `ρ += ½dt·D(x^n, v^½)` over the lists and
    /// the packed positions of the last force pass (still those of x^n: nothing has moved or
    /// been reordered since), its kernel gradients reused when they are still valid.
    fn density_half_step(&mut self, dt: f32) {
        let gradh = self.grad_h_on();
        let p = &mut self.particles;
        let params = &self.params;
        let search = &self.search;
        let (lists, uniform) = pair_setup(search);
        let s = &mut self.scratch;
        let cached = s.cache_valid;
        with_pair_kernel!(params.kernel, uniform, |k| {
            advance_continuity(k, params, p, lists, s, 0.5 * dt, cached)
        });
        if gradh {
            grad_h_density(params, p, search, &mut s.grad_h, 0.5 * dt);
        }
    }

    /// Whether the grad-h terms apply: asked for, and the cut-off follows the N-th
    /// neighbour (knn).
    fn grad_h_on(&self) -> bool {
        self.params.grad_h && self.search.settings.method == Method::Knn
    }

    /// moving (first half): kick velocities by dt/2 (unless `kick` is false: the split
    /// density update kicks first), drift positions by dt, and classify particles against
    /// the tank.
    fn drift(&mut self, dt: f32, kick: bool) {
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
            .zip(self.scratch.moves.par_iter_mut())
            .for_each(|((((x, v), a), exited), counts)| {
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
                            // A leak: count it and take the particle out of the domain.
                            counts.leaked += 1;
                            x[k] = Vec3A::splat(f32::INFINITY);
                        }
                    }
                }
            });
        for c in &self.scratch.moves {
            self.escaped += c.leaked;
            self.over_top += c.over_top;
            for o in 0..MAX_OPENINGS {
                self.outflow[o] += c.exited[o];
            }
        }
    }

    /// moving (second half): kick velocities by dt/2 with the new forces.
    fn kick(&mut self, dt: f32) {
        let p = &mut self.particles;
        let n = p.n_active;
        let half = 0.5 * dt;
        p.vel[..n]
            .par_iter_mut()
            .zip(p.acc[..n].par_iter())
            .with_min_len(4096)
            .for_each(|(v, a)| *v += *a * half);
    }

    /// collecting: bin the fluid into cells and reorder it in memory by cell; particles
    /// outside the domain fall to the end and are retired.
    fn collect(&mut self) {
        let p = &mut self.particles;
        let n = p.n_active;
        let s = &mut self.scratch;
        if !self.skips.static_walls {
            // The reference without the skip: walls re-sorted with the fluid every step.
            let off = p.n_fluid;
            self.search.grid.sort_static(&p.pos[off..], &mut s.perm);
            permute(&mut p.pos[off..], &s.perm, &mut s.v3);
            permute(&mut p.rho[off..], &s.perm, &mut s.f);
            permute(&mut p.pressure[off..], &s.perm, &mut s.f);
        }
        let inside = if self.skips.retire {
            self.search.grid.sort_dynamic(&p.pos[..n], &mut s.perm)
        } else {
            self.search
                .grid
                .sort_dynamic_keep_outside(&p.pos[..n], &mut s.perm)
        };
        let perm = &s.perm;
        permute(&mut p.pos[..n], perm, &mut s.v3);
        permute(&mut p.vel[..n], perm, &mut s.v3);
        permute(&mut p.acc[..n], perm, &mut s.v3);
        permute(&mut p.rho[..n], perm, &mut s.f);
        permute(&mut p.drho[..n], perm, &mut s.f);
        permute(&mut p.id[..n], perm, &mut s.u);
        if self.geometry.tracks_exits() || !self.skips.exits_only_when_needed {
            permute(&mut p.exited[..n], perm, &mut s.b);
        }
        let gone = n - inside;
        // Leaked particles were already counted as escaped; the rest left the domain.
        let leaked_now: usize = s.moves.iter().map(|c| c.leaked).sum();
        self.retired += gone.saturating_sub(leaked_now);
        s.moves.iter_mut().for_each(|c| c.leaked = 0);
        p.n_active = inside;
    }

    /// The search's view of the particles: active fluid, then walls.
    fn layout(&self) -> Layout {
        let p = &self.particles;
        Layout {
            n_dynamic: p.n_active,
            static_offset: p.n_fluid,
            n_static: p.n_wall,
        }
    }

    /// neighbors: the neighbour lists of the active fluid and of the walls near it.
    fn find_neighbors(&mut self) {
        let layout = self.layout();
        let p = &mut self.particles;
        self.search.skip_far_cells = self.skips.far_cells;
        self.search.find(&p.pos, layout, &mut p.cutoff);
    }

    /// neighbors with kept lists: filter (rcut) or re-select from (knn) the candidates of
    /// the last build; false when a build is needed after all.
    fn refresh_neighbors(&mut self) -> bool {
        let layout = self.layout();
        let p = &mut self.particles;
        self.search.refresh(&p.pos, layout, &mut p.cutoff)
    }

    /// force-density: densities (summation, or the continuity equation advanced by `dt`
    /// at the new positions with the half-step velocities), pressures, wall pressures,
    /// accelerations.
    fn force_density(&mut self, dt: f32) {
        // The split update did the first half before the drift.
        let rho_step = if self.split_density() { 0.5 * dt } else { dt };
        let gradh = self.grad_h_on();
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
            match params.density {
                DensityMode::Summation => forces::summation_density(
                    k,
                    params.kernel,
                    params.mass,
                    &s.packed.xr,
                    forces::Support {
                        cutoff: &p.cutoff,
                        lists,
                    },
                    &mut s.cache,
                    &mut p.rho[..n],
                ),
                DensityMode::Continuity => {
                    advance_continuity(k, params, p, lists, s, rho_step, false)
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
                &p.rho[..n],
                &p.vel[..n],
                &mut p.pressure[..n],
                &mut s.packed.vp[..n],
            );
            let fields = fields(p);
            boundary::wall_pressure(k, params, fields, &search.wall_lists, walls, &mut s.walls);
            {
                let free_slip = params.slip == Slip::Free;
                let (tmin, tmax) = (self.geometry.tank_min, self.geometry.tank_max);
                let pressure = par::DisjointSlots::new(&mut p.pressure);
                let rho = par::DisjointSlots::new(&mut p.rho);
                let xr = par::DisjointSlots::new(&mut s.packed.xr);
                let vp = par::DisjointSlots::new(&mut s.packed.vp);
                walls
                    .par_iter()
                    .zip(s.walls.par_iter())
                    .with_min_len(1024)
                    .for_each(|(&w, ws)| {
                        let (pw, rw) = (ws.pressure, ws.density);
                        let w = w as usize;
                        // Free slip: the artificial viscosity mirrors the fluid velocity in
                        // the wall's inward normal, towards the nearest point of the tank.
                        let v = if free_slip {
                            let x = p.pos[w];
                            (x.clamp(tmin, tmax) - x).normalize_or_zero()
                        } else {
                            ws.velocity
                        };
                        // SAFETY: the wall rows are distinct, and the fluid's slots
                        // (below them) are not touched here.
                        unsafe {
                            pressure.set(w, pw);
                            rho.set(w, rw);
                            xr.set(w, p.pos[w].extend(rw));
                            vp.set(w, v.extend(pw / (rw * rw)));
                        }
                    });
            }
            forces::fluid_forces(
                k,
                params,
                &s.packed,
                forces::Support {
                    cutoff: &p.cutoff,
                    lists,
                },
                &s.cache,
                &mut p.acc[..n],
                &mut s.bounds,
            )
        });
        if gradh {
            // Field by field: `acc` is written while the others are read.
            let fields = forces::Fields {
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

    fn next_dt(&self) -> f32 {
        if let Some(dt) = self.params.fixed_dt {
            return dt;
        }
        let mut b = self.bounds;
        if !b.min_h.is_finite() {
            b.min_h = 0.5 * self.search.settings.static_cutoff(self.particle_volume());
        }
        timestep::adaptive_dt(
            b,
            self.params.speed_of_sound,
            self.params.viscosity,
            self.params.cfl,
        )
    }

    fn compute_stats(&mut self, full: bool) -> (StepStats, stats::Worst) {
        let (mut st, worst) = stats::compute(
            full,
            &self.particles,
            &self.search,
            &self.params,
            &mut self.scratch.stats,
        );
        st.step = self.step;
        st.time = self.time;
        st.dt = self.dt;
        st.retired = self.retired;
        st.escaped = self.escaped;
        (st, worst)
    }

    fn check(&self, w: &stats::Worst, next_dt: f32) -> Result<(), BlowUp> {
        let p = &self.particles;
        let blow = |i: Option<usize>, quantity: &str, value: f64, limit: f64, cause: &str| BlowUp {
            step: self.step,
            time: self.time,
            particle: i.map(|i| p.id[i]),
            quantity: quantity.to_string(),
            value,
            limit,
            cause: cause.to_string(),
        };
        if let Some(i) = w.non_finite {
            let q = if !p.pos[i].is_finite() {
                "position"
            } else if !p.vel[i].is_finite() {
                "velocity"
            } else {
                "density"
            };
            return Err(blow(
                Some(i),
                &format!("non-finite {q}"),
                f64::NAN,
                0.0,
                "the time step is too large for the forces (lower time.cfl) or the speed of sound too low",
            ));
        }
        if w.fastest.1 > self.limits.max_speed {
            return Err(blow(
                Some(w.fastest.0),
                "speed (m/s)",
                w.fastest.1 as f64,
                self.limits.max_speed as f64,
                "an unstable step: lower time.cfl, or raise fluid.speed_of_sound or fluid.alpha",
            ));
        }
        if w.densest.1 > self.limits.max_density_deviation {
            return Err(blow(
                Some(w.densest.0),
                "|density/rho0 - 1|",
                w.densest.1 as f64,
                self.limits.max_density_deviation as f64,
                "compression beyond weak compressibility: raise fluid.speed_of_sound or lower time.cfl",
            ));
        }
        if !(next_dt.is_finite() && next_dt >= self.limits.min_dt) {
            return Err(blow(
                None,
                "time step (s)",
                next_dt as f64,
                self.limits.min_dt as f64,
                "accelerations are running away (the time step collapsed); lower time.cfl",
            ));
        }
        Ok(())
    }

    /// Evaluate the scenario's probes at the current state (time counted under `stats`).
    pub fn evaluate_probes(&mut self) -> Vec<f64> {
        // On kept lists the cells hold the points as they were at the last build: a point
        // within the cut-off now was within it plus its displacement then.
        let max_cutoff = self.stats().cutoff_max + self.search.verlet.moved;
        let t = Instant::now();
        let input = probes::ProbeInput {
            particles: &self.particles,
            grid: &self.search.grid,
            spacing: self.spacing,
            floor: self.geometry.tank_min.z,
            domain: (self.geometry.domain_lo, self.geometry.domain_hi),
            kernel: self.params.kernel,
            max_cutoff,
            gravity: self.params.gravity,
            outflow: self.outflow.iter().sum(),
        };
        let v = self.probes.evaluate(&input).to_vec();
        let e = t.elapsed().as_secs_f64();
        self.phases[Phase::Stats] += e;
        self.totals[Phase::Stats] += e;
        v
    }

    /// Total linear momentum of the active fluid (kg·m/s), summed in f64.
    pub fn momentum(&self) -> glam::DVec3 {
        let m = self.params.mass as f64;
        self.particles.vel[..self.particles.n_active]
            .iter()
            .fold(glam::DVec3::ZERO, |acc, v| {
                acc + m * glam::DVec3::new(v.x as f64, v.y as f64, v.z as f64)
            })
    }

    /// Bytes held by the solver's arrays (particles, lists, grid).
    pub fn memory_bytes(&self) -> usize {
        self.particles.bytes()
            + self.search.interactions.bytes()
            + self.search.walls.bytes()
            + self.search.wall_lists.bytes()
            + self.search.directed.bytes()
            + self.search.filter.bytes()
            + self.search.scratch_bytes()
            + self.scratch.cache.bytes()
            + self.scratch.packed.bytes()
    }
}

/// The partner lists of a pass, and the constant cut-off when the method has one (the pair
/// kernel is then the plain one).
fn pair_setup(search: &NeighborSearch) -> (forces::Partners<'_>, Option<f32>) {
    let lists = forces::Partners {
        fluid: &search.interactions,
        walls: &search.walls,
    };
    let uniform = (search.settings.method == Method::Rcut).then_some(search.settings.rcut);
    (lists, uniform)
}

/// The particle fields the pair passes read.
fn fields(p: &Particles) -> forces::Fields<'_> {
    forces::Fields {
        pos: &p.pos,
        vel: &p.vel,
        rho: &p.rho,
        pressure: &p.pressure,
        cutoff: &p.cutoff,
    }
}

/// The grad-h terms' geometry and density rate; with continuity density, `ρ += step·rate`
/// (summation density already follows the cut-offs).
fn grad_h_density(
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
        p.rho[..n]
            .par_iter_mut()
            .zip(g.drho[..n].par_iter())
            .with_min_len(4096)
            .for_each(|(r, d)| *r += *d * step);
    }
}

/// The continuity equation's rate into `drho` and `ρ += step·dρ/dt` over the lists and the
/// packed positions (`cached`: the kernel gradients of the last pass are reused).
fn advance_continuity<P: forces::PairKernel>(
    k: P,
    params: &SphParams,
    p: &mut Particles,
    lists: forces::Partners<'_>,
    s: &mut Scratch,
    step: f32,
    cached: bool,
) {
    let n = p.n_active;
    forces::continuity_rate(
        k,
        params,
        forces::Continuity {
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

/// Reorder `data` so that slot `k` receives `data[perm[k]]`.
fn permute<T: Copy + Send + Sync>(data: &mut [T], perm: &[u32], scratch: &mut Vec<T>) {
    debug_assert_eq!(data.len(), perm.len());
    scratch.clear();
    // Blocks of 4096 at least: smaller tasks cost more to hand out than they save.
    scratch.par_extend(
        perm.par_iter()
            .with_min_len(4096)
            .map(|&k| data[k as usize]),
    );
    // The copy back in parallel too: it moves as many bytes as the gather.
    data.par_chunks_mut(1 << 14)
        .zip(scratch.par_chunks(1 << 14))
        .for_each(|(d, s)| d.copy_from_slice(s));
}
