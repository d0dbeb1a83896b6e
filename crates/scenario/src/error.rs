//! Errors in scenario files, each located at a file, line and column and naming its key.

use std::fmt;
use std::path::PathBuf;

use armcal_problem::{GraphError, RegistryError, SpecError};

/// Where in a file something is: `file`, `file:line` or `file:line:column` (1-based).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file, as given to [`crate::load`] or [`crate::from_str`].
    pub file: PathBuf,
    /// The 1-based line, if known.
    pub line: Option<usize>,
    /// The 1-based column (in characters), if known.
    pub column: Option<usize>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
            if let Some(column) = self.column {
                write!(f, ":{column}")?;
            }
        }
        Ok(())
    }
}

fn key_prefix(key: &Option<String>) -> String {
    key.as_ref()
        .map(|k| format!("key `{k}`: "))
        .unwrap_or_default()
}

/// A scenario that cannot be loaded.
///
/// Every variant displays as ``file:line:column: key `path`: message`` (the key and position
/// are left out where they do not apply), e.g.
/// ``scenarios/x.toml:12:5: key `robots[0].links[2].alpha`: invalid type: string "a", expected f64``.
/// Key paths use `.` between keys, `[i]` for array elements (0-based) and quote keys that
/// contain dots (`simulation.truth."active.base"`).
///
/// The messages are self-contained: the wrapped errors are kept for matching, not reported
/// again as [`std::error::Error::source`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{}: cannot read the scenario file: {error}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        error: std::io::Error,
    },
    /// The file is not valid TOML.
    #[error("{at}: invalid TOML: {message}")]
    Syntax {
        /// Where the parser stopped.
        at: Location,
        /// The parser's message.
        message: String,
    },
    /// An unknown key, a value of the wrong type, or a value that is not allowed.
    #[error("{at}: {}{message}", key_prefix(key))]
    Invalid {
        /// Where the offending key is written (or the closest enclosing table).
        at: Location,
        /// The offending key path.
        key: Option<String>,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The frames do not form a tree (unknown, duplicate or disconnected frames, two parents, a
    /// loop).
    #[error("{at}: {}{error}", key_prefix(key))]
    Graph {
        /// The `[[frames]]` (or `[[robots]]`) entry involved, where it can be told.
        at: Location,
        /// Its key path.
        key: Option<String>,
        /// The graph builder's error (boxed to keep `Result`s small).
        error: Box<GraphError>,
    },
    /// An unregistered constraint type or solver name.
    #[error("{at}: {}{error}", key_prefix(key))]
    Registry {
        /// Where the name is written.
        at: Location,
        /// Its key path (`constraints[0].type`, `solvers[1].name`).
        key: Option<String>,
        /// The registry's error, listing the registered names.
        error: Box<RegistryError>,
    },
    /// A constraint or solver plugin rejected its block.
    #[error("{at}: {}{}", key_prefix(key), error.message)]
    Spec {
        /// Where the offending key is written.
        at: Location,
        /// The offending key as a path from the top of the file
        /// (`constraints[0].simulation.distance`).
        key: Option<String>,
        /// The plugin's error; its `key` is relative to the block.
        error: Box<SpecError>,
    },
    /// A noise factor ([`crate::Scenario::with_noise_factor`]) that is not a finite number
    /// above 0.
    #[error("noise factor {factor}: expected a finite number > 0")]
    NoiseFactor {
        /// The factor given.
        factor: f64,
    },
    /// A constraint block whose kind cannot scale its measurement noise
    /// ([`ConstraintKind::scale_noise`](armcal_problem::ConstraintKind::scale_noise) returned
    /// `None`), so [`crate::Scenario::with_noise_factor`] cannot apply a factor to it.
    #[error(
        "{at}: {}block `{block}` of type `{kind}` cannot scale its measurement noise (its plugin \
         does not implement `ConstraintKind::scale_noise`)",
        key_prefix(key)
    )]
    NoiseNotScalable {
        /// Where the block's `type` is written.
        at: Location,
        /// Its key path (`constraints[2].type`).
        key: Option<String>,
        /// The block's name.
        block: String,
        /// Its constraint type.
        kind: &'static str,
    },
}

impl ScenarioError {
    /// Where the error is, unless the file could not be read at all.
    pub fn location(&self) -> Option<&Location> {
        match self {
            ScenarioError::Read { .. } | ScenarioError::NoiseFactor { .. } => None,
            ScenarioError::Syntax { at, .. }
            | ScenarioError::NoiseNotScalable { at, .. }
            | ScenarioError::Invalid { at, .. }
            | ScenarioError::Graph { at, .. }
            | ScenarioError::Registry { at, .. }
            | ScenarioError::Spec { at, .. } => Some(at),
        }
    }

    /// Where the error is, to move it.
    pub(crate) fn location_mut(&mut self) -> Option<&mut Location> {
        match self {
            ScenarioError::Read { .. } | ScenarioError::NoiseFactor { .. } => None,
            ScenarioError::Syntax { at, .. }
            | ScenarioError::NoiseNotScalable { at, .. }
            | ScenarioError::Invalid { at, .. }
            | ScenarioError::Graph { at, .. }
            | ScenarioError::Registry { at, .. }
            | ScenarioError::Spec { at, .. } => Some(at),
        }
    }

    /// The offending key path, if the error is about one key.
    pub fn key(&self) -> Option<&str> {
        match self {
            ScenarioError::Read { .. }
            | ScenarioError::Syntax { .. }
            | ScenarioError::NoiseFactor { .. } => None,
            ScenarioError::Invalid { key, .. }
            | ScenarioError::NoiseNotScalable { key, .. }
            | ScenarioError::Graph { key, .. }
            | ScenarioError::Registry { key, .. }
            | ScenarioError::Spec { key, .. } => key.as_deref(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_is_file_line_column_key_message() {
        let at = Location {
            file: "scenarios/x.toml".into(),
            line: Some(12),
            column: Some(5),
        };
        let e = ScenarioError::Invalid {
            at,
            key: Some("robots[0].links[2].alpha".into()),
            message: "invalid type: string \"a\", expected f64".into(),
        };
        assert_eq!(
            e.to_string(),
            "scenarios/x.toml:12:5: key `robots[0].links[2].alpha`: invalid type: string \"a\", expected f64"
        );
        let at = Location {
            file: "x.toml".into(),
            line: None,
            column: None,
        };
        let e = ScenarioError::Invalid {
            at,
            key: None,
            message: "m".into(),
        };
        assert_eq!(e.to_string(), "x.toml: m");
    }
}
