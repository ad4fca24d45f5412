//! Probes declared in a scenario, evaluated on sampled steps only (their values feed the
//! summary and the logs, nothing in the step depends on them).

use super::geometry::Geometry;
use super::state::Particles;
use crate::neighbors::{CellGrid, rings_for};
use crate::sph::{CubicSpline, Kernel, KernelKind, WendlandC2};
use glam::Vec3A;
use serde::{Deserialize, Serialize};

/// Coordinate axis of a probe.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// x
    X,
    /// y
    Y,
    /// z
    Z,
}

impl Axis {
    /// 0, 1 or 2.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
}

/// A quantity recorded over time.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Probe {
    /// Position of the surge front along `axis`, measured from `origin` (m); robust to
    /// stray droplets (the front is the end of the contiguous body of fluid).
    SurgeFront {
        /// Series name.
        name: String,
        /// Direction of travel.
        axis: Axis,
        /// Coordinate the distance is measured from (e.g. the back wall).
        origin: f32,
    },
    /// Height of the water column above the floor at a horizontal point (m).
    WaterHeight {
        /// Series name.
        name: String,
        /// x and y of the point.
        at: [f32; 2],
    },
    /// Pressure at a point (Pa), kernel-interpolated from the fluid; with `normal`, a sensor
    /// on a wall's or obstacle's face that sees only the fluid on the side the normal points
    /// to, as a pressure transducer flush with the face does.
    Pressure {
        /// Series name.
        name: String,
        /// The point (on the face, for a sensor).
        at: [f32; 3],
        /// Outward normal of the face the sensor sits on (into the fluid); absent = a point
        /// in the fluid.
        #[serde(default)]
        normal: Option<[f32; 3]>,
        /// Diameter of the sensing disc (m), on a face sensor: the reading is the pressure
        /// averaged over the disc, as a transducer integrates the force on its membrane;
        /// absent = the pressure at the point.
        #[serde(default)]
        diameter: Option<f32>,
    },
    /// Cumulative number of particles that left through the openings.
    Outflow {
        /// Series name.
        name: String,
    },
}

impl Probe {
    /// The series name.
    pub fn name(&self) -> &str {
        match self {
            Probe::SurgeFront { name, .. }
            | Probe::WaterHeight { name, .. }
            | Probe::Pressure { name, .. }
            | Probe::Outflow { name } => name,
        }
    }
}

/// A bin holds a body of fluid when it has at least this many particles.
const FRONT_MIN_COUNT: u32 = 3;

/// The probes of a run and their scratch space.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Probes {
    #[serde(with = "specs_as_toml")]
    specs: Vec<Probe>,
    /// Where each pressure sensor on a face measures: on the discretised face.
    points: Vec<Option<Vec3A>>,
    /// Per probe, the quadrature of its sensing disc: offsets in the face's plane and
    /// weights summing to 1 (one point at the centre for a point sensor).
    discs: Vec<Vec<(Vec3A, f64)>>,
    bins: Vec<(u32, f32)>,
    values: Vec<f64>,
}

/// Probe specs in a checkpoint: as the TOML text of the scenario's `[[probes]]`, because
/// the tagged form of [`Probe`] needs a self-describing format and a checkpoint's is not.
mod specs_as_toml {
    use super::Probe;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    struct Specs {
        probes: Vec<Probe>,
    }

    pub fn serialize<S: Serializer>(specs: &[Probe], s: S) -> Result<S::Ok, S::Error> {
        let text = toml::to_string(&Specs {
            probes: specs.to_vec(),
        })
        .map_err(serde::ser::Error::custom)?;
        s.serialize_str(&text)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Probe>, D::Error> {
        let text = String::deserialize(d)?;
        let specs: Specs = toml::from_str(&text).map_err(serde::de::Error::custom)?;
        Ok(specs.probes)
    }
}

/// What the probes look at.
pub struct ProbeInput<'a> {
    /// Particles.
    pub particles: &'a Particles,
    /// Cell grid, filled at the last list build (points may have moved since).
    pub grid: &'a CellGrid,
    /// Particle spacing.
    pub spacing: f32,
    /// Tank floor height.
    pub floor: f32,
    /// Extent of the domain along each axis (lo, hi).
    pub domain: (Vec3A, Vec3A),
    /// Kernel for pressure interpolation.
    pub kernel: KernelKind,
    /// Gravity, for the hydrostatic head between a particle and a pressure probe.
    pub gravity: Vec3A,
    /// Largest fluid cut-off radius, plus the largest displacement since the grid was filled.
    pub max_cutoff: f32,
    /// Cumulative number of particles that left through openings.
    pub outflow: usize,
}

impl Probes {
    /// Probes for these specifications.
    pub fn new(specs: Vec<Probe>) -> Self {
        let n = specs.len();
        Probes {
            points: vec![None; specs.len()],
            discs: vec![vec![(Vec3A::ZERO, 1.0)]; specs.len()],
            specs,
            bins: Vec::new(),
            values: vec![0.0; n],
        }
    }

    /// Put each pressure sensor on a face on the discretised face of the walls (see
    /// [`Geometry::face_point`]), where the fluid next to the face is.
    /// A sensor with a `diameter` gets its disc's quadrature, with points no farther apart
    /// than half the particle spacing.
    pub fn place(&mut self, geo: &Geometry, spacing: f32) {
        for (k, p) in self.specs.iter().enumerate() {
            if let Probe::Pressure {
                at,
                normal: Some(n),
                diameter,
                ..
            } = p
            {
                let n = Vec3A::from(*n).normalize();
                self.points[k] = Some(geo.face_point(Vec3A::from(*at), n));
                if let Some(d) = diameter {
                    self.discs[k] = disc_quadrature(n, 0.5 * d, 0.5 * spacing);
                }
            }
        }
    }

    /// Where each probe measures, for the pressure sensors placed on a face.
    pub fn sensor_points(&self) -> &[Option<Vec3A>] {
        &self.points
    }

    /// The probe specifications.
    pub fn specs(&self) -> &[Probe] {
        &self.specs
    }

    /// Evaluate all probes; values are in the order of the specifications.
    pub fn evaluate(&mut self, inp: &ProbeInput<'_>) -> &[f64] {
        for k in 0..self.specs.len() {
            let v = match self.specs[k].clone() {
                Probe::SurgeFront { axis, origin, .. } => self.front(inp, axis.index(), origin),
                Probe::WaterHeight { at, .. } => self.height(inp, at),
                Probe::Pressure { at, normal, .. } => {
                    let x = self.points[k].unwrap_or(Vec3A::from(at));
                    let n = normal.map(|n| Vec3A::from(n).normalize());
                    self.discs[k]
                        .iter()
                        .map(|&(o, w)| w * pressure_at(inp, x + o, n))
                        .sum()
                }
                Probe::Outflow { .. } => inp.outflow as f64,
            };
            self.values[k] = v;
        }
        &self.values
    }

    fn reset_bins(&mut self, n: usize) {
        self.bins.clear();
        self.bins.resize(n, (0, f32::NEG_INFINITY));
    }

    /// End of the contiguous body of fluid along `axis`, measured from `origin`: the first
    /// gap of two empty bins ends it, so stray droplets ahead do not count.
    fn front(&mut self, inp: &ProbeInput<'_>, axis: usize, origin: f32) -> f64 {
        let dx = inp.spacing;
        let len = (inp.domain.1[axis] - origin).max(dx);
        let n = (len / dx).ceil() as usize + 1;
        self.reset_bins(n);
        for x in inp.particles.fluid_positions() {
            let d = x[axis] - origin;
            if d >= 0.0 && ((d / dx) as usize) < n {
                let b = &mut self.bins[(d / dx) as usize];
                b.0 += 1;
                b.1 = b.1.max(d);
            }
        }
        contiguous_end(&self.bins, 1).map_or(0.0, |d| (d + 0.5 * dx) as f64)
    }

    /// Height of the water column above the floor at a horizontal point.
    fn height(&mut self, inp: &ProbeInput<'_>, at: [f32; 2]) -> f64 {
        let dx = inp.spacing;
        let n = ((inp.domain.1.z - inp.floor).max(dx) / dx).ceil() as usize + 1;
        self.reset_bins(n);
        for x in inp.particles.fluid_positions() {
            if (x.x - at[0]).abs() <= dx && (x.y - at[1]).abs() <= dx {
                let d = x.z - inp.floor;
                if d >= 0.0 && ((d / dx) as usize) < n {
                    let b = &mut self.bins[(d / dx) as usize];
                    b.0 += FRONT_MIN_COUNT; // a narrow column: one particle marks a layer
                    b.1 = b.1.max(d);
                }
            }
        }
        // The column must stand on the floor: a splash passing above a dry floor is not a
        // water height.
        if !self.bins.iter().take(2).any(|b| b.0 >= FRONT_MIN_COUNT) {
            return 0.0;
        }
        contiguous_end(&self.bins, 1).map_or(0.0, |d| (d + 0.5 * dx) as f64)
    }
}

/// A point reads the ambient pressure (0) when the fluid fills less than this share of its
/// kernel support (`Σ V_j W(x − x_j) < WET_SHARE`; a point on a flat face under still water
/// sees about one half): a dry sensor, or one touched by a single droplet, whose lone
/// particle would otherwise stand for the whole pressure.
pub(crate) const WET_SHARE: f64 = 0.1;

/// Quadrature of a disc of `radius` in the plane normal to `n`: the disc cut into annuli of
/// equal width no wider than `step`, `6k` points on the k-th at its radius of gyration
/// `√((r_in² + r_out²)/2)`, each weighted by its share of the disc's area. The weights sum to
/// 1, the first moments vanish (each ring is symmetric) and the second moment is the disc's,
/// `Σ w |o|² = R²/2`: a pressure field linear over the disc is averaged exactly.
pub(crate) fn disc_quadrature(n: Vec3A, radius: f32, step: f32) -> Vec<(Vec3A, f64)> {
    let rings = (radius / step.max(1e-9)).ceil().max(1.0) as usize;
    let (t1, t2) = n.any_orthonormal_pair();
    let width = radius as f64 / rings as f64;
    let mut out = Vec::new();
    for k in 1..=rings {
        let (r_in, r_out) = ((k - 1) as f64 * width, k as f64 * width);
        let r = ((r_in * r_in + r_out * r_out) / 2.0).sqrt();
        let m = 6 * k;
        // The annulus's share of the disc's area, split among its m points.
        let w = (r_out * r_out - r_in * r_in) / (radius as f64).powi(2) / m as f64;
        // Alternate rings are turned by half a step, so no two rings line up.
        let phase = if k % 2 == 0 { 0.5 } else { 0.0 };
        for j in 0..m {
            let a = std::f64::consts::TAU * (j as f64 + phase) / m as f64;
            let o = t1 * (r * a.cos()) as f32 + t2 * (r * a.sin()) as f32;
            out.push((o, w));
        }
    }
    out
}

/// Farthest coordinate of the contiguous run of occupied bins that starts at the first
/// occupied bin, tolerating gaps of up to `max_gap` bins.
fn contiguous_end(bins: &[(u32, f32)], max_gap: usize) -> Option<f32> {
    let mut last = None;
    let mut gap = 0;
    for b in bins {
        if b.0 >= FRONT_MIN_COUNT {
            last = Some(b.1);
            gap = 0;
        } else if last.is_some() {
            gap += 1;
            if gap > max_gap {
                break;
            }
        }
    }
    last
}

/// Shepard (kernel-normalised) interpolation of the fluid pressure at `x`, each particle's
/// pressure carried to `x` with the hydrostatic head between them,
/// `p(x) = Σ (p_j + ρ_j g·(x − x_j)) W_j / Σ W_j` (the wall extrapolation of Adami, Hu &
/// Adams 2012): exact in still water, also on a wall face, where a plain Shepard average
/// would give the pressure of the particles above it. With a face `normal`, only the fluid
/// on the side it points to counts: a sensor on the top of an obstacle does not see the
/// water in front of it.
pub(crate) fn pressure_at(inp: &ProbeInput<'_>, x: Vec3A, normal: Option<Vec3A>) -> f64 {
    let p = inp.particles;
    let g = inp.grid;
    let c = g.coords_clamped(x);
    let rings = rings_for(inp.max_cutoff.max(1e-9), g.cell_edge());
    let mut sw = 0.0_f64;
    let mut sp = 0.0_f64;
    let volume = (inp.spacing as f64).powi(3);
    g.for_each_run(c, rings, |a, b| {
        for j in g.dyn_range(a, b) {
            if normal.is_some_and(|n| n.dot(p.pos[j] - x) <= 0.0) {
                continue;
            }
            let r = (x - p.pos[j]).length();
            let w = match inp.kernel {
                KernelKind::Cubic => CubicSpline.w(r, p.cutoff[j]),
                KernelKind::Wendland => WendlandC2.w(r, p.cutoff[j]),
            } as f64;
            sw += w;
            let head = p.rho[j] * inp.gravity.dot(x - p.pos[j]);
            sp += w * (p.pressure[j] + head) as f64;
        }
    });
    if sw * volume >= WET_SHARE {
        sp / sw
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_disc_quadrature_has_the_moments_of_the_disc() {
        let n = Vec3A::new(1.0, 2.0, -0.5).normalize();
        for (radius, step) in [(0.01_f32, 0.02_f32), (0.05, 0.01), (0.2, 0.007)] {
            let q = disc_quadrature(n, radius, step);
            let sum: f64 = q.iter().map(|(_, w)| w).sum();
            let first = q.iter().fold(Vec3A::ZERO, |a, (o, w)| a + *o * *w as f32);
            let second: f64 = q.iter().map(|(o, w)| w * o.length_squared() as f64).sum();
            let exact = (radius as f64).powi(2) / 2.0;
            assert!((sum - 1.0).abs() < 1e-12, "weights sum to {sum}");
            assert!(first.length() < 1e-6 * radius, "first moment {first}");
            assert!((second / exact - 1.0).abs() < 1e-5, "{second} vs {exact}");
            for (o, _) in &q {
                assert!(o.dot(n).abs() < 1e-6 * radius, "off the plane: {o}");
                assert!(o.length() <= radius * (1.0 + 1e-6), "outside the disc: {o}");
            }
            // Rings no farther apart than the step.
            let rings = (radius / step).ceil().max(1.0) as usize;
            assert_eq!(q.len(), 3 * rings * (rings + 1), "6k points on ring k");
        }
    }

    #[test]
    fn a_disc_averages_a_field_quadratic_across_it_as_the_disc_does() {
        // p = z² over a disc of radius R in the x–z plane centred at 0: mean R²/4.
        let q = disc_quadrature(Vec3A::Y, 0.1, 0.01);
        let mean: f64 = q.iter().map(|(o, w)| w * (o.z as f64).powi(2)).sum();
        assert!((mean / 0.0025 - 1.0).abs() < 1e-5, "{mean}");
    }
}
