//! The gas model's parameters (the `gas` section), declared once with their description,
//! unit, default and range; [`GasParams::set`] and the README's gas table read them.

use crate::param::{Choice, Fallback, Live, Param, Range, param, positive, real};
use crate::sph::KernelKind;

/// γ of the ideal gas.
pub const GAMMA: Param = Param {
    default: Fallback::Real(1.4),
    range: Range::Real {
        min: 1.0,
        max: 3.0,
        open_min: true,
    },
    ..param(
        "gas.gamma",
        "ratio of specific heats γ",
        "Ratio of specific heats γ of the ideal gas p = (γ − 1)ρu.",
    )
};

/// α of the signal-velocity viscosity.
pub const ALPHA: Param = Param {
    default: Fallback::Real(1.0),
    range: real(0.0, 4.0),
    live: Live::Shared,
    ..param(
        "gas.alpha",
        "viscosity α",
        "α of the signal-velocity artificial viscosity (Monaghan 1997); 0 = inviscid.",
    )
};

/// β of the signal-velocity viscosity.
pub const BETA: Param = Param {
    default: Fallback::Real(2.0),
    range: real(0.0, 8.0),
    live: Live::Shared,
    ..param(
        "gas.beta",
        "viscosity β",
        "β of the signal velocity ½(c_i + c_j − β v_ij·r̂_ij) (Monaghan 1997).",
    )
};

/// α_u of the conductivity.
pub const ALPHA_U: Param = Param {
    default: Fallback::Real(1.0),
    range: real(0.0, 4.0),
    live: Live::Shared,
    ..param(
        "gas.alpha_u",
        "conductivity α_u",
        "α_u of the artificial thermal conductivity (Price 2008); 0 = off.",
    )
};

/// The Courant factor of the gas time step.
pub const COURANT: Param = Param {
    default: Fallback::Real(0.3),
    range: positive(1.0),
    live: Live::Shared,
    ..param(
        "gas.courant",
        "Courant factor",
        "Time step C·h/v_sig (h = half the support radius, v_sig the largest pair signal velocity).",
    )
};

/// When the second half kick of u takes its rate.
pub const ENERGY_UPDATE: Param = Param {
    // `corrected` by default: 3·10⁻⁴ of the total energy over 1,000 inviscid steps at the
    // Courant-0.3 step against 5–10% for `predicted` (tests/integration/gas.rs), for one more
    // pair pass per step.
    default: Fallback::Choice("corrected"),
    range: Range::Choice(&[
        Choice {
            name: "predicted",
            label: "predicted velocities",
        },
        Choice {
            name: "corrected",
            label: "end-of-step velocities",
        },
    ]),
    live: Live::Shared,
    ..param(
        "gas.energy_update",
        "energy update",
        "The rate of the second half kick of u: `predicted` (the force pass's, with the velocities predicted to the end of the step) or `corrected` (one more pair pass with the end-of-step velocities, whose work pairs exactly with the accelerations: no energy drift).",
    )
};

/// Every gas parameter, in the order of the README's table.
pub const ALL: &[&Param] = &[&GAMMA, &ALPHA, &BETA, &ALPHA_U, &COURANT, &ENERGY_UPDATE];

/// The gas model's constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GasParams {
    /// γ.
    pub gamma: f32,
    /// Viscosity α.
    pub alpha: f32,
    /// Viscosity β.
    pub beta: f32,
    /// Conductivity α_u.
    pub alpha_u: f32,
    /// Courant factor.
    pub courant: f32,
    /// The kernel.
    pub kernel: KernelKind,
    /// A fixed time step instead of the Courant one (s).
    pub fixed_dt: Option<f32>,
    /// Evaluate du/dt a second time with the end-of-step velocities before the second
    /// half kick of u ([`crate::gas::passes`]' `work`).
    pub corrected_energy: bool,
}

fn default_of(p: &Param) -> f32 {
    match p.default {
        Fallback::Real(v) => v as f32,
        _ => unreachable!("gas parameters have numeric defaults"),
    }
}

impl Default for GasParams {
    fn default() -> Self {
        GasParams {
            gamma: default_of(&GAMMA),
            alpha: default_of(&ALPHA),
            beta: default_of(&BETA),
            alpha_u: default_of(&ALPHA_U),
            courant: default_of(&COURANT),
            kernel: KernelKind::Cubic,
            fixed_dt: None,
            corrected_energy: matches!(ENERGY_UPDATE.default, Fallback::Choice("corrected")),
        }
    }
}

impl GasParams {
    /// Set the parameter `key` (a key of [`ALL`]) to `value` (a number, or a choice's name),
    /// checked against its declaration.
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), GasParamError> {
        let p = ALL
            .iter()
            .find(|p| p.key == key)
            .ok_or_else(|| GasParamError::UnknownKey(key.to_string()))?;
        let value = value.trim().trim_matches('"');
        match p.range {
            Range::Choice(choices) => {
                if !choices.iter().any(|c| c.name == value) {
                    return Err(GasParamError::NotAChoice {
                        key: p.key,
                        value: value.to_string(),
                        choices: choices.iter().map(|c| c.name).collect(),
                    });
                }
                self.corrected_energy = value == "corrected";
                Ok(())
            }
            Range::Real { min, max, open_min } => {
                let x: f64 = value.parse().map_err(|_| GasParamError::NotANumber {
                    key: p.key,
                    value: value.to_string(),
                })?;
                let low = if open_min { x <= min } else { x < min };
                if low || x > max || !x.is_finite() {
                    return Err(GasParamError::OutOfRange {
                        key: p.key,
                        value: x,
                        open_min,
                        min,
                        max,
                    });
                }
                let v = x as f32;
                match key {
                    "gas.gamma" => self.gamma = v,
                    "gas.alpha" => self.alpha = v,
                    "gas.beta" => self.beta = v,
                    "gas.alpha_u" => self.alpha_u = v,
                    "gas.courant" => self.courant = v,
                    _ => unreachable!("every real key of ALL is matched"),
                }
                Ok(())
            }
            _ => unreachable!("gas keys are real numbers or choices"),
        }
    }
}

/// Why a `gas` key was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum GasParamError {
    /// No gas parameter has this key.
    UnknownKey(String),
    /// A choice's value that is none of its names.
    NotAChoice {
        /// The key.
        key: &'static str,
        /// The value given.
        value: String,
        /// The names it may take.
        choices: Vec<&'static str>,
    },
    /// A real parameter's value that is not a number.
    NotANumber {
        /// The key.
        key: &'static str,
        /// The value given.
        value: String,
    },
    /// A number outside the declared range.
    OutOfRange {
        /// The key.
        key: &'static str,
        /// The value given.
        value: f64,
        /// Whether the lower bound is excluded.
        open_min: bool,
        /// The bounds.
        min: f64,
        max: f64,
    },
}

impl std::fmt::Display for GasParamError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GasParamError::UnknownKey(key) => {
                let keys: Vec<&str> = ALL.iter().map(|p| p.key).collect();
                write!(
                    f,
                    "unknown gas key `{key}`: the keys are {}",
                    keys.join(", ")
                )
            }
            GasParamError::NotAChoice {
                key,
                value,
                choices,
            } => write!(
                f,
                "`{key}` = \"{value}\": use one of {}",
                choices.join(", ")
            ),
            GasParamError::NotANumber { key, value } => {
                write!(f, "`{key}` = {value}: give a number")
            }
            GasParamError::OutOfRange {
                key,
                value,
                open_min,
                min,
                max,
            } => {
                let open = if *open_min { "(" } else { "[" };
                write!(
                    f,
                    "`{key}` = {value} is out of range: give a value in {open}{min}, {max}]"
                )
            }
        }
    }
}

impl std::error::Error for GasParamError {}
