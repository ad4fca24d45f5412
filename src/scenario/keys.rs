//! The registry's parameters read from and written into a scenario: every key's value, the
//! check of every value against its declaration, and a scenario with some values changed
//! (the panel and `compare` use it).

use super::Scenario;
use crate::params::{ALL, Param, Range, Value};
use serde::{Deserialize, Serialize};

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
        p.check(&v, dx)
            .map_err(|m| (p.key.to_string(), m.to_string()))?;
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
    super::validate::validate(&out).map_err(|(k, m)| format!("{k}: {m}"))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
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
