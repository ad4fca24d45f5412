//! The "force-density" phase: densities (summation or continuity), the momentum equation
//! with a symmetric pressure gradient and viscosity, and δ-SPH density diffusion
//! ([`super::diffusion`]).
//!
//! With per-particle cut-off radii (`knn`) the kernel and its gradient are symmetrised,
//! `W_ij = (W(r_ij, rcut_i) + W(r_ij, rcut_j))/2` (paper eq. 1), so that `∇_i W_ij = −∇_j W_ji`
//! and every pair exerts equal and opposite forces.
//!
//! Each pass takes a [`PairLoops`]: its scalar loops here are the reference, the others run the
//! same pair terms over tiles of 16 partners ([`super::tiles`]).
use super::diffusion::{self, DensityDiffusion, Diffusion};
use super::kernel::KernelKind;
use super::pair::{
    self, Continuity, Packed, PairCache, PairKernel, Partners, Support, self_weight, xyz,
};
use super::tiles::{self, PairLoops};
use super::timestep::StepBounds;
use super::{Scheme, Slip, SphParams, eos};
use crate::neighbors::lists::{CHUNK_ROWS, par_rows};
use glam::{Vec3A, Vec4};
use rayon::prelude::*;

/// `f(i, fluid gradients, wall gradients, out)` over the fluid rows in parallel, each row
/// with its slices of the pair cache.
fn pair_rows<F>(lists: Partners<'_>, cache: &mut PairCache, out: &mut [f32], f: &F)
where
    F: Fn(usize, &mut [f32], &mut [f32], &mut f32) + Sync,
{
    par_rows(
        lists.fluid,
        lists.walls,
        &mut cache.fluid,
        &mut cache.walls,
        out,
        f,
    );
}

/// [`pair_rows`] when the passes keep the gradients (`cache` sized for the lists), or else
/// each row with empty slices (`cache` released).
fn rows_with_cache<P: PairKernel, F>(
    loops: PairLoops,
    lists: Partners<'_>,
    cache: &mut PairCache,
    out: &mut [f32],
    f: &F,
) where
    F: Fn(usize, &mut [f32], &mut [f32], &mut f32) + Sync,
{
    if PairCache::kept::<P>(loops) {
        cache.fit(lists);
        pair_rows(lists, cache, out, f);
    } else {
        cache.release();
        out.par_iter_mut()
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, o)| f(i, &mut [], &mut [], o));
    }
}

/// Kernel-summation density of the fluid rows `0..rho.len()`; also fills `cache`.
/// `xr` must hold the positions.
#[allow(clippy::too_many_arguments)]
pub(crate) fn summation_density<P: PairKernel>(
    loops: PairLoops,
    k: P,
    kind: KernelKind,
    mass: f32,
    xr: &[Vec4],
    support: Support<'_>,
    cache: &mut PairCache,
    rho: &mut [f32],
) {
    let Support { cutoff, lists } = support;
    if loops != PairLoops::Scalar {
        let pass = tiles::Summation {
            k,
            kind,
            mass,
            xr,
            support,
        };
        let row = |i: usize, gf: &mut [f32], gw: &mut [f32], out: &mut f32| {
            *out = tiles::run(loops, &pass, i, gf, gw);
        };
        rows_with_cache::<P, _>(loops, lists, cache, rho, &row);
        return;
    }
    cache.fit(lists);
    let row = |i: usize, gf: &mut [f32], gw: &mut [f32], out: &mut f32| {
        let (xi, ci) = (xyz(xr[i]), cutoff[i]);
        let mut sum = self_weight(kind, ci);
        for (list, g) in [(lists.fluid, gf), (lists.walls, gw)] {
            for (&j, g) in list.row(i).iter().zip(g.iter_mut()) {
                let j = j as usize;
                let r = (xi - xyz(xr[j])).length();
                let (w, dw) = k.w_dw(r, ci, cutoff[j]);
                sum += w;
                *g = if r > 0.0 { dw / r } else { 0.0 };
            }
        }
        *out = mass * sum;
    };
    pair_rows(lists, cache, rho, &row);
}

/// Pressures of the fluid from the equation of state, and `vp` packed for the force pass:
/// `(v, p/ρ²)`, or `(v, p/(Ωρ²))` with the grad-h factors `omega` of
/// [`super::springel2002`]. `summation`: the pressure is that of `max(ρ, ρ0)`, so that the
/// deficient sums at a free surface do not pull particles together.
pub(crate) fn fluid_pressure(
    p: &SphParams,
    summation: bool,
    omega: Option<&[f32]>,
    rho: &[f32],
    vel: &[Vec3A],
    pressure: &mut [f32],
    vp: &mut [Vec4],
) {
    let b = p.stiffness();
    let clamp = summation;
    pressure
        .par_iter_mut()
        .zip(vp.par_iter_mut())
        .enumerate()
        .with_min_len(4096)
        .for_each(|(i, (pr, o))| {
            let r = rho[i];
            let re = if clamp { r.max(p.rho0) } else { r };
            *pr = eos::pressure(re, p.rho0, b);
            let om = omega.map_or(1.0, |o| o[i]);
            *o = vel[i].extend(*pr / (om * r * r));
        });
}

/// [`density_rate`] with the density-diffusion form of `p`; `grad` is scratch for the
/// renormalised gradients of [`diffusion::antuono2010`].
///
/// With `cached` the kernel gradients are read from `cache` (filled by the last pass over the
/// same lists and positions) instead of evaluated and stored.
#[allow(clippy::too_many_arguments)]
pub(crate) fn continuity_rate<P: PairKernel>(
    loops: PairLoops,
    k: P,
    p: &SphParams,
    c: Continuity<'_>,
    cache: &mut PairCache,
    grad: &mut Vec<Vec3A>,
    drho: &mut [f32],
    cached: bool,
) {
    #[allow(clippy::too_many_arguments)]
    fn rate<P: PairKernel, D: Diffusion>(
        loops: PairLoops,
        k: P,
        d: D,
        p: &SphParams,
        c: Continuity<'_>,
        cache: &mut PairCache,
        drho: &mut [f32],
        cached: bool,
    ) {
        if cached {
            density_rate::<P, D, true>(loops, k, d, p, c, cache, drho)
        } else {
            density_rate::<P, D, false>(loops, k, d, p, c, cache, drho)
        }
    }
    if p.scheme == Scheme::Zhang2017 {
        let form = super::zhang2017::Zhang2017 {
            rho0: p.rho0,
            stiffness: p.stiffness(),
            inv_impedance: 1.0 / (p.rho0 * p.speed_of_sound),
            gravity: p.gravity,
        };
        return rate(loops, k, form, p, c, cache, drho, cached);
    }
    match p.diffusion {
        DensityDiffusion::None => rate(loops, k, diffusion::Off, p, c, cache, drho, cached),
        DensityDiffusion::Molteni => rate(
            loops,
            k,
            diffusion::molteni2009::Molteni2009,
            p,
            c,
            cache,
            drho,
            cached,
        ),
        DensityDiffusion::Antuono => {
            grad.resize(drho.len(), Vec3A::ZERO);
            diffusion::antuono2010::renormalised_gradient(
                k,
                p.mass,
                c.xr,
                c.cutoff,
                c.lists.fluid,
                &mut grad[..],
            );
            let form = diffusion::antuono2010::Antuono2010 { grad: &grad[..] };
            rate(loops, k, form, p, c, cache, drho, cached)
        }
        DensityDiffusion::Fourtakas => {
            let form = diffusion::fourtakas2019::Fourtakas2019 {
                rho0: p.rho0,
                inv_c0_sq: 1.0 / (p.speed_of_sound * p.speed_of_sound),
                gravity: p.gravity,
            };
            rate(loops, k, form, p, c, cache, drho, cached)
        }
    }
}

/// Continuity-equation density rate of the fluid rows `0..drho.len()`, with the δ-SPH
/// density diffusion of form `D` (see [`super::diffusion`]):
/// `dρ_i/dt = Σ m_j v_ij·∇W_ij + δ h c Σ ψ_ij (x_ji·∇W_ij)/r² · m_j/ρ_j`.
/// Fills `cache` with the kernel gradient factors (reads them from it when `CACHED`); `xr`
/// must hold positions and densities.
///
/// The solver evaluates it with the half-step velocities and advances ρ with the positions
/// (not with the velocities), which keeps the ρ–v acoustic coupling symplectic; kicking ρ
/// together with v would integrate it by forward Euler and let surface particles blow up
/// within a few hundred steps (see [`super::DensityUpdate`]).
pub(crate) fn density_rate<P: PairKernel, D: Diffusion, const CACHED: bool>(
    loops: PairLoops,
    k: P,
    diffusion: D,
    p: &SphParams,
    c: Continuity<'_>,
    cache: &mut PairCache,
    drho: &mut [f32],
) {
    let Continuity {
        xr,
        vel,
        cutoff,
        lists,
    } = c;
    let m = p.mass;
    let dc = p.delta * p.speed_of_sound;
    if loops != PairLoops::Scalar {
        let pass = tiles::DensityRate::<P, D, CACHED> {
            k,
            diffusion,
            mass: m,
            dc,
            c,
        };
        let row = |i: usize, gf: &mut [f32], gw: &mut [f32], out: &mut f32| {
            *out = tiles::run(loops, &pass, i, gf, gw);
        };
        if CACHED && P::KEEPS_GRADIENTS {
            pair_rows(lists, cache, drho, &row); // read, sized by the pass that filled it
        } else {
            rows_with_cache::<P, _>(loops, lists, cache, drho, &row);
        }
        return;
    }
    if !CACHED {
        cache.fit(lists);
    }
    let row = |i: usize, gf: &mut [f32], gw: &mut [f32], out: &mut f32| {
        let (a, vi, ci) = (xr[i], vel[i], cutoff[i]);
        let (xi, rhoi) = (xyz(a), a.w);
        let drow = diffusion.row(i, rhoi);
        let mut d = 0.0_f32;
        for (wall, list, g) in [(false, lists.fluid, gf), (true, lists.walls, gw)] {
            let diffuse = D::ON && (!wall || D::WALLS);
            for (&j, g) in list.row(i).iter().zip(g.iter_mut()) {
                let j = j as usize;
                let b = xr[j];
                let rij = xi - xyz(b);
                let gij = if CACHED {
                    *g // zero for coincident points
                } else {
                    let r2 = rij.length_squared();
                    if r2 <= 0.0 {
                        *g = 0.0; // coincident points: no well-defined gradient
                        continue;
                    }
                    let r = r2.sqrt();
                    let gij = k.dw(r, ci, cutoff[j]) / r;
                    *g = gij;
                    gij
                };
                // v_ij·∇W_ij with ∇W_ij = rij·g.
                d += pair::continuity(m, (vi - vel[j]).dot(rij), gij);
                if diffuse {
                    let h = k.h(ci, || cutoff[j]);
                    d += diffusion.term(drow, i, j, rhoi, b.w, -rij, gij, h, dc, m);
                }
            }
        }
        *out = d;
    };
    pair_rows(lists, cache, drho, &row);
}

/// Accelerations of the fluid rows `0..acc.len()`: symmetric pressure gradient, Monaghan
/// artificial viscosity (or the Riemann solver's pressure jump), laminar viscosity and
/// gravity, from the packed fields and the kernel gradients of `cache`. Returns the bounds
/// that set the next time step. `bounds` is per-chunk scratch kept by the caller.
///
/// A wall partner's `vp` holds its inward unit normal n (and `p/ρ²`): the dissipative terms
/// see it move as i's mirror image in n, so only the approach along n is relative, whatever
/// the slip condition (a numerical dissipation has no business braking a flow along a wall).
/// With the Riemann scheme the wall's pressure jump is taken along n with the wall's velocity,
/// `ΔU = 2(v_i − v_wall)·n`, and acts along n, as SPHinXsys solves its wall contacts. No slip
/// acts through the laminar viscosity alone, [`wall_viscosity`] with `wall_vel`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fluid_forces<P: PairKernel>(
    loops: PairLoops,
    k: P,
    p: &SphParams,
    packed: &Packed,
    support: Support<'_>,
    cache: &PairCache,
    wall_vel: &[Vec3A],
    acc: &mut [Vec3A],
    bounds: &mut Vec<StepBounds>,
) -> StepBounds {
    let b = match p.scheme {
        Scheme::DeltaSph => {
            pair_forces::<P, false>(loops, k, p, packed, support, cache, acc, bounds)
        }
        Scheme::Zhang2017 => {
            pair_forces::<P, true>(loops, k, p, packed, support, cache, acc, bounds)
        }
    };
    if p.slip == Slip::NoSlip && p.viscosity > 0.0 {
        wall_viscosity(k, p, packed, support, cache, wall_vel, acc);
    }
    b
}

/// No-slip walls with laminar viscosity: Morris et al.'s term for each fluid–wall pair with the
/// wall velocity `wall_vel[j]` (indexed like the particles) of Adami et al. (`2v_wall − ṽ`), which makes the fluid
/// velocity vanish at the wall face. One code for every [`PairLoops`]: wall pairs are few.
fn wall_viscosity<P: PairKernel>(
    k: P,
    p: &SphParams,
    packed: &Packed,
    support: Support<'_>,
    cache: &PairCache,
    wall_vel: &[Vec3A],
    acc: &mut [Vec3A],
) {
    let Support { cutoff, lists } = support;
    let (xr, vp) = (&packed.xr, &packed.vp);
    let (m, nu) = (p.mass, p.viscosity);
    let cached = cache.holds(lists) && !cache.walls.is_empty();
    acc.par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .for_each(|(i, a)| {
            let (xa, ci) = (xr[i], cutoff[i]);
            let (xi, rhoi, vi) = (xyz(xa), xa.w, xyz(vp[i]));
            let start = lists.walls.offsets()[i] as usize;
            let mut sum = Vec3A::ZERO;
            for (n, &j) in lists.walls.row(i).iter().enumerate() {
                let j = j as usize;
                let xb = xr[j];
                let rij = xi - xyz(xb);
                let r2 = rij.length_squared();
                if r2 <= 0.0 {
                    continue;
                }
                let gij = if cached {
                    cache.walls[start + n]
                } else {
                    let r = r2.sqrt();
                    k.dw(r, ci, cutoff[j]) / r
                };
                let h = k.h(ci, || cutoff[j]);
                sum += (vi - wall_vel[j]) * pair::laminar(m, nu, rhoi, xb.w, r2 * gij, r2, h);
            }
            *a += sum;
        });
}

/// [`fluid_forces`] with the pair pressure of δ-SPH (`p_i/ρ_i² + p_j/ρ_j²` and the artificial
/// viscosity) or of the Riemann solver (`RIEMANN`: `2P*/(ρ_i ρ_j)`, [`super::zhang2017`]).
#[allow(clippy::too_many_arguments)]
fn pair_forces<P: PairKernel, const RIEMANN: bool>(
    loops: PairLoops,
    k: P,
    p: &SphParams,
    packed: &Packed,
    support: Support<'_>,
    cache: &PairCache,
    acc: &mut [Vec3A],
    bounds: &mut Vec<StepBounds>,
) -> StepBounds {
    let Support { cutoff, lists } = support;
    let rho0 = p.rho0;
    let n = acc.len();
    let n_chunks = n.div_ceil(CHUNK_ROWS);
    bounds.clear();
    bounds.resize(n_chunks, StepBounds::empty());
    let m = p.mass;
    let c0 = p.speed_of_sound;
    let alpha = p.alpha;
    let nu = p.viscosity;
    let g = p.gravity;
    let (xr, vp) = (&packed.xr, &packed.vp);
    let tiled = tiles::Forces::<P, RIEMANN> {
        k,
        mass: m,
        rho0,
        c0,
        alpha,
        nu,
        packed,
        cutoff,
        lists,
        gf: &cache.fluid,
        gw: &cache.walls,
    };
    // The scalar reference of `tiles::Forces`: the pair sum of row i without gravity.
    let reference = |i: usize| {
        let (xa, va, ci) = (xr[i], vp[i], cutoff[i]);
        let (xi, rhoi, vi, pi_term) = (xyz(xa), xa.w, xyz(va), va.w);
        let mut a = Vec3A::ZERO;
        for (list, gs, wall) in [
            (lists.fluid, &cache.fluid[..], false),
            (lists.walls, &cache.walls[..], true),
        ] {
            let start = list.offsets()[i] as usize;
            let row = list.row(i);
            for (&j, &gij) in row.iter().zip(&gs[start..start + row.len()]) {
                let j = j as usize;
                let (xb, vb) = (xr[j], vp[j]);
                let rij = xi - xyz(xb);
                let r2 = rij.length_squared();
                let grad = rij * gij; // zero for coincident points
                let rhoj = xb.w;
                // A wall particle moves as i's mirror image in its normal n: only the
                // normal part of i's velocity is relative (no tangential drag).
                let sn = if wall { 2.0 * vi.dot(xyz(vb)) } else { 0.0 };
                let vij = if wall { xyz(vb) * sn } else { vi - xyz(vb) };
                let q = pair::Pair {
                    rhoi,
                    rhoj,
                    pi_term,
                    pj_term: vb.w,
                    r2,
                    vr: vij.dot(rij),
                    h: k.h(ci, || cutoff[j]),
                };
                if RIEMANN && wall {
                    let pij = pair::pressure_sum(q);
                    let (fp, fd) = super::zhang2017::wall_terms(
                        m,
                        pij,
                        sn,
                        rhoi,
                        rhoj,
                        r2.sqrt() * gij,
                        rho0,
                        c0,
                    );
                    a -= grad * fp + xyz(vb) * fd;
                    continue;
                }
                let coef = if RIEMANN {
                    super::zhang2017::pair_coefficient(q, rho0, c0)
                } else {
                    pair::delta_sph(q, alpha, c0)
                };
                a -= grad * (m * coef);
                // Laminar viscosity; walls: `wall_viscosity`.
                if nu > 0.0 && !wall {
                    a += vij * pair::laminar(m, nu, rhoi, rhoj, rij.dot(grad), r2, q.h);
                }
            }
        }
        a
    };
    acc.par_chunks_mut(CHUNK_ROWS)
        .zip(bounds.par_iter_mut())
        .enumerate()
        .for_each(|(chunk, (acc, bound))| {
            for (k_local, a_out) in acc.iter_mut().enumerate() {
                let i = chunk * CHUNK_ROWS + k_local;
                let mut a = if loops == PairLoops::Scalar {
                    reference(i)
                } else {
                    tiles::run(loops, &tiled, i, &mut [], &mut [])
                };
                let (vi, ci) = (xyz(vp[i]), cutoff[i]);
                a += g;
                *a_out = a;
                bound.max_accel = bound.max_accel.max(a.length());
                bound.max_speed = bound.max_speed.max(vi.length());
                bound.min_h = bound.min_h.min(0.5 * ci);
            }
        });
    bounds.iter().fold(StepBounds::empty(), |x, &y| x.merge(y))
}
