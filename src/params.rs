//! The parameter registry: one declaration per scenario parameter (key, description, unit,
//! default, range, whether it may change while a run goes on), in the manner of
//! SPlisHSPlasH's parameter objects. Validation, `--set`, the shorthand flags, `compare`'s
//! keys, the panel's widgets and the README's key table all read these declarations, so a
//! range changed here changes everywhere.
//!
//! Scene geometry (the tank's corners, openings, fluid blocks, probes) is structure rather
//! than a parameter and is described by the scenario types themselves.

use crate::scenario::Scenario;
use serde::Serialize;

/// One choice of a [`Range::Choice`] parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Choice {
    /// The value as written in files and on the command line.
    pub name: &'static str,
    /// What the panel shows.
    pub label: &'static str,
}

/// What values a parameter takes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Range {
    /// A real number in `[min, max]`, or `(min, max]` when `open_min`.
    Real {
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
        /// Whether `min` itself is excluded.
        open_min: bool,
    },
    /// A whole number in `[min, max]`.
    Integer {
        /// Lower bound.
        min: i64,
        /// Upper bound.
        max: i64,
    },
    /// On or off.
    Flag,
    /// One of the listed names.
    Choice(&'static [Choice]),
}

/// A parameter's default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Default {
    /// A number.
    Real(f64),
    /// A whole number.
    Integer(i64),
    /// On or off.
    Flag(bool),
    /// A choice, by name.
    Choice(&'static str),
    /// Absent: the parameter is derived (the text says from what).
    Derived(&'static str),
    /// No default: every scenario file gives it.
    Required,
}

/// Whether and how a parameter may change while a run goes on (in the panel).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Live {
    /// Only before a run (a reset applies it).
    No,
    /// Changes every run at once (the physics both runs share).
    Shared,
    /// Changes one run of a side-by-side pair (its neighbour search).
    PerRun,
}

/// One parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Param {
    /// Dotted scenario key, e.g. `fluid.speed_of_sound`.
    pub key: &'static str,
    /// Other names `compare --a/--b` accepts.
    pub aliases: &'static [&'static str],
    /// The shorthand flag of `run`, `compare`, `bench …` (`--cell-factor`), if any.
    pub flag: Option<&'static str>,
    /// Short label for the panel.
    pub label: &'static str,
    /// One sentence for humans.
    pub description: &'static str,
    /// SI unit, empty when dimensionless.
    pub unit: &'static str,
    /// The default.
    pub default: Default,
    /// The values accepted.
    pub range: Range,
    /// Further bounds in particle spacings (`rcut` between 0.5 dx and 16 dx).
    pub spacings: Option<(f64, f64)>,
    /// Whether it may change while running.
    pub live: Live,
}

const fn real(min: f64, max: f64) -> Range {
    Range::Real {
        min,
        max,
        open_min: false,
    }
}

const fn positive(max: f64) -> Range {
    Range::Real {
        min: 0.0,
        max,
        open_min: true,
    }
}

const fn param(key: &'static str, label: &'static str, description: &'static str) -> Param {
    Param {
        key,
        aliases: &[],
        flag: None,
        label,
        description,
        unit: "",
        default: Default::Required,
        range: Range::Flag,
        spacings: None,
        live: Live::No,
    }
}

/// Particle spacing dx.
pub const SPACING: Param = Param {
    unit: "m",
    range: positive(1e3),
    ..param(
        "spacing",
        "spacing dx",
        "Particle spacing dx; each particle's volume is dx³.",
    )
};

/// Rest density ρ0.
pub const FLUID_DENSITY: Param = Param {
    unit: "kg/m³",
    default: Default::Real(1000.0),
    range: positive(1e5),
    ..param("fluid.density", "rest density ρ0", "Rest density ρ0.")
};

/// Speed of sound c.
pub const SPEED_OF_SOUND: Param = Param {
    aliases: &["c", "speed_of_sound"],
    unit: "m/s",
    default: Default::Real(15.0),
    range: positive(1e4),
    live: Live::Shared,
    ..param(
        "fluid.speed_of_sound",
        "speed of sound c",
        "Numerical speed of sound of the weakly compressible fluid (the paper uses 15 m/s).",
    )
};

/// Monaghan's artificial viscosity α.
pub const ALPHA: Param = Param {
    aliases: &["alpha"],
    default: Default::Real(0.02),
    range: real(0.0, 1.0),
    live: Live::Shared,
    ..param(
        "fluid.alpha",
        "artificial viscosity α",
        "Monaghan's artificial viscosity α (0 = off).",
    )
};

/// Kinematic viscosity ν.
pub const VISCOSITY: Param = Param {
    aliases: &["nu", "viscosity"],
    unit: "m²/s",
    default: Default::Real(0.0),
    range: real(0.0, 1.0),
    live: Live::Shared,
    ..param(
        "fluid.viscosity",
        "viscosity ν",
        "Kinematic viscosity ν of the laminar (Morris) term; water is 1e-6 (0 = off).",
    )
};

/// How the fluid's densities start.
pub const INITIAL: Param = Param {
    default: Default::Choice("hydrostatic"),
    range: Range::Choice(&[
        Choice {
            name: "hydrostatic",
            label: "hydrostatic",
        },
        Choice {
            name: "uniform",
            label: "uniform ρ0",
        },
    ]),
    ..param(
        "fluid.initial",
        "initial density",
        "Initial densities: in hydrostatic balance with each block's own top, or all ρ0.",
    )
};

/// The neighbour-search method.
pub const METHOD: Param = Param {
    aliases: &["method"],
    flag: Some("method"),
    default: Default::Choice("rcut"),
    range: Range::Choice(&[
        Choice {
            name: "rcut",
            label: "constant cut-off radius",
        },
        Choice {
            name: "knn",
            label: "constant number of neighbours",
        },
    ]),
    live: Live::PerRun,
    ..param(
        "neighbors.method",
        "method",
        "Neighbour search: `rcut` (constant cut-off radius, symmetric lists) or `knn` (the N closest, per-particle cut-off, eq. 1).",
    )
};

/// N, the number of neighbours.
pub const COUNT: Param = Param {
    aliases: &["neighbors", "count", "n"],
    flag: Some("neighbors"),
    default: Default::Integer(35),
    range: Range::Integer {
        min: 1,
        max: 10_000,
    },
    live: Live::PerRun,
    ..param(
        "neighbors.count",
        "N",
        "N for knn, the particle itself counted; also sets rcut by eq. (2) when `neighbors.rcut` is absent.",
    )
};

/// The constant cut-off radius.
pub const RCUT: Param = Param {
    aliases: &["rcut"],
    flag: Some("rcut"),
    unit: "m",
    default: Default::Derived("matched to N by eq. (2)"),
    range: positive(1e3),
    spacings: Some((0.5, 16.0)),
    live: Live::PerRun,
    ..param(
        "neighbors.rcut",
        "rcut",
        "Constant cut-off radius of the rcut method.",
    )
};

/// The cell edge factor.
pub const CELL_FACTOR: Param = Param {
    aliases: &["cell_factor", "cell-factor"],
    flag: Some("cell-factor"),
    default: Default::Real(1.0),
    range: real(0.5, 4.0),
    live: Live::PerRun,
    ..param(
        "neighbors.cell_factor",
        "cell factor",
        "Cell edge as a multiple of rcut (rcut) or of rN (knn); the paper uses 1.0 and 1.26.",
    )
};

/// Exact kNN.
pub const EXACT: Param = Param {
    aliases: &["exact"],
    flag: Some("exact"),
    default: Default::Flag(false),
    live: Live::PerRun,
    ..param(
        "neighbors.exact",
        "exact",
        "knn: widen the search beyond the 27 cells so that lists equal the true N nearest.",
    )
};

/// Smoothed cut-off field (knn).
pub const SMOOTH_CUTOFF: Param = Param {
    aliases: &["smooth_cutoff", "smooth"],
    default: Default::Flag(false),
    live: Live::PerRun,
    ..param(
        "neighbors.smooth_cutoff",
        "smoothed cut-off",
        "knn: replace each rcut_i by the weighted mean of its own and its N−1 nearest neighbours' (one pass), so that it follows the neighbourhood rather than the single N-th neighbour.",
    )
};

/// Walls counting towards N (knn).
pub const WALLS_COUNT: Param = Param {
    aliases: &["walls_count"],
    default: Default::Flag(true),
    live: Live::PerRun,
    ..param(
        "neighbors.walls_count",
        "walls count towards N",
        "knn: wall particles are candidates for the N nearest (the paper); false selects N fluid particles and takes walls as partners only.",
    )
};

/// Lists kept across steps.
pub const SKIN: Param = Param {
    aliases: &["skin"],
    flag: Some("skin"),
    default: Default::Real(0.1),
    range: real(0.0, 1.0),
    live: Live::PerRun,
    ..param(
        "neighbors.skin",
        "skin",
        "Lists kept across steps (Verlet lists): a build searches this share of rcut (rcut) or of rN (knn) farther, and steps filter the kept candidates until a particle has moved half of it; knn's kept lists are the exact N nearest. 0 (or below 0.001, too thin for the proof in f32) searches afresh every step, as the paper does.",
    )
};

/// Grad-h terms for knn's per-particle cut-off.
pub const GRAD_H: Param = Param {
    aliases: &["grad_h"],
    default: Default::Flag(false),
    live: Live::Shared,
    ..param(
        "sph.grad_h",
        "grad-h terms",
        "knn: the terms the variable cut-off adds when the equations are derived from a Lagrangian (Springel & Hernquist 2002, with rcut_i the distance to the N-th neighbour): a pair force between each particle and its N-th neighbour and the matching density rate.",
    )
};

/// The smoothing kernel.
pub const KERNEL: Param = Param {
    aliases: &["kernel"],
    flag: Some("kernel"),
    default: Default::Choice("cubic"),
    range: Range::Choice(&[
        Choice {
            name: "cubic",
            label: "cubic",
        },
        Choice {
            name: "wendland",
            label: "Wendland C2",
        },
    ]),
    live: Live::Shared,
    ..param(
        "sph.kernel",
        "kernel",
        "Smoothing kernel: the cubic B-spline or Wendland C2.",
    )
};

/// Continuity or summation density.
pub const DENSITY: Param = Param {
    aliases: &["density"],
    default: Default::Choice("continuity"),
    range: Range::Choice(&[
        Choice {
            name: "continuity",
            label: "continuity",
        },
        Choice {
            name: "summation",
            label: "summation",
        },
    ]),
    live: Live::Shared,
    ..param(
        "sph.density",
        "density",
        "Density by the continuity equation or by kernel summation.",
    )
};

/// The density-diffusion form.
pub const DENSITY_DIFFUSION: Param = Param {
    aliases: &["diffusion", "density_diffusion"],
    default: Default::Choice("fourtakas"),
    range: Range::Choice(&[
        Choice {
            name: "none",
            label: "none",
        },
        Choice {
            name: "molteni",
            label: "Molteni 2009",
        },
        Choice {
            name: "antuono",
            label: "Antuono 2010",
        },
        Choice {
            name: "fourtakas",
            label: "Fourtakas 2019",
        },
    ]),
    live: Live::Shared,
    ..param(
        "sph.density_diffusion",
        "density diffusion",
        "δ-SPH density diffusion of the continuity equation: none, Molteni & Colagrossi 2009, Antuono et al. 2010 (renormalised gradient) or Fourtakas et al. 2019 (hydrostatic part removed, walls included).",
    )
};

/// δ of the density diffusion.
pub const DELTA: Param = Param {
    aliases: &["delta"],
    default: Default::Real(0.1),
    range: positive(1.0),
    live: Live::Shared,
    ..param(
        "sph.delta",
        "δ",
        "δ of the density diffusion (0.1 is usual).",
    )
};

/// The wall condition of the viscous terms.
pub const SLIP: Param = Param {
    aliases: &["slip"],
    default: Default::Choice("no_slip"),
    range: Range::Choice(&[
        Choice {
            name: "no_slip",
            label: "no slip",
        },
        Choice {
            name: "free",
            label: "free slip",
        },
    ]),
    live: Live::Shared,
    ..param(
        "tank.slip",
        "walls",
        "Wall condition of the viscous terms: `no_slip` (Adami's extrapolated wall velocity) or `free` (only the normal approach is damped).",
    )
};

/// Wall layers.
pub const LAYERS: Param = Param {
    default: Default::Integer(0),
    range: Range::Integer { min: 0, max: 16 },
    ..param(
        "tank.layers",
        "wall layers",
        "Layers of wall particles; 0 = enough for a full kernel support.",
    )
};

/// Whether the tank has a lid.
pub const LID: Param = Param {
    default: Default::Flag(false),
    ..param("tank.lid", "lid", "Whether the top of the tank is closed.")
};

/// Whether the tank has walls at all.
pub const WALLS: Param = Param {
    default: Default::Flag(true),
    ..param(
        "tank.walls",
        "walls",
        "Set false for a scene without walls (a free drop); the tank is then only the domain.",
    )
};

/// End time.
pub const END: Param = Param {
    unit: "s",
    range: positive(1e6),
    ..param(
        "time.end",
        "end",
        "Simulated end time (`--end` and `--steps` override it).",
    )
};

/// CFL number.
pub const CFL: Param = Param {
    aliases: &["cfl"],
    default: Default::Real(0.2),
    range: positive(2.0),
    live: Live::Shared,
    ..param(
        "time.cfl",
        "CFL",
        "CFL number of the adaptive time step; 0.1–0.4 is usual.",
    )
};

/// Fixed time step.
pub const DT: Param = Param {
    unit: "s",
    default: Default::Derived("adaptive (CFL)"),
    range: positive(1.0),
    ..param(
        "time.dt",
        "fixed dt",
        "A fixed time step instead of the adaptive one.",
    )
};

/// The density update of a step.
pub const DENSITY_UPDATE: Param = Param {
    aliases: &["density_update"],
    default: Default::Choice("split"),
    range: Range::Choice(&[
        Choice {
            name: "split",
            label: "split (2nd order)",
        },
        Choice {
            name: "end",
            label: "end (1st order)",
        },
    ]),
    live: Live::Shared,
    ..param(
        "time.density_update",
        "density update",
        "How a step advances the continuity density: `split` (½dt before and ½dt after the drift, time-symmetric) or `end` (once at the end, first order).",
    )
};

/// Sampling interval of the series.
pub const SAMPLE_INTERVAL: Param = Param {
    unit: "s",
    default: Default::Real(0.0),
    range: real(0.0, 1e6),
    ..param(
        "output.sample_interval",
        "sample interval",
        "Interval between samples of the summary's time series and probes; 0 = every step.",
    )
};

/// Every parameter, in the order of the README's table.
pub const ALL: &[&Param] = &[
    &SPACING,
    &FLUID_DENSITY,
    &SPEED_OF_SOUND,
    &ALPHA,
    &VISCOSITY,
    &INITIAL,
    &METHOD,
    &COUNT,
    &RCUT,
    &CELL_FACTOR,
    &EXACT,
    &SMOOTH_CUTOFF,
    &WALLS_COUNT,
    &SKIN,
    &KERNEL,
    &DENSITY,
    &DENSITY_DIFFUSION,
    &DELTA,
    &GRAD_H,
    &SLIP,
    &LAYERS,
    &LID,
    &WALLS,
    &END,
    &CFL,
    &DT,
    &DENSITY_UPDATE,
    &SAMPLE_INTERVAL,
];

/// The parameter of a key or of one of its aliases.
pub fn find(name: &str) -> Option<&'static Param> {
    ALL.iter()
        .copied()
        .find(|p| p.key == name || p.aliases.contains(&name))
}

/// `KEY=VALUE` with the key given by a registry alias (`c=30`, `diffusion=none`) rewritten
/// to its scenario key; any other key is kept as it is.
pub fn resolve_alias(assignment: &str) -> String {
    match assignment.split_once('=') {
        Some((k, v)) => {
            let k = k.trim();
            let key = find(k).map_or(k, |p| p.key);
            format!("{key}={}", v.trim())
        }
        None => assignment.to_string(),
    }
}

/// A parameter's value, as the registry sees it.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A number.
    Real(f64),
    /// A whole number.
    Integer(i64),
    /// On or off.
    Flag(bool),
    /// A choice, by name.
    Choice(String),
    /// Not set (derived).
    Absent,
}

impl Value {
    /// The value as TOML text for `--set`.
    pub fn to_toml(&self) -> String {
        match self {
            Value::Real(v) => toml_float(*v),
            Value::Integer(v) => v.to_string(),
            Value::Flag(b) => b.to_string(),
            Value::Choice(s) => format!("\"{s}\""),
            Value::Absent => String::new(),
        }
    }

    /// The number, if it is one.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Real(v) => Some(*v),
            Value::Integer(v) => Some(*v as f64),
            _ => None,
        }
    }
}

impl From<&str> for Value {
    fn from(s: &str) -> Value {
        Value::Choice(s.to_string())
    }
}

impl From<f32> for Value {
    fn from(x: f32) -> Value {
        Value::Real(x as f64)
    }
}

impl From<f64> for Value {
    fn from(x: f64) -> Value {
        Value::Real(x)
    }
}

impl From<usize> for Value {
    fn from(x: usize) -> Value {
        Value::Integer(x as i64)
    }
}

impl From<bool> for Value {
    fn from(b: bool) -> Value {
        Value::Flag(b)
    }
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Choice(s) => f.write_str(s),
            Value::Absent => f.write_str("(derived)"),
            // An f32 field's value, printed as the f32 it is (0.3, not 0.30000001192092896).
            Value::Real(x) if (*x as f32) as f64 == *x => write!(f, "{}", *x as f32),
            v => f.write_str(&v.to_toml()),
        }
    }
}

/// A float as TOML accepts it (`1` would be an integer, `NaN` must be `nan`).
pub fn toml_float(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf".into() } else { "-inf".into() }
    } else if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.1}")
    } else {
        format!("{v}")
    }
}

impl Param {
    /// The default as a number (for the scenario types' `Default`); panics on a
    /// non-numeric declaration, which the registry's tests rule out.
    pub const fn default_real(&self) -> f64 {
        match self.default {
            Default::Real(v) => v,
            _ => panic!("not a real default"),
        }
    }

    /// The default as a whole number.
    pub const fn default_integer(&self) -> i64 {
        match self.default {
            Default::Integer(v) => v,
            _ => panic!("not an integer default"),
        }
    }

    /// The default as a flag.
    pub const fn default_flag(&self) -> bool {
        match self.default {
            Default::Flag(v) => v,
            _ => panic!("not a flag default"),
        }
    }

    /// The default choice, deserialised into its Rust type.
    pub fn default_choice<T: serde::de::DeserializeOwned>(&self) -> T {
        match self.default {
            Default::Choice(name) => T::deserialize(toml::Value::String(name.into()))
                .unwrap_or_else(|_| panic!("{}: `{name}` is not a choice", self.key)),
            _ => panic!("{}: not a choice default", self.key),
        }
    }

    /// The numeric bounds for a widget, narrowed by the spacing bounds when given.
    pub fn bounds(&self, spacing: f64) -> (f64, f64) {
        let (mut lo, mut hi) = match self.range {
            Range::Real { min, max, .. } => (min, max),
            Range::Integer { min, max } => (min as f64, max as f64),
            _ => (0.0, 1.0),
        };
        if let Some((a, b)) = self.spacings {
            lo = lo.max(a * spacing);
            hi = hi.min(b * spacing);
        }
        (lo, hi)
    }

    /// The range as the README and messages write it.
    pub fn range_text(&self) -> String {
        let mut t = match self.range {
            Range::Real { min, max, open_min } => {
                format!(
                    "{}{}, {}]",
                    if open_min { "(" } else { "[" },
                    num(min),
                    num(max)
                )
            }
            Range::Integer { min, max } => format!("{min} … {max}"),
            Range::Flag => "true, false".into(),
            Range::Choice(c) => c
                .iter()
                .map(|c| format!("`{}`", c.name))
                .collect::<Vec<_>>()
                .join(", "),
        };
        if let Some((a, b)) = self.spacings {
            t.push_str(&format!(" and {} dx … {} dx", num(a), num(b)));
        }
        t
    }

    /// The range in words, for messages.
    pub fn range_words(&self) -> String {
        let mut t = match self.range {
            Range::Real { min, max, open_min } => format!(
                "a finite number {} {} and at most {}",
                if open_min { ">" } else { "≥" },
                num(min),
                num(max)
            ),
            Range::Integer { min, max } => {
                format!("a whole number, at least {min} and at most {max}")
            }
            Range::Flag => "true or false".into(),
            Range::Choice(_) => format!("one of {}", self.range_text()),
        };
        if let Some((a, b)) = self.spacings {
            t.push_str(&format!(", between {} and {} spacings", num(a), num(b)));
        }
        t
    }

    /// Check a value against the range; `spacing` is the scene's dx.
    pub fn check(&self, v: &Value, spacing: f64) -> Result<(), String> {
        let bad = |got: &dyn std::fmt::Display| {
            Err(format!(
                "must be {} (got {got}); {}",
                self.range_words(),
                self.description
            ))
        };
        match (&self.range, v) {
            (_, Value::Absent) => match self.default {
                Default::Required => Err(format!("is required: {}", self.description)),
                _ => Ok(()),
            },
            (Range::Real { min, max, open_min }, v) => {
                let Some(x) = v.as_f64() else {
                    return bad(v);
                };
                let low_ok = if *open_min { x > *min } else { x >= *min };
                if !(x.is_finite() && low_ok && x <= *max) {
                    return bad(v);
                }
                if let Some((a, b)) = self.spacings {
                    // A small tolerance: values written with a few digits round.
                    if x < a * spacing * (1.0 - 1e-6) || x > b * spacing * (1.0 + 1e-6) {
                        return bad(v);
                    }
                }
                Ok(())
            }
            (Range::Integer { min, max }, Value::Integer(x)) if x >= min && x <= max => Ok(()),
            (Range::Flag, Value::Flag(_)) => Ok(()),
            (Range::Choice(c), Value::Choice(s)) if c.iter().any(|c| c.name == s) => Ok(()),
            (_, v) => bad(v),
        }
    }

    /// Parse a value typed by a person (`--set`'s right-hand side, a flag).
    pub fn parse(&self, text: &str) -> Result<Value, String> {
        let t = text.trim().trim_matches('"');
        let v = match self.range {
            Range::Real { .. } => t.parse::<f64>().ok().map(Value::Real),
            Range::Integer { .. } => t.parse::<i64>().ok().map(Value::Integer),
            Range::Flag => t.parse::<bool>().ok().map(Value::Flag),
            Range::Choice(_) => Some(Value::Choice(t.to_string())),
        };
        v.ok_or_else(|| format!("`{text}` is not {}", self.range_words()))
    }
}

fn num(v: f64) -> String {
    if v.abs() >= 1e4 || (v != 0.0 && v.abs() < 1e-3) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn lookup<'a>(root: &'a toml::Value, key: &str) -> Option<&'a toml::Value> {
    key.split('.').try_fold(root, |cur, part| cur.get(part))
}

fn from_toml(v: Option<&toml::Value>) -> Value {
    match v {
        None => Value::Absent,
        Some(toml::Value::Float(x)) => Value::Real(*x),
        Some(toml::Value::Integer(x)) => Value::Integer(*x),
        Some(toml::Value::Boolean(b)) => Value::Flag(*b),
        Some(toml::Value::String(s)) => Value::Choice(s.clone()),
        Some(other) => Value::Choice(other.to_string()),
    }
}

fn as_toml<T: Serialize>(s: &T) -> toml::Value {
    toml::Value::try_from(s).expect("a scenario serialises to TOML")
}

/// Every parameter's value in a scenario.
pub fn values(s: &Scenario) -> Vec<(&'static Param, Value)> {
    let root = as_toml(s);
    ALL.iter()
        .map(|p| {
            let v = from_toml(lookup(&root, p.key));
            // Real parameters written as whole numbers serialise as floats already, but
            // a `u64`-like real is normalised for comparisons.
            let v = match (p.range, v) {
                (Range::Real { .. }, Value::Integer(i)) => Value::Real(i as f64),
                (_, v) => v,
            };
            (*p, v)
        })
        .collect()
}

/// One parameter's value in a scenario.
pub fn value(s: &Scenario, p: &Param) -> Value {
    values(s)
        .into_iter()
        .find(|(q, _)| q.key == p.key)
        .map(|(_, v)| v)
        .unwrap_or(Value::Absent)
}

/// Check every parameter of a scenario against its declaration.
pub fn check(s: &Scenario) -> Result<(), (String, String)> {
    let dx = s.spacing as f64;
    for (p, v) in values(s) {
        p.check(&v, dx).map_err(|m| (p.key.to_string(), m))?;
    }
    Ok(())
}

/// The scenario with some parameters changed, checked against their declarations and the
/// scenario's cross-checks.
pub fn with(s: &Scenario, changes: &[(&Param, Value)]) -> Result<Scenario, String> {
    let mut root = as_toml(s);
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
    crate::scenario::validate::validate(&out).map_err(|(k, m)| format!("{k}: {m}"))?;
    Ok(out)
}

use serde::Deserialize;

/// The README's table of parameters (Markdown).
pub fn markdown() -> String {
    let mut t = String::from(
        "| key | default | range | unit | live | meaning |\n|---|---|---|---|---|---|\n",
    );
    for p in ALL {
        let default = match p.default {
            Default::Real(v) => num(v),
            Default::Integer(v) => v.to_string(),
            Default::Flag(b) => b.to_string(),
            Default::Choice(c) => format!("`{c}`"),
            Default::Derived(d) => d.to_string(),
            Default::Required => "required".into(),
        };
        let live = match p.live {
            Live::No => "",
            Live::Shared => "yes",
            Live::PerRun => "per run",
        };
        let mut names = p.key.to_string();
        names = format!("`{names}`");
        if let Some(f) = p.flag {
            names.push_str(&format!(" (`--{f}`)"));
        }
        t.push_str(&format!(
            "| {names} | {default} | {} | {} | {live} | {} |\n",
            p.range_text(),
            p.unit,
            p.description.replace('|', "\\|")
        ));
    }
    t
}

/// The registry as plain text (`sphlab params`).
pub fn text() -> String {
    let mut t = String::new();
    for p in ALL {
        t.push_str(&format!(
            "{}{}\n    {}\n    range {}{}, default {}{}\n",
            p.key,
            if p.aliases.is_empty() {
                String::new()
            } else {
                format!("  (compare: {})", p.aliases.join(", "))
            },
            p.description,
            p.range_text(),
            if p.unit.is_empty() {
                String::new()
            } else {
                format!(" {}", p.unit)
            },
            match p.default {
                Default::Real(v) => num(v),
                Default::Integer(v) => v.to_string(),
                Default::Flag(b) => b.to_string(),
                Default::Choice(c) => c.to_string(),
                Default::Derived(d) => d.to_string(),
                Default::Required => "none (required)".into(),
            },
            match p.live {
                Live::No => "",
                Live::Shared => ", changes live in the panel",
                Live::PerRun => ", changes live in the panel (per run)",
            }
        ));
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario() -> Scenario {
        crate::scenario::load(std::path::Path::new("scenarios/dam_break.toml"), &[]).unwrap()
    }

    #[test]
    fn keys_are_unique_and_aliases_unambiguous() {
        let mut seen = std::collections::HashSet::new();
        for p in ALL {
            assert!(seen.insert(p.key), "{} twice", p.key);
            for a in p.aliases {
                assert!(seen.insert(a) || *a == p.key, "alias {a} twice");
            }
        }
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
                Default::Real(x) => Value::Real(x),
                Default::Integer(x) => Value::Integer(x),
                Default::Flag(b) => Value::Flag(b),
                Default::Choice(c) => Value::Choice(c.into()),
                Default::Derived(_) => Value::Absent,
                Default::Required => continue,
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

    #[test]
    fn parse_reads_what_a_person_types() {
        assert_eq!(CFL.parse("0.3"), Ok(Value::Real(0.3)));
        assert_eq!(COUNT.parse("55"), Ok(Value::Integer(55)));
        assert_eq!(EXACT.parse("true"), Ok(Value::Flag(true)));
        assert_eq!(METHOD.parse("\"knn\""), Ok(Value::Choice("knn".into())));
        assert!(COUNT.parse("many").is_err());
    }
}
