//! One error type for bad scenario input: it names the file, the key and what is expected.

use std::fmt;

/// A problem with a scenario file or an override of one of its keys.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioError {
    /// The scenario file.
    pub file: String,
    /// The offending key, as a dotted path (e.g. `fluid.speed_of_sound`), when known.
    pub key: Option<String>,
    /// What is wrong and what is expected.
    pub message: String,
}

impl ScenarioError {
    /// An error about `key`.
    pub fn key(file: &str, key: impl Into<String>, message: impl Into<String>) -> Self {
        ScenarioError {
            file: file.to_string(),
            key: Some(key.into()),
            message: message.into(),
        }
    }

    /// An error about the file as a whole.
    pub fn file(file: &str, message: impl Into<String>) -> Self {
        ScenarioError {
            file: file.to_string(),
            key: None,
            message: message.into(),
        }
    }
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.key {
            Some(k) => write!(f, "{}: key `{}`: {}", self.file, k, self.message),
            None => write!(f, "{}: {}", self.file, self.message),
        }
    }
}

impl std::error::Error for ScenarioError {}
