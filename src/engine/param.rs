//! What a parameter is: its key, description, unit, default, range and whether it may
//! change while a run goes on, in the manner of SPlisHSPlasH's parameter objects. Each
//! module declares its own parameters with these types (`neighbors::params`, `sph::params`,
//! `solver::params`, `driver::params`); [`crate::params`] collects them.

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
pub enum Fallback {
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
    pub default: Fallback,
    /// The values accepted.
    pub range: Range,
    /// Further bounds in particle spacings (`rcut` between 0.5 dx and 16 dx).
    pub spacings: Option<(f64, f64)>,
    /// Whether it may change while running.
    pub live: Live,
}

pub(crate) const fn real(min: f64, max: f64) -> Range {
    Range::Real {
        min,
        max,
        open_min: false,
    }
}

pub(crate) const fn positive(max: f64) -> Range {
    Range::Real {
        min: 0.0,
        max,
        open_min: true,
    }
}

pub(crate) const fn param(
    key: &'static str,
    label: &'static str,
    description: &'static str,
) -> Param {
    Param {
        key,
        aliases: &[],
        flag: None,
        label,
        description,
        unit: "",
        default: Fallback::Required,
        range: Range::Flag,
        spacings: None,
        live: Live::No,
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
            Fallback::Real(v) => v,
            _ => panic!("not a real default"),
        }
    }

    /// The default as a whole number.
    pub const fn default_integer(&self) -> i64 {
        match self.default {
            Fallback::Integer(v) => v,
            _ => panic!("not an integer default"),
        }
    }

    /// The default as a flag.
    pub const fn default_flag(&self) -> bool {
        match self.default {
            Fallback::Flag(v) => v,
            _ => panic!("not a flag default"),
        }
    }

    /// The default choice, deserialised into its Rust type.
    pub fn default_choice<T: serde::de::DeserializeOwned>(&self) -> T {
        match self.default {
            Fallback::Choice(name) => T::deserialize(toml::Value::String(name.into()))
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
    pub fn check(&self, v: &Value, spacing: f64) -> Result<(), ParamError> {
        let bad = |got: &dyn std::fmt::Display| {
            Err(ParamError::OutOfRange {
                range: self.range_words(),
                got: got.to_string(),
                description: self.description,
            })
        };
        match (&self.range, v) {
            (_, Value::Absent) => match self.default {
                Fallback::Required => Err(ParamError::Required {
                    description: self.description,
                }),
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
    pub fn parse(&self, text: &str) -> Result<Value, ParamError> {
        let t = text.trim().trim_matches('"');
        let v = match self.range {
            Range::Real { .. } => t.parse::<f64>().ok().map(Value::Real),
            Range::Integer { .. } => t.parse::<i64>().ok().map(Value::Integer),
            Range::Flag => t.parse::<bool>().ok().map(Value::Flag),
            Range::Choice(_) => Some(Value::Choice(t.to_string())),
        };
        v.ok_or_else(|| ParamError::NotParsed {
            text: text.to_string(),
            range: self.range_words(),
        })
    }
}

/// Why a parameter's value was refused (the key is the caller's to name).
#[derive(Clone, Debug, PartialEq)]
pub enum ParamError {
    /// A required key is absent.
    Required {
        /// The parameter's description.
        description: &'static str,
    },
    /// A value outside the declared range.
    OutOfRange {
        /// The range in words ("a number, at least 0.5 and at most 4").
        range: String,
        /// The value given.
        got: String,
        /// The parameter's description.
        description: &'static str,
    },
    /// Text that is not a value of the parameter's kind.
    NotParsed {
        /// The text given.
        text: String,
        /// The range in words.
        range: String,
    },
}

impl std::fmt::Display for ParamError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParamError::Required { description } => write!(f, "is required: {description}"),
            ParamError::OutOfRange {
                range,
                got,
                description,
            } => write!(f, "must be {range} (got {got}); {description}"),
            ParamError::NotParsed { text, range } => write!(f, "`{text}` is not {range}"),
        }
    }
}

impl std::error::Error for ParamError {}

pub(crate) fn num(v: f64) -> String {
    if v.abs() >= 1e4 || (v != 0.0 && v.abs() < 1e-3) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}
