//! The registry's parameters read from a scenario: every key's value (the check of every
//! value against its declaration, and a scenario with some values changed, are
//! [`super::validate`]'s).

use super::Scenario;
use crate::params::{ALL, Param, Range, Value};
use serde::Serialize;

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

pub(super) fn as_toml<T: Serialize>(s: &T) -> toml::Value {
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
