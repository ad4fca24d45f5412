//! Gas scene files (`fluid.model = "gas"`): Sod's shock tube or the Sedov blast in a periodic
//! box, for `sphlab run` and `sphlab compare`. Liquid scenes keep their own format
//! ([`super::Scenario`]); a file is a gas scene when its `[fluid]` table says
//! `model = "gas"`. Every key is checked: unknown keys are refused, and the gas constants
//! against their declarations ([`crate::gas::params`]).

use crate::gas::scenes::{Sedov, Sod};
use crate::gas::{GasParams, GasSetup};
use crate::neighbors::Method;
use serde::Deserialize;
use std::path::Path;

/// A gas scene file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GasScenario {
    /// Scene name (recordings and summaries).
    pub name: String,
    /// One line for humans.
    #[serde(default)]
    pub description: String,
    /// `model = "gas"`.
    pub fluid: Fluid,
    /// Which scene and at what resolution.
    pub scene: Scene,
    /// The gas constants (`gas.gamma`, …), each defaulted by its declaration.
    #[serde(default)]
    pub gas: Constants,
    /// The neighbour search.
    pub neighbors: Neighbors,
    /// The end time.
    pub time: Time,
}

/// The `[fluid]` table of a gas scene.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fluid {
    /// Always `"gas"`.
    pub model: String,
    /// The kernel (`cubic` or `wendland`).
    #[serde(default)]
    pub kernel: crate::sph::KernelKind,
}

/// The `[scene]` table.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "lowercase")]
pub enum Scene {
    /// Sod's shock tube ([`Sod`]), `resolution` dense particles per unit length.
    Sod {
        /// Dense-side particles per unit length (even).
        resolution: usize,
    },
    /// The Sedov blast ([`Sedov`]), `resolution³` particles, energy `energy`.
    Sedov {
        /// Particles per unit length.
        resolution: usize,
        /// The blast energy.
        #[serde(default = "one")]
        energy: f32,
    },
}

fn one() -> f32 {
    1.0
}

/// The `[gas]` table: each absent key takes its declared default.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Constants {
    /// `gas.gamma`.
    pub gamma: Option<f64>,
    /// `gas.alpha`.
    pub alpha: Option<f64>,
    /// `gas.beta`.
    pub beta: Option<f64>,
    /// `gas.alpha_u`.
    pub alpha_u: Option<f64>,
    /// `gas.courant`.
    pub courant: Option<f64>,
    /// `gas.energy_update`.
    pub energy_update: Option<String>,
}

/// The `[neighbors]` table of a gas scene.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Neighbors {
    /// The method.
    pub method: Method,
    /// N (rcut: the N-equivalent radius of eq. 2 at the mean particle volume).
    pub count: usize,
}

/// The `[time]` table of a gas scene.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// Simulated end time.
    pub end: f64,
}

/// Whether the scene text is a gas scene (`[fluid] model = "gas"`); unparsable text is not
/// (the liquid loader then names the error).
pub fn is_gas(text: &str) -> bool {
    text.parse::<toml::Table>().ok().is_some_and(|t| {
        t.get("fluid")
            .and_then(|f| f.get("model"))
            .and_then(|m| m.as_str())
            == Some("gas")
    })
}

/// Whether the file at `path` is a gas scene.
pub fn is_gas_file(path: &Path) -> bool {
    std::fs::read_to_string(path).is_ok_and(|t| is_gas(&t))
}

/// Load a gas scene with `KEY=VALUE` overrides (`--set scene.resolution=48`,
/// `--set neighbors.method="knn"`), checked; the message names the file and the key.
pub fn load(path: &Path, overrides: &[String]) -> Result<GasScenario, String> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {file}: {e}"))?;
    from_str(&text, &file, overrides)
}

/// [`load`] from text.
pub fn from_str(text: &str, file: &str, overrides: &[String]) -> Result<GasScenario, String> {
    let mut table: toml::Table = text.parse().map_err(|e| format!("{file}: {e}"))?;
    for o in overrides {
        super::load::apply_override(&mut table, o).map_err(|e| format!("{file}: {e}"))?;
    }
    let s: GasScenario = table.try_into().map_err(|e| format!("{file}: {e}"))?;
    s.check().map_err(|e| format!("{file}: {e}"))?;
    Ok(s)
}

impl GasScenario {
    fn check(&self) -> Result<(), String> {
        if self.fluid.model != "gas" {
            return Err(format!(
                "`fluid.model` = \"{}\": a gas scene has model = \"gas\"",
                self.fluid.model
            ));
        }
        self.params()?;
        if !(2..=400).contains(&self.neighbors.count) {
            return Err(format!(
                "`neighbors.count` = {}: give N between 2 and 400 (120 suits Sod's lattices)",
                self.neighbors.count
            ));
        }
        match self.scene {
            Scene::Sod { resolution }
                if resolution < 16 || resolution % 2 != 0 || resolution > 400 =>
            {
                return Err(format!(
                    "`scene.resolution` = {resolution}: Sod takes an even resolution from 16 to 400"
                ));
            }
            Scene::Sedov { resolution, .. } if !(8..=200).contains(&resolution) => {
                return Err(format!(
                    "`scene.resolution` = {resolution}: Sedov takes a resolution from 8 to 200"
                ));
            }
            Scene::Sedov { energy, .. } if !(energy.is_finite() && energy > 0.0) => {
                return Err(format!("`scene.energy` = {energy}: give an energy > 0"));
            }
            _ => {}
        }
        if !(self.time.end.is_finite() && self.time.end > 0.0 && self.time.end <= 100.0) {
            return Err(format!(
                "`time.end` = {}: give an end time in (0, 100] s",
                self.time.end
            ));
        }
        Ok(())
    }

    /// The gas constants, each checked against its declaration.
    pub fn params(&self) -> Result<GasParams, String> {
        let mut p = GasParams {
            kernel: self.fluid.kernel,
            ..GasParams::default()
        };
        let c = &self.gas;
        for (key, v) in [
            ("gas.gamma", c.gamma),
            ("gas.alpha", c.alpha),
            ("gas.beta", c.beta),
            ("gas.alpha_u", c.alpha_u),
            ("gas.courant", c.courant),
        ] {
            if let Some(v) = v {
                p.set(key, &v.to_string()).map_err(|e| e.to_string())?;
            }
        }
        if let Some(e) = &c.energy_update {
            p.set("gas.energy_update", e).map_err(|e| e.to_string())?;
        }
        Ok(p)
    }

    /// The number of particles.
    pub fn particles(&self) -> usize {
        match self.scene {
            Scene::Sod { resolution } => self.sod(resolution, 1.4).count(),
            Scene::Sedov { resolution, .. } => resolution.pow(3),
        }
    }

    fn sod(&self, resolution: usize, gamma: f32) -> Sod {
        Sod {
            resolution,
            across: crate::gas::scenes::sod_across(resolution),
            gamma,
        }
    }

    /// The set-up for `method` (the file's unless given).
    pub fn setup(&self, method: Method) -> Result<GasSetup, String> {
        let p = self.params()?;
        let n = self.neighbors.count;
        Ok(match self.scene {
            Scene::Sod { resolution } => self.sod(resolution, p.gamma).setup(method, n, p),
            Scene::Sedov { resolution, energy } => Sedov {
                resolution,
                energy,
                gamma: p.gamma,
            }
            .setup(method, n, p),
        })
    }
}
