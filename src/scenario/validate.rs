//! Checks on a parsed scenario: every value in range, fluid inside the tank, probes
//! well-formed. Each failure names the key and what is expected.

use super::{Obstacle, Scenario};
use crate::params::{Param, Value};
use crate::solver::Probe;
use serde::Deserialize;

type Check = Result<(), (String, String)>;

fn fail(key: &str, msg: impl Into<String>) -> Check {
    Err((key.to_string(), msg.into()))
}

fn finite3(key: &str, v: [f32; 3]) -> Check {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        fail(key, format!("must hold three finite numbers (got {v:?})"))
    }
}

fn ordered(key: &str, min: [f32; 3], max: [f32; 3]) -> Check {
    finite3(&format!("{key}.min"), min)?;
    finite3(&format!("{key}.max"), max)?;
    if (0..3).all(|a| max[a] > min[a]) {
        Ok(())
    } else {
        fail(
            key,
            format!("`max` must exceed `min` on every axis (min {min:?}, max {max:?})"),
        )
    }
}

/// Largest particle count accepted before memory is estimated at all.
pub const MAX_PARTICLES: f64 = 2.0e8;

/// Check every parameter of a scenario against its declaration.
pub fn check(s: &Scenario) -> Result<(), (String, String)> {
    let dx = s.spacing as f64;
    for (p, v) in super::keys::values(s) {
        p.check(&v, dx)
            .map_err(|m| (p.key.to_string(), m.to_string()))?;
    }
    Ok(())
}

/// The scenario with some parameters changed, checked against their declarations and the
/// scenario's cross-checks.
pub fn with(s: &Scenario, changes: &[(&Param, Value)]) -> Result<Scenario, String> {
    let mut root = super::keys::as_toml(s);
    for (p, v) in changes {
        p.check(v, s.spacing as f64)
            .map_err(|m| format!("{}: {m}", p.key))?;
        let parts: Vec<&str> = p.key.split('.').collect();
        let (last, path) = parts.split_last().expect("keys are not empty");
        let mut cur = &mut root;
        for part in path {
            cur = cur
                .as_table_mut()
                .expect("scenario sections are tables")
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        }
        let table = cur.as_table_mut().expect("scenario sections are tables");
        match v {
            Value::Absent => {
                table.remove(*last);
            }
            Value::Real(x) => {
                table.insert(last.to_string(), toml::Value::Float(*x));
            }
            Value::Integer(x) => {
                table.insert(last.to_string(), toml::Value::Integer(*x));
            }
            Value::Flag(b) => {
                table.insert(last.to_string(), toml::Value::Boolean(*b));
            }
            Value::Choice(c) => {
                table.insert(last.to_string(), toml::Value::String(c.clone()));
            }
        }
    }
    let out: Scenario = Scenario::deserialize(root).map_err(|e| e.message().to_string())?;
    validate(&out).map_err(|(k, m)| format!("{k}: {m}"))?;
    Ok(out)
}

/// Validate a scenario; on failure return the key and the message.
pub fn validate(s: &Scenario) -> Check {
    if s.name.trim().is_empty() {
        return fail("name", "must not be empty");
    }
    // Every registered parameter against its declared range first.
    check(s)?;
    // The grad-h terms differentiate rcut_i = |x_i − x_k(i)|, the distance to the N-th
    // neighbour; a smoothed cut-off is a mean over the neighbours, whose derivative they
    // do not have.
    if s.sph.grad_h && s.neighbors.smooth_cutoff {
        return fail(
            "sph.grad_h",
            "the grad-h terms need the cut-off to be the distance to the N-th neighbour; set `neighbors.smooth_cutoff = false` or `sph.grad_h = false`",
        );
    }
    // knn_smooth's Ω factors divide p/ρ², which the Riemann scheme does not use; and its
    // radius is not the N-th distance that `sph.grad_h` differentiates.
    if s.neighbors.method == crate::neighbors::Method::KnnSmooth {
        if s.sph.scheme == crate::sph::Scheme::Zhang2017 {
            return fail(
                "sph.scheme",
                "knn_smooth's grad-h terms are written for the δ-SPH pair pressure; set `sph.scheme = \"delta_sph\"` or another `neighbors.method`",
            );
        }
        if s.sph.grad_h {
            return fail(
                "sph.grad_h",
                "knn_smooth carries its own (Ω) grad-h terms; `sph.grad_h` is for knn's N-th-neighbour cut-off: set it to false",
            );
        }
    }
    finite3("gravity", s.gravity)?;
    ordered("tank", s.tank.min, s.tank.max)?;
    let dx = s.spacing;
    for a in 0..3 {
        if s.tank.max[a] - s.tank.min[a] < 2.0 * dx {
            return fail(
                "tank",
                format!(
                    "the tank must be at least two spacings ({}) wide on every axis",
                    2.0 * dx
                ),
            );
        }
    }
    if s.tank.openings.len() > crate::solver::MAX_OPENINGS {
        return fail(
            "tank.openings",
            format!(
                "at most {} openings (got {})",
                crate::solver::MAX_OPENINGS,
                s.tank.openings.len()
            ),
        );
    }
    for (k, o) in s.tank.openings.iter().enumerate() {
        let key = format!("tank.openings.{k}");
        let [u, v] = o.wall.plane_axes();
        if !(o.min.iter().chain(&o.max).all(|x| x.is_finite())
            && o.max[0] > o.min[0]
            && o.max[1] > o.min[1])
        {
            return fail(
                &key,
                format!("`max` must exceed `min` (min {:?}, max {:?})", o.min, o.max),
            );
        }
        let inside = o.min[0] >= s.tank.min[u] - 1e-6
            && o.max[0] <= s.tank.max[u] + 1e-6
            && o.min[1] >= s.tank.min[v] - 1e-6
            && o.max[1] <= s.tank.max[v] + 1e-6;
        if !inside {
            return fail(
                &key,
                "the opening must lie within its wall (in-plane coordinates, x, y, z order)",
            );
        }
    }
    if let Some(d) = &s.domain {
        ordered("domain", d.min, d.max)?;
        if (0..3).any(|a| d.min[a] > s.tank.min[a] || d.max[a] < s.tank.max[a]) {
            return fail("domain", "the computational domain must contain the tank");
        }
    }
    finite3("fluid.velocity", s.fluid.velocity)?;
    if s.blocks.is_empty() {
        return fail(
            "blocks",
            "the scenario has no fluid: add at least one [[blocks]] with min and max",
        );
    }
    for (k, b) in s.blocks.iter().enumerate() {
        let key = format!("blocks.{k}");
        ordered(&key, b.min, b.max)?;
        let tol = 1e-4 * dx;
        if (0..3).any(|a| b.min[a] < s.tank.min[a] - tol || b.max[a] > s.tank.max[a] + tol) {
            return fail(
                &key,
                format!(
                    "the fluid block {:?}..{:?} lies outside the tank {:?}..{:?}",
                    b.min, b.max, s.tank.min, s.tank.max
                ),
            );
        }
        if (0..3).any(|a| b.max[a] - b.min[a] < dx) {
            return fail(
                &key,
                format!("the block is thinner than one spacing ({dx}) and would hold no particle"),
            );
        }
    }
    let n = &s.neighbors;
    if let Some(r) = n.rcut {
        let size = (0..3)
            .map(|a| s.tank.max[a] - s.tank.min[a])
            .fold(f32::MAX, f32::min);
        if r > size {
            return fail(
                "neighbors.rcut",
                format!(
                    "the cut-off radius {r} is larger than the tank's smallest dimension {size}"
                ),
            );
        }
    }
    let est = super::build::estimate_particles(s);
    if est > MAX_PARTICLES {
        return fail(
            "spacing",
            format!("the scene would hold about {est:.3e} particles; use a larger spacing"),
        );
    }
    // The cell edge the search will use (rcut's skin included).
    let cell = s.neighbor_settings().cell_edge(s.particle_volume());
    let domain = s
        .domain
        .map(|d| (d.min, d.max))
        .unwrap_or((s.tank.min, s.tank.max));
    let cells: f64 = (0..3)
        .map(|a| ((domain.1[a] - domain.0[a]) / cell).ceil() as f64 + 8.0)
        .product();
    if cell < 0.05 * dx || cells > 2.0e8 {
        return fail(
            "neighbors.cell_factor",
            format!(
                "the cell edge {cell} m gives {cells:.3e} cells over the domain; use a cell factor near 1"
            ),
        );
    }
    let mut names = std::collections::HashSet::new();
    for (k, p) in s.probes.iter().enumerate() {
        let key = format!("probes.{k}");
        if p.name().trim().is_empty() {
            return fail(&format!("{key}.name"), "must not be empty");
        }
        if !names.insert(p.name().to_string()) {
            return fail(
                &format!("{key}.name"),
                format!("probe name `{}` is used twice", p.name()),
            );
        }
        if p.name() == "time" || crate::driver::BUILTIN_SERIES.contains(&p.name()) {
            return fail(
                &format!("{key}.name"),
                format!("`{}` is a built-in series name", p.name()),
            );
        }
        match p {
            Probe::SurgeFront { origin, .. } if !origin.is_finite() => {
                return fail(&format!("{key}.origin"), "must be finite");
            }
            Probe::WaterHeight { at, .. } if !at.iter().all(|x| x.is_finite()) => {
                return fail(&format!("{key}.at"), "must hold finite numbers");
            }
            Probe::Pressure {
                at,
                normal,
                diameter,
                ..
            } => {
                finite3(&format!("{key}.at"), *at)?;
                if let Some(d) = diameter {
                    if normal.is_none() {
                        return fail(
                            &format!("{key}.diameter"),
                            "a sensing disc lies on a face: give the face's `normal` too, or drop `diameter` for a point in the fluid",
                        );
                    }
                    if !(d.is_finite() && *d > 0.0 && *d <= 1.0e3) {
                        return fail(
                            &format!("{key}.diameter"),
                            format!("must be a positive length in metres, got {d}"),
                        );
                    }
                }
                if let Some(n) = normal {
                    finite3(&format!("{key}.normal"), *n)?;
                    if glam::Vec3::from(*n).length() < 1e-6 {
                        return fail(
                            &format!("{key}.normal"),
                            "must be a non-zero vector pointing out of the face into the fluid",
                        );
                    }
                }
            }
            _ => {}
        }
    }
    obstacles(s)
}

/// Each obstacle well-formed, overlapping the tank, and thick enough for the lattice.
fn obstacles(s: &Scenario) -> Check {
    let dx = s.spacing;
    for (k, o) in s.obstacles.iter().enumerate() {
        let key = format!("obstacles.{k}");
        let (lo, hi) = match o {
            Obstacle::Box { min, max } => {
                ordered(&key, *min, *max)?;
                // A site belongs to the box when its centre is inside: at least one per axis.
                for a in 0..3 {
                    let first = ((min[a] - s.tank.min[a]) / dx - 0.5).floor() + 1.0;
                    let centre = s.tank.min[a] + (first + 0.5) * dx;
                    if centre >= max[a] {
                        return fail(
                            &key,
                            format!(
                                "the box is thinner than the lattice resolves along {} (no particle centre between {} and {} m at spacing {dx} m); make it thicker or the spacing smaller",
                                ["x", "y", "z"][a],
                                min[a],
                                max[a]
                            ),
                        );
                    }
                }
                (*min, *max)
            }
            Obstacle::Mesh {
                file,
                scale,
                offset,
            } => {
                if !(scale.is_finite() && *scale > 0.0) {
                    return fail(
                        &format!("{key}.scale"),
                        format!("must be > 0 (got {scale})"),
                    );
                }
                finite3(&format!("{key}.offset"), *offset)?;
                let tris = super::obstacles::read_mesh(file, *scale, *offset)
                    .map_err(|m| (format!("{key}.file"), m))?;
                let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
                for p in tris.iter().flatten() {
                    for a in 0..3 {
                        lo[a] = lo[a].min(p[a]);
                        hi[a] = hi[a].max(p[a]);
                    }
                }
                (lo, hi)
            }
        };
        if (0..3).any(|a| hi[a] <= s.tank.min[a] || lo[a] >= s.tank.max[a]) {
            return fail(
                &key,
                format!(
                    "the obstacle (from {lo:?} to {hi:?}) lies outside the tank ({:?} to {:?})",
                    s.tank.min, s.tank.max
                ),
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::keys::{value, values};
    use super::*;
    use crate::params::{ALL, Range, Value};
    use crate::params::{ALPHA, CELL_FACTOR, CFL, Fallback, SPEED_OF_SOUND};

    fn scenario() -> Scenario {
        crate::scenario::load(std::path::Path::new("scenarios/dam_break.toml"), &[]).unwrap()
    }

    #[test]
    fn every_key_exists_in_the_scenario_types_with_the_declared_default() {
        // A scenario file that gives only the required keys: every other parameter must
        // come out at the registry's default.
        let text = "name = \"t\"\nspacing = 0.05\n[tank]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n\
                    [[blocks]]\nmin = [0, 0, 0]\nmax = [0.5, 0.5, 0.5]\n[time]\nend = 1.0\n";
        let s = crate::scenario::load::from_str(text, "t.toml", &[]).unwrap();
        for (p, v) in values(&s) {
            let expected = match p.default {
                Fallback::Real(x) => Value::Real(x),
                Fallback::Integer(x) => Value::Integer(x),
                Fallback::Flag(b) => Value::Flag(b),
                Fallback::Choice(c) => Value::Choice(c.into()),
                Fallback::Derived(_) => Value::Absent,
                Fallback::Required => continue,
            };
            match (&v, &expected) {
                (Value::Real(a), Value::Real(b)) => {
                    assert!((a - b).abs() <= 1e-6 * b.abs(), "{}: {a} vs {b}", p.key)
                }
                _ => assert_eq!(v, expected, "{}", p.key),
            }
            assert!(p.check(&v, 0.05).is_ok(), "{} default out of range", p.key);
        }
    }

    #[test]
    fn every_choice_is_a_valid_value() {
        let s = scenario();
        for p in ALL {
            if let Range::Choice(cs) = p.range {
                for c in cs {
                    let t = with(&s, &[(p, Value::Choice(c.name.into()))])
                        .unwrap_or_else(|e| panic!("{} = {}: {e}", p.key, c.name));
                    assert_eq!(value(&t, p), Value::Choice(c.name.into()));
                }
                assert!(with(&s, &[(p, Value::Choice("no-such".into()))]).is_err());
            }
        }
    }

    #[test]
    fn ranges_are_enforced_by_validation() {
        let s = scenario();
        for p in ALL {
            if let Range::Real { max, .. } = p.range {
                let over = Value::Real(max * 1.5 + 1.0);
                assert!(with(&s, &[(p, over)]).is_err(), "{} above its range", p.key);
            }
        }
        // The boundaries named in the registry are the ones validation applies.
        assert!(with(&s, &[(&CFL, Value::Real(2.0))]).is_ok());
        assert!(with(&s, &[(&CFL, Value::Real(2.01))]).is_err());
        assert!(with(&s, &[(&CELL_FACTOR, Value::Real(0.5))]).is_ok());
        assert!(with(&s, &[(&CELL_FACTOR, Value::Real(0.49))]).is_err());
        assert!(with(&s, &[(&ALPHA, Value::Real(0.0))]).is_ok());
        assert!(with(&s, &[(&SPEED_OF_SOUND, Value::Real(0.0))]).is_err());
    }
}
