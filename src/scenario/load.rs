//! Reading a scenario file and applying `--set KEY=VALUE` overrides.

use super::{Scenario, ScenarioError, validate};
use serde::Deserialize;
use std::path::Path;

/// Read, override and validate a scenario.
pub fn load(path: &Path, overrides: &[String]) -> Result<Scenario, ScenarioError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| {
        ScenarioError::file(
            &file,
            format!("cannot read the scenario file ({e}); give the path of a .toml file such as scenarios/dam_break.toml"),
        )
    })?;
    let dir = path.parent().unwrap_or(Path::new(""));
    from_str_in(&text, &file, overrides, dir)
}

/// Parse scenario text (`file` names it in messages), apply overrides, validate; mesh files
/// are looked up from the current folder.
pub fn from_str(text: &str, file: &str, overrides: &[String]) -> Result<Scenario, ScenarioError> {
    from_str_in(text, file, overrides, Path::new(""))
}

/// As [`from_str`], with relative mesh paths taken from `dir` (the scenario file's folder).
pub fn from_str_in(
    text: &str,
    file: &str,
    overrides: &[String],
    dir: &Path,
) -> Result<Scenario, ScenarioError> {
    // Parse the file as written first, so that errors carry its line numbers.
    let parsed: Scenario = toml::from_str(text).map_err(|e| toml_error(file, &e))?;
    let scenario = if overrides.is_empty() {
        parsed
    } else {
        let mut table: toml::Table = toml::from_str(text).map_err(|e| toml_error(file, &e))?;
        for o in overrides {
            apply_override(&mut table, o).map_err(|m| ScenarioError::file(file, m))?;
        }
        Scenario::deserialize(toml::Value::Table(table)).map_err(|e| {
            ScenarioError::file(
                file,
                format!(
                    "after --set {}: {}",
                    overrides.join(" --set "),
                    e.message().trim()
                ),
            )
        })?
    };
    let mut scenario = scenario;
    for o in &mut scenario.obstacles {
        if let super::Obstacle::Mesh { file: mesh, .. } = o
            && mesh.is_relative()
        {
            *mesh = dir.join(&*mesh);
        }
    }
    validate::validate(&scenario).map_err(|(key, msg)| ScenarioError::key(file, key, msg))?;
    Ok(scenario)
}

fn toml_error(file: &str, e: &toml::de::Error) -> ScenarioError {
    // toml's message already shows the line, the column and the offending text.
    ScenarioError::file(
        file,
        format!("invalid scenario: {}", e.to_string().trim_end()),
    )
}

/// Apply one `KEY=VALUE` override to a TOML table. Keys are dotted paths (`fluid.density`,
/// `blocks.0.max`); values are TOML (`30`, `"knn"`, `[0, 0, 1]`), and a bare word is taken
/// as a string (`neighbors.method=knn`).
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), String> {
    let (key, value) = assignment.split_once('=').ok_or_else(|| {
        format!("--set `{assignment}`: expected KEY=VALUE, e.g. --set fluid.speed_of_sound=30")
    })?;
    let key = key.trim();
    if key.is_empty() {
        return Err(format!("--set `{assignment}`: the key is empty"));
    }
    let value = parse_value(value.trim());
    let parts: Vec<&str> = key.split('.').collect();
    let mut root = toml::Value::Table(std::mem::take(table));
    let result = set_path(&mut root, &parts, key, value);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    result
}

fn set_path(
    root: &mut toml::Value,
    parts: &[&str],
    key: &str,
    value: toml::Value,
) -> Result<(), String> {
    let mut cur = root;
    for (n, part) in parts.iter().enumerate() {
        let last = n + 1 == parts.len();
        cur = match cur {
            toml::Value::Table(t) => {
                if last {
                    t.insert(part.to_string(), value);
                    return Ok(());
                }
                t.entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            toml::Value::Array(a) => {
                let idx: usize = part.parse().map_err(|_| {
                    format!("--set `{key}`: `{part}` indexes a list and must be a number")
                })?;
                let len = a.len();
                let slot = a.get_mut(idx).ok_or_else(|| {
                    format!(
                        "--set `{key}`: index {idx} is out of range (the list has {len} entries)"
                    )
                })?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                slot
            }
            _ => {
                return Err(format!(
                    "--set `{key}`: `{}` is a value, not a table",
                    parts[..n].join(".")
                ));
            }
        };
    }
    Ok(())
}

fn parse_value(s: &str) -> toml::Value {
    match toml::from_str::<toml::Table>(&format!("v = {s}")) {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(s.to_string())),
        Err(_) => toml::Value::String(s.to_string()),
    }
}
