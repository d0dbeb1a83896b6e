//! Finding constraint kinds and solvers by the names scenarios use.

use std::collections::BTreeMap;

use serde::de::DeserializeOwned;

use crate::{Constraint, Solver, System, Units};

/// What a constraint or solver factory may look at while building.
#[derive(Debug, Clone, Copy)]
pub struct BuildContext<'a> {
    /// The system (frames, robots, unknowns, nominal values).
    pub system: &'a System,
    /// The units of the scenario file.
    pub units: Units,
    /// The registry the block is being built from, for solvers that build others (e.g. an
    /// initialiser named in their settings).
    pub registry: &'a Registry,
}

/// A bad constraint or solver block: which key (a dotted path inside the block, if known) and
/// what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{message}", key.as_ref().map(|k| format!("key `{k}`: ")).unwrap_or_default())]
pub struct SpecError {
    /// The offending key, as a dotted path relative to the block.
    pub key: Option<String>,
    /// What is wrong and what was expected.
    pub message: String,
}

impl SpecError {
    /// An error about one key.
    pub fn at(key: impl Into<String>, message: impl Into<String>) -> Self {
        SpecError {
            key: Some(key.into()),
            message: message.into(),
        }
    }
}

/// Deserialises a block into a spec type (which should be `#[serde(deny_unknown_fields)]`),
/// keeping the path of the offending key.
///
/// ```
/// #[derive(Debug, serde::Deserialize)]
/// #[serde(deny_unknown_fields)]
/// struct Spec { camera: String }
/// let table: toml::Table = toml::from_str("camera = 3").unwrap();
/// let err = armcal_problem::parse_spec::<Spec>(&table).unwrap_err();
/// assert_eq!(err.key.as_deref(), Some("camera"));
/// let table: toml::Table = toml::from_str("camera = \"c\"\ncamra = 1").unwrap();
/// let err = armcal_problem::parse_spec::<Spec>(&table).unwrap_err();
/// assert_eq!(err.key.as_deref(), Some("camra"));
/// ```
pub fn parse_spec<T: DeserializeOwned>(table: &toml::Table) -> Result<T, SpecError> {
    let value = toml::Value::Table(table.clone());
    serde_path_to_error::deserialize(value).map_err(|e| {
        // The path already ends in the offending key, unknown fields included.
        let path = e.path().to_string();
        let key = (path != ".").then_some(path);
        SpecError {
            key,
            message: e.into_inner().message().to_string(),
        }
    })
}

/// Builds constraints of one kind from scenario blocks `[[constraints]] type = "<name>"`.
pub trait ConstraintKind: Send + Sync {
    /// The `type` name used in scenarios.
    fn name(&self) -> &'static str;
    /// One line for `--help` and error messages.
    fn summary(&self) -> &'static str;
    /// Builds a constraint from its block (without the `type` key).
    fn build(
        &self,
        spec: &toml::Table,
        ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Constraint>, SpecError>;

    /// The block's spec (the `[[constraints]]` table without `type` and `name`, in the
    /// scenario's `units`) with every measurement noise it states multiplied by `factor`
    /// (finite, > 0): the weighting σ its solvers use and the noise its simulation draws. An
    /// absent key whose default is a noise gets the scaled default written in, in the file's
    /// units ([`noise::scale_key`](crate::noise::scale_key), [`noise::file_length`](crate::noise::file_length)).
    /// At factor 1 the returned spec builds the same constraint as `spec`.
    ///
    /// `Ok(None)` if the kind cannot scale its noise (the default: a kind says nothing about
    /// noise it does not know); `Err` for a noise key of the wrong type, named relative to the
    /// block as [`ConstraintKind::build`] names it. Keys other than noise are left as they
    /// are; values are not otherwise checked (that is [`ConstraintKind::build`]'s job).
    fn scale_noise(
        &self,
        spec: &toml::Table,
        factor: f64,
        units: &Units,
    ) -> Result<Option<toml::Table>, SpecError> {
        let _ = (spec, factor, units);
        Ok(None)
    }
}

/// Builds solvers from scenario blocks `[[solvers]] name = "<name>"`.
pub trait SolverKind: Send + Sync {
    /// The name used in scenarios and on the command line.
    fn name(&self) -> &'static str;
    /// One line for `--help` and error messages.
    fn summary(&self) -> &'static str;
    /// The constraint kinds it solves (by [`ConstraintKind::name`]); empty for any kind
    /// (a general least-squares solver).
    fn accepts(&self) -> &'static [&'static str] {
        &[]
    }
    /// Builds a solver from its settings (an empty table means defaults).
    fn build(
        &self,
        settings: &toml::Table,
        ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Solver>, SpecError>;
}

/// A bundle of constraint kinds and solvers, registered explicitly by the program.
pub trait Plugin {
    /// The plugin's name.
    fn name(&self) -> &'static str;
    /// Registers the plugin's constraint kinds and solvers.
    fn build(&self, registry: &mut Registry) -> Result<(), RegistryError>;
}

/// Name clashes and failed look-ups.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RegistryError {
    /// Two plugins registered the same name.
    #[error("{what} `{name}` is registered twice")]
    Duplicate { what: &'static str, name: String },
    /// A scenario or command line names something not registered.
    #[error("unknown {what} `{name}`; registered: {}", known.join(", "))]
    Unknown {
        what: &'static str,
        name: String,
        known: Vec<String>,
    },
}

/// Constraint kinds and solvers by name.
#[derive(Default)]
pub struct Registry {
    constraints: BTreeMap<&'static str, Box<dyn ConstraintKind>>,
    solvers: BTreeMap<&'static str, Box<dyn SolverKind>>,
    /// Solver names in registration order.
    solver_order: Vec<&'static str>,
}

impl std::fmt::Debug for Registry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Registry")
            .field("constraints", &self.constraints.keys().collect::<Vec<_>>())
            .field("solvers", &self.solvers.keys().collect::<Vec<_>>())
            .finish()
    }
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Registers everything a plugin provides.
    pub fn add_plugin(&mut self, plugin: &dyn Plugin) -> Result<&mut Self, RegistryError> {
        plugin.build(self)?;
        Ok(self)
    }

    /// Registers a constraint kind.
    pub fn add_constraint(
        &mut self,
        kind: Box<dyn ConstraintKind>,
    ) -> Result<&mut Self, RegistryError> {
        let name = kind.name();
        if self.constraints.insert(name, kind).is_some() {
            return Err(RegistryError::Duplicate {
                what: "constraint type",
                name: name.into(),
            });
        }
        Ok(self)
    }

    /// Registers a solver.
    pub fn add_solver(&mut self, kind: Box<dyn SolverKind>) -> Result<&mut Self, RegistryError> {
        let name = kind.name();
        if self.solvers.insert(name, kind).is_some() {
            return Err(RegistryError::Duplicate {
                what: "solver",
                name: name.into(),
            });
        }
        self.solver_order.push(name);
        Ok(self)
    }

    /// The first registered solver that names `kind` among the constraint kinds it accepts
    /// ([`SolverKind::accepts`]; general solvers, which accept any, are not considered): the
    /// specialised method for one block of that kind.
    pub fn specialised_solver(&self, kind: &str) -> Option<&dyn SolverKind> {
        self.solver_order
            .iter()
            .map(|n| self.solvers[n].as_ref())
            .find(|s| s.accepts().contains(&kind))
    }

    /// The constraint kind with this name.
    pub fn constraint(&self, name: &str) -> Result<&dyn ConstraintKind, RegistryError> {
        self.constraints
            .get(name)
            .map(|k| k.as_ref())
            .ok_or_else(|| RegistryError::Unknown {
                what: "constraint type",
                name: name.into(),
                known: self.constraint_names().map(String::from).collect(),
            })
    }

    /// The solver with this name.
    pub fn solver(&self, name: &str) -> Result<&dyn SolverKind, RegistryError> {
        self.solvers
            .get(name)
            .map(|k| k.as_ref())
            .ok_or_else(|| RegistryError::Unknown {
                what: "solver",
                name: name.into(),
                known: self.solver_names().map(String::from).collect(),
            })
    }

    /// Registered constraint kinds, sorted.
    pub fn constraint_names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.constraints.keys().copied()
    }

    /// Registered solvers, sorted.
    pub fn solver_names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.solvers.keys().copied()
    }
}
