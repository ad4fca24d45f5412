//! The solver loop: one step is the paper's five timed phases, `moving`, `collecting`,
//! `neighbors`, `force-density` and `stats`. The solver owns its state and every buffer;
//! loggers and user interfaces observe it between steps and never reach inside a step.
//!
//! This file holds the state, its set-up and the step that runs the phases in order; each
//! phase is a file of its own: `moving.rs`, `collecting.rs`, `neighbors.rs`,
//! `force_density.rs` and `checks.rs` (the `stats` phase: next time step, statistics,
//! blow-up checks).
use serde::{Deserialize, Serialize};

pub(crate) mod blowup;
mod checks;
mod collecting;
mod force_density;
pub(crate) mod geometry;
mod moving;
mod neighbors;
pub(crate) mod params;
pub(crate) mod phases;
pub(crate) mod probes;
pub(crate) mod setup;
pub(crate) mod skips;
pub(crate) mod solid;
pub(crate) mod state;
pub mod stats;

pub use blowup::{BlowUp, Limits};
pub use geometry::{Geometry, MAX_OPENINGS, Opening, Wall, Where};
pub use phases::{PHASE_NAMES, Phase, PhaseTimes};
pub use probes::{Axis, Probe};
pub use setup::{FluidStart, Setup};
pub use skips::Skips;
pub use solid::{Solid, Triangle};
pub use state::Particles;
pub use stats::StepStats;

use crate::neighbors::{Layout, Method, NeighborSearch, NeighborSettings};
use crate::par;
use crate::sph::timestep::{self, StepBounds};
use crate::sph::{
    DensityMode, DensityUpdate, PairLoops, Shifting, Slip, SphParams, boundary, forces, grad_h,
    lind2012, pair, springel2002,
};
use crate::with_pair_kernel;
use glam::Vec3A;
use rayon::prelude::*;
use std::time::Instant;

use crate::neighbors::lists::CHUNK_ROWS;

/// How many leaks [`Solver::leaks`] keeps.
pub const MAX_LEAKS: usize = 100;

/// A fluid particle that went through a wall: when, which, and its state on the way out.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Leak {
    /// Simulated time at the end of the step it crossed in (s).
    pub time: f64,
    /// The particle's identity.
    pub id: u32,
    /// Its position past the wall's first layer of particles (m).
    pub pos: [f32; 3],
    /// Its velocity (m/s).
    pub vel: [f32; 3],
    /// Its acceleration from the last force pass, which kicked it in this step (m/s²).
    pub acc: [f32; 3],
    /// Its pressure from that force pass (Pa).
    pub pressure: f32,
}

/// `Particles::exited` marker of a particle that went over the top of the walls.
pub const OVER_TOP: u8 = u8::MAX;

/// Per-chunk counts of the moving phase.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
struct MoveCounts {
    leaked: usize,
    /// The first particle of the chunk that leaked in this step: id, position, velocity,
    /// acceleration and pressure.
    first_leak: Option<(u32, Vec3A, Vec3A, Vec3A, f32)>,
    over_top: usize,
    exited: [usize; MAX_OPENINGS],
}

/// Reusable buffers, so a warmed-up step allocates nothing.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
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
    cache: pair::PairCache,
    /// `cache` holds the kernel gradients of the current lists, positions, cut-offs and kernel.
    cache_valid: bool,
    packed: pair::Packed,
    grad_h: grad_h::GradH,
    shift: Vec<Vec3A>,
    /// knn_smooth: Ω_i of [`springel2002`].
    omega: Vec<f32>,
    /// knn_smooth: the symmetrised summation density, a by-product of filling `cache`.
    rho_sym: Vec<f32>,
    /// No-slip walls with laminar viscosity: each wall particle's velocity `2v_wall − ṽ`,
    /// indexed like the particles (remade by every force pass, so not checkpointed).
    #[serde(skip)]
    wall_vel: Vec<Vec3A>,
}

/// A weakly compressible SPH solver with a switchable neighbour search.
#[derive(Clone, Debug, Serialize, Deserialize)]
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
    /// Where and when the first [`MAX_LEAKS`] leaks happened (at most one per chunk of
    /// particles and step is recorded; `escaped` counts them all).
    pub leaks: Vec<Leak>,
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
    /// The implementation of the pair loops: the CPU's fastest unless set (not saved in a
    /// checkpoint: a resumed run detects its own CPU).
    #[serde(skip)]
    pair_loops: PairLoops,
    /// Probes of the scenario.
    pub probes: probes::Probes,
    /// knn_smooth: what the last h–ρ iteration reported.
    pub smooth_report: springel2002::SolveReport,
    /// knn_smooth: the reports of every h–ρ iteration of the run added up.
    pub smooth_totals: springel2002::SolveReport,
}

impl Solver {
    /// Build a solver from its set-up: particles, tank, physics, search settings, probes.
    pub fn new(setup: Setup) -> Solver {
        let Setup {
            fluid,
            wall_pos,
            wall_normal,
            fluid_height,
            geometry,
            params,
            settings,
            probes,
        } = setup;
        let spacing = geometry.spacing;
        let nf = fluid.pos.len();
        let nw = wall_pos.len();
        assert_eq!(wall_normal.len(), nw, "one normal per wall particle");
        let n = nf + nw;
        let volume = spacing * spacing * spacing;
        let mut particles = Particles {
            pos: fluid.pos.iter().chain(&wall_pos).copied().collect(),
            vel: fluid
                .vel
                .iter()
                .copied()
                .chain(std::iter::repeat_n(Vec3A::ZERO, nw))
                .collect(),
            rho: fluid
                .rho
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
            wall_normal,
            n_fluid: nf,
            n_active: nf,
            n_wall: nw,
        };
        particles.pos.shrink_to_fit();
        let mut search =
            NeighborSearch::new(settings, geometry.domain_lo, geometry.domain_hi, volume);
        // Of the solver only the grad-h terms read the N-nearest lists' entries.
        search.keep_directed = params.grad_h;
        let g = params.gravity.length();
        let v_ref = 2.0 * (g * fluid_height).sqrt();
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
            fluid_height,
            retired: 0,
            escaped: 0,
            leaks: Vec::with_capacity(MAX_LEAKS),
            outflow: [0; MAX_OPENINGS],
            over_top: 0,
            initial_dt: 0.0,
            initial_depth: fluid.depth,
            bounds: StepBounds::empty(),
            scratch: Scratch::default(),
            pair_loops: PairLoops::detect(),
            probes: probes::Probes::new(probes),
            smooth_report: springel2002::SolveReport::default(),
            smooth_totals: springel2002::SolveReport::default(),
        };
        solver.probes.place(&solver.geometry, solver.spacing);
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
        // The next step starts from the lists, cut-offs and forces of x^n (its first kick,
        // the split update's first half): make them the new method's now, as a run with
        // these settings from the start has them.
        self.collect();
        self.find_neighbors();
        self.force_density(0.0);
    }

    /// Keep the entries of knn's N-nearest lists (`search.directed`) from now on, for a
    /// reader outside the solver (a comparison with brute force); the solver itself keeps them
    /// only for the grad-h terms. The current state's lists are found again, the same lists.
    pub fn keep_nearest_lists(&mut self) {
        if !self.search.keep_directed {
            self.search.keep_directed = true;
            self.collect();
            self.find_neighbors();
        }
    }

    /// Change the physical constants; takes effect at the next step. Before the first step a
    /// change of the rest density, the speed of sound or gravity rebuilds the initial state
    /// (particle mass, hydrostatic densities, the first forces and time step), so that a run
    /// always starts in the equilibrium of the constants it runs with.
    pub fn set_params(&mut self, params: SphParams) {
        let old = self.params;
        self.params = params;
        if params.grad_h && !self.search.keep_directed && self.grad_h_on() {
            // The grad-h terms read the N-nearest lists, which the last search did not keep:
            // search again and take the forces of x^n with them, as `set_neighbors` does.
            self.search.keep_directed = true;
            self.collect();
            self.find_neighbors();
            self.force_density(0.0);
        }
        self.search.keep_directed = params.grad_h;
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
                *r = crate::sph::eos::hydrostatic_density(depth[id as usize], rho0, g, b);
            });
        let off = p.wall_offset();
        p.rho[off..].iter_mut().for_each(|r| *r = rho0);
        p.pressure.iter_mut().for_each(|x| *x = 0.0);
        self.prime();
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
        if self.params.shifting == Shifting::Lind2012 {
            self.shift(dt);
        }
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

    /// The implementation of the pair loops that runs.
    pub fn pair_loops(&self) -> PairLoops {
        self.pair_loops
    }

    /// Choose the implementation of the pair loops; one this CPU cannot run is refused
    /// (returns false, and the current one stays).
    pub fn set_pair_loops(&mut self, loops: PairLoops) -> bool {
        if loops.supported() && loops != self.pair_loops {
            self.pair_loops = loops;
            // The new loops may keep the kernel gradients where the old ones did not.
            self.scratch.cache_valid = false;
        }
        loops.supported()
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

    /// Bytes held by the solver's arrays (particles, lists, grid): the sum of
    /// [`Solver::memory_parts`].
    pub fn memory_bytes(&self) -> usize {
        self.memory_parts().iter().map(|(_, b)| b).sum()
    }

    /// [`Solver::memory_bytes`] part by part (capacities), named for reports.
    pub fn memory_parts(&self) -> [(&'static str, usize); 10] {
        let s = &self.search;
        [
            ("particles", self.particles.bytes()),
            ("fluid partners and candidates", s.interactions.bytes()),
            ("wall partners and candidates", s.walls.bytes()),
            ("walls' fluid lists", s.wall_lists.bytes()),
            ("knn N nearest", s.directed.bytes()),
            ("filter coordinates", s.filter.bytes()),
            ("kept lists' anchors and reach", s.verlet.bytes()),
            ("grid", s.scratch_bytes() - s.verlet.bytes()),
            ("pair cache", self.scratch.cache.bytes()),
            ("packed fields", self.scratch.packed.bytes()),
        ]
    }
}
