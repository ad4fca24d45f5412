//! The validation matrix's rows and results (`sphlab bench validate`, issue 42 item 6).
//!
//! A row is a name and a few registry overrides; [`ROWS`] is the table, so a new option is
//! one line. Every row is run with *all* the matrix's keys ([`KEYS`]) given explicitly, each at
//! the row's value or else at the registry's default, so that a row means the same combination
//! on every scene (the SPHERIC scene's own `zhang2017` and free slip are overridden too).
//!
//! [`Matrix`] is what the command writes to `OUT/validate/matrix.json` and what the panel
//! reads back (embedded) to mark a combination that does not pass. It lives here, below both
//! `bench` and `ui`, so that the two share one definition.

use crate::params::{self, Fallback, Param, Range, Value};
use serde::{Deserialize, Serialize};

/// One row: a name and its registry overrides (`key`, `value` as on the command line).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// The row's name (`--rows` selects by it).
    pub name: &'static str,
    /// The keys the row changes from the registry's defaults.
    pub overrides: &'static [(&'static str, &'static str)],
}

/// The keys every row gives explicitly: the options the panel offers as choices or flags
/// (the neighbour lane's method, cell-factor preset and knn switches, the physics choices).
pub const KEYS: [&Param; 13] = [
    &params::METHOD,
    &params::SCHEME,
    &params::SLIP,
    &params::KERNEL,
    &params::SHIFTING,
    &params::DENSITY,
    &params::DENSITY_DIFFUSION,
    &params::DENSITY_UPDATE,
    &params::GRAD_H,
    &params::CELL_FACTOR,
    &params::EXACT,
    &params::SMOOTH_CUTOFF,
    &params::WALLS_COUNT,
];

const M: &str = "neighbors.method";
const S: &str = "sph.scheme";
const W: &str = "tank.slip";

/// The matrix: every method × scheme × wall condition, then each other option of the panel
/// changed alone from the default (rcut, delta_sph, the default wall condition).
#[rustfmt::skip]
pub const ROWS: &[Row] = &[
    row("rcut-delta_sph-no_slip", &[(M, "rcut"), (S, "delta_sph"), (W, "no_slip")]),
    row("rcut-delta_sph-free", &[(M, "rcut"), (S, "delta_sph"), (W, "free")]),
    row("rcut-zhang2017-no_slip", &[(M, "rcut"), (S, "zhang2017"), (W, "no_slip")]),
    row("rcut-zhang2017-free", &[(M, "rcut"), (S, "zhang2017"), (W, "free")]),
    row("knn-delta_sph-no_slip", &[(M, "knn"), (S, "delta_sph"), (W, "no_slip")]),
    row("knn-delta_sph-free", &[(M, "knn"), (S, "delta_sph"), (W, "free")]),
    row("knn-zhang2017-no_slip", &[(M, "knn"), (S, "zhang2017"), (W, "no_slip")]),
    row("knn-zhang2017-free", &[(M, "knn"), (S, "zhang2017"), (W, "free")]),
    row("knn_smooth-delta_sph-no_slip", &[(M, "knn_smooth"), (S, "delta_sph"), (W, "no_slip")]),
    row("knn_smooth-delta_sph-free", &[(M, "knn_smooth"), (S, "delta_sph"), (W, "free")]),
    // knn_smooth with zhang2017 is refused by the loader and by the panel (its Ω terms divide
    // p/ρ², which the Riemann scheme does not use): not a combination the panel offers.
    row("kernel-wendland", &[("sph.kernel", "wendland")]),
    row("shifting-lind2012", &[("sph.shifting", "lind2012")]),
    row("density-summation", &[("sph.density", "summation")]),
    row("diffusion-none", &[("sph.density_diffusion", "none")]),
    row("diffusion-molteni", &[("sph.density_diffusion", "molteni")]),
    row("diffusion-antuono", &[("sph.density_diffusion", "antuono")]),
    row("update-end", &[("time.density_update", "end")]),
    row("knn-grad_h", &[(M, "knn"), ("sph.grad_h", "true")]),
    row("knn-cell_1.26", &[(M, "knn"), ("neighbors.cell_factor", "1.26")]),
    row("knn-exact", &[(M, "knn"), ("neighbors.exact", "true")]),
    row("knn-smooth_cutoff", &[(M, "knn"), ("neighbors.smooth_cutoff", "true")]),
    row("knn-walls_out", &[(M, "knn"), ("neighbors.walls_count", "false")]),
];

const fn row(name: &'static str, overrides: &'static [(&'static str, &'static str)]) -> Row {
    Row { name, overrides }
}

/// The row of this name.
pub fn find(name: &str) -> Option<&'static Row> {
    ROWS.iter().find(|r| r.name == name)
}

/// A registry default as a value (`Absent` for derived and required ones).
pub fn default_value(p: &Param) -> Value {
    match p.default {
        Fallback::Real(x) => Value::Real(x),
        Fallback::Integer(x) => Value::Integer(x),
        Fallback::Flag(b) => Value::Flag(b),
        Fallback::Choice(c) => Value::Choice(c.to_string()),
        Fallback::Derived(_) | Fallback::Required => Value::Absent,
    }
}

/// A command-line value read as the parameter's kind of value.
pub fn parse_value(p: &Param, text: &str) -> Value {
    let t = text.trim().trim_matches('"');
    match p.range {
        Range::Flag => Value::Flag(t == "true"),
        Range::Real { .. } => t.parse().map_or(Value::Absent, Value::Real),
        Range::Integer { .. } => t.parse().map_or(Value::Absent, Value::Integer),
        Range::Choice(_) => Value::Choice(t.to_string()),
    }
}

impl Row {
    /// The row's value of every key of [`KEYS`]: its override, else the registry default.
    pub fn settings(&self) -> Vec<(&'static Param, Value)> {
        KEYS.iter()
            .map(|p| {
                let v = self
                    .overrides
                    .iter()
                    .find(|(k, _)| *k == p.key)
                    .map_or_else(|| default_value(p), |(_, v)| parse_value(p, v));
                (*p, v)
            })
            .collect()
    }

    /// The `--set` assignments of the row: every key of [`KEYS`], given explicitly.
    pub fn assignments(&self) -> Vec<String> {
        self.settings()
            .iter()
            .map(|(p, v)| format!("{}={}", p.key, v.to_toml()))
            .collect()
    }

    /// The overrides as written in tables (`neighbors.method=knn, sph.grad_h=true`).
    pub fn describe(&self) -> String {
        let parts: Vec<String> = self
            .overrides
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        if parts.is_empty() {
            "(defaults)".into()
        } else {
            parts.join(", ")
        }
    }

    /// Whether the row's wall condition is the registry's default one.
    pub fn default_walls(&self) -> bool {
        self.settings()
            .iter()
            .any(|(p, v)| p.key == params::SLIP.key && *v == default_value(&params::SLIP))
    }
}

/// The settings with the options that have no effect in them put at their defaults, so that
/// two settings that run the same solver compare equal: knn's switches (exact lists, the
/// smoothed cut-off, walls counting, grad-h) outside knn, the density form with knn_smooth
/// (which sums whatever it says) and the density diffusion with the Riemann scheme (unused).
pub fn normalised(settings: &[(&'static Param, Value)]) -> Vec<(&'static Param, Value)> {
    let get = |key: &str| {
        settings
            .iter()
            .find(|(p, _)| p.key == key)
            .map(|(_, v)| v.clone())
    };
    let method = get(params::METHOD.key);
    let scheme = get(params::SCHEME.key);
    let is = |v: &Option<Value>, name: &str| matches!(v, Some(Value::Choice(c)) if c == name);
    settings
        .iter()
        .map(|(p, v)| {
            let idle = (!is(&method, "knn")
                && [
                    params::EXACT.key,
                    params::SMOOTH_CUTOFF.key,
                    params::WALLS_COUNT.key,
                    params::GRAD_H.key,
                ]
                .contains(&p.key))
                || (is(&method, "knn_smooth") && p.key == params::DENSITY.key)
                || (is(&scheme, "zhang2017") && p.key == params::DENSITY_DIFFUSION.key);
            (*p, if idle { default_value(p) } else { v.clone() })
        })
        .collect()
}

fn same(a: &Value, b: &Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => (x - y).abs() <= 1e-6 * x.abs().max(y.abs()).max(1.0),
        _ => a == b,
    }
}

/// The row whose settings equal these (values of [`KEYS`]; a key missing from `current`
/// counts as its default), compared after [`normalised`]; `None` when no row has them.
pub fn row_for(current: &[(&'static Param, Value)]) -> Option<&'static Row> {
    let full: Vec<(&'static Param, Value)> = KEYS
        .iter()
        .map(|p| {
            let v = current
                .iter()
                .find(|(q, _)| q.key == p.key)
                .map_or_else(|| default_value(p), |(_, v)| v.clone());
            (*p, v)
        })
        .collect();
    let want = normalised(&full);
    ROWS.iter().find(|r| {
        normalised(&r.settings())
            .iter()
            .zip(&want)
            .all(|((_, a), (_, b))| same(a, b))
    })
}

/// One figure of a case: its value, its tolerance and whether it passes (`None`: stated, not
/// asserted).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Figure {
    /// What it is (`floor mean`, `front`, …).
    pub name: String,
    /// Its value (`None` when the run gave none).
    pub value: Option<f64>,
    /// The value as shown, with its unit.
    pub shown: String,
    /// The tolerance as shown (`≤ 1%`); empty when the figure is only stated.
    pub tolerance: String,
    /// Whether the value is within the tolerance (`None`: stated only).
    pub pass: Option<bool>,
}

/// One case of one row.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    /// The case (`still`, `dam_break`, `spheric`, `blob`).
    pub case: String,
    /// Wall-clock seconds of its run (over all its parts when resumed).
    pub wall_s: f64,
    /// Steps taken.
    pub steps: u64,
    /// Why the run did not complete (a blow-up, a panic, an error), if it did not.
    pub failure: Option<String>,
    /// Its figures.
    pub figures: Vec<Figure>,
    /// No failure and no figure out of its tolerance.
    pub pass: bool,
}

/// One row's results.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RowResult {
    /// The row's name.
    pub row: String,
    /// Its overrides, as in [`Row::describe`].
    pub overrides: String,
    /// Every case passes.
    pub pass: bool,
    /// The cases run.
    pub cases: Vec<CaseResult>,
}

impl RowResult {
    /// The first thing that fails, as the panel names it: `dam_break (front 0.061 a vs ≤ 0.05 a)`.
    pub fn first_failure(&self) -> Option<String> {
        for c in &self.cases {
            if let Some(f) = &c.failure {
                return Some(format!("{} ({f})", c.case));
            }
            if let Some(f) = c.figures.iter().find(|f| f.pass == Some(false)) {
                return Some(format!(
                    "{} ({} {} vs {})",
                    c.case, f.name, f.shown, f.tolerance
                ));
            }
        }
        None
    }
}

/// The matrix's results, as `OUT/validate/matrix.json` holds them.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Matrix {
    /// The commit that ran it (`git rev-parse --short HEAD`, `+dirty` with local changes).
    pub commit: String,
    /// The command line.
    pub command: String,
    /// The machine.
    pub machine: String,
    /// The tier: `full` (the goals) or `coarse` (the tests').
    pub tier: String,
    /// One entry per row run.
    pub rows: Vec<RowResult>,
}

impl Matrix {
    /// Parse a `matrix.json`.
    pub fn parse(text: &str) -> Result<Matrix, String> {
        serde_json::from_str(text).map_err(|e| format!("matrix.json: {e}"))
    }

    /// The results of the row of this name, if it was run.
    pub fn row(&self, name: &str) -> Option<&RowResult> {
        self.rows.iter().find(|r| r.row == name)
    }

    /// The line the panel shows for these settings (values of [`KEYS`]).
    pub fn verdict(&self, current: &[(&'static Param, Value)]) -> String {
        let Some(row) = row_for(current) else {
            return "not in the matrix".into();
        };
        match self.row(row.name) {
            None => format!("{}: not run in the matrix at {}", row.name, self.commit),
            Some(r) => match r.first_failure() {
                None => format!("validated at {}", self.commit),
                Some(f) => format!("fails: {f}"),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_unique_and_use_registry_keys_and_values() {
        for (k, r) in ROWS.iter().enumerate() {
            assert!(ROWS[..k].iter().all(|q| q.name != r.name), "{}", r.name);
            assert!(!r.name.contains(','), "{}", r.name);
            for (key, v) in r.overrides {
                let p = KEYS
                    .iter()
                    .find(|p| p.key == *key)
                    .unwrap_or_else(|| panic!("{}: {key} is not a matrix key", r.name));
                assert!(
                    p.check(&parse_value(p, v), 0.01).is_ok(),
                    "{}: {key}={v}",
                    r.name
                );
            }
        }
        assert_eq!(ROWS.len(), 22);
    }

    #[test]
    fn every_row_is_found_by_its_own_settings() {
        for r in ROWS {
            assert_eq!(row_for(&r.settings()).map(|q| q.name), Some(r.name));
        }
        // Two options off the default outside the product: not a row.
        let mut s = find("kernel-wendland").unwrap().settings();
        for (p, v) in s.iter_mut() {
            if p.key == params::SHIFTING.key {
                *v = Value::Choice("lind2012".into());
            }
        }
        assert_eq!(row_for(&s), None);
    }
}
