//! From the raw file to a validated [`Scenario`]: units to SI, frames to a graph, plugin
//! blocks to constraints and solvers. Every error is located through its key path.

use std::collections::BTreeSet;
use std::ops::Range;
use std::path::Path;

use armcal_geometry::{Iso3, Matrix4, Vector3, pose, s2};
use armcal_kinematics::{Chain, JointKind, Link as KinLink, Param};
use std::sync::Arc;

use armcal_problem::{
    Block, BuildContext, Coverage, CoverageError, FrameGraph, GraphError, KinematicUnknown, Link,
    Problem, Registry, Robot, RobotId, SimPlan, SpecError, System, Units, Unknown, UnknownId,
    Values,
};
use armcal_sim::Perturbation;
use rand_distr::{Distribution, StandardNormal};
use toml::de::{DeTable, DeValue};

use crate::error::{Location, ScenarioError};
use crate::limits::{
    MAX_ATTEMPTS, MAX_BLOCKS, MAX_FRAMES, MAX_LENGTH_M, MAX_LINKS, MAX_ROBOTS, MAX_SIMULATED_STOPS,
    MAX_SOLVERS,
};
use crate::raw::{
    LinkIndex, RawCalibrate, RawFrame, RawFramePrior, RawJoint, RawKinematicError, RawLink,
    RawModel, RawParam, RawPose, RawRobot, RawScenario, RawSimulation, RawTruth, Selection,
};
use crate::span::{SpanIndex, quote_key};
use crate::{
    BlockPlans, DataFiles, KinematicError, RandomTruth, ReducedParameter, Scenario, Simulation,
    SolverEntry,
};

/// The only schema this version reads.
const SCHEMA_VERSION: i64 = 1;

/// The largest `[simulation].joint_noise` (rad): 90°.
const MAX_JOINT_NOISE_RAD: f64 = std::f64::consts::FRAC_PI_2;

/// The default of `[simulation].max_attempts`.
const DEFAULT_MAX_ATTEMPTS: usize = 200_000;

type Result<T> = std::result::Result<T, ScenarioError>;

/// Parses, validates and builds a scenario.
pub(crate) fn scenario(text: &str, path: &Path, registry: &Registry) -> Result<Scenario> {
    let cx = context(text, path)?;
    // Before anything else: a newer schema may have keys this version does not know.
    cx.check_schema_version(cx.index.root().get_ref())?;
    let raw: RawScenario =
        serde_path_to_error::deserialize(toml::Deserializer::from(cx.index.root().clone()))
            .map_err(|e| cx.serde_error(e))?;
    let mut scenario = cx.build(raw, registry)?;
    scenario.text = text.to_string();
    Ok(scenario)
}

/// The parsed text with its key index, for building and for locating errors.
fn context<'a>(text: &'a str, path: &'a Path) -> Result<Cx<'a>> {
    let root = DeTable::parse(text).map_err(|e| {
        let (line, column) = crate::span::line_col(text, e.span().map_or(0, |s| s.start));
        ScenarioError::Syntax {
            at: Location {
                file: path.to_path_buf(),
                line: Some(line),
                column: Some(column),
            },
            message: e.message().trim().to_string(),
        }
    })?;
    Ok(Cx {
        file: path,
        index: SpanIndex::new(text, root),
    })
}

/// [`Scenario::with_noise_factor`] without the reseed: every block's noise scaled by its kind,
/// `[simulation].joint_noise` scaled, the edited text rebuilt.
pub(crate) fn with_noise_factor(
    scenario: &Scenario,
    factor: f64,
    registry: &Registry,
) -> Result<Scenario> {
    if !(factor.is_finite() && factor > 0.0) {
        return Err(ScenarioError::NoiseFactor { factor });
    }
    let cx = context(&scenario.text, &scenario.path)?;
    let mut root: toml::Table =
        toml::from_str(&scenario.text).map_err(|e| ScenarioError::Syntax {
            at: cx.whole_file(),
            message: e.message().trim().to_string(),
        })?;
    if let Some(toml::Value::Array(blocks)) = root.get_mut("constraints") {
        for (i, block) in blocks.iter_mut().enumerate() {
            let key = format!("constraints[{i}]");
            let toml::Value::Table(table) = block else {
                return Err(cx.invalid(key, "expected a table"));
            };
            let mut spec = table.clone();
            let kind_name = match spec.remove("type") {
                Some(toml::Value::String(name)) => name,
                _ => return Err(cx.invalid(format!("{key}.type"), "expected a string")),
            };
            let name = spec.remove("name");
            let kind = registry.constraint(&kind_name).map_err(|error| {
                let key = format!("{key}.type");
                ScenarioError::Registry {
                    at: cx.at(&key),
                    key: Some(key),
                    error: Box::new(error),
                }
            })?;
            let mut scaled = kind
                .scale_noise(&spec, factor, &scenario.units)
                .map_err(|e| cx.spec_error(&key, e))?
                .ok_or_else(|| {
                    let key = format!("{key}.type");
                    ScenarioError::NoiseNotScalable {
                        at: cx.at(&key),
                        key: Some(key),
                        block: scenario
                            .problem
                            .constraints
                            .get(i)
                            .map_or_else(|| kind_name.clone(), |b| b.name.clone()),
                        kind: kind.name(),
                    }
                })?;
            scaled.insert("type".into(), toml::Value::String(kind_name));
            if let Some(name) = name {
                scaled.insert("name".into(), name);
            }
            *table = scaled;
        }
    }
    if let Some(toml::Value::Table(simulation)) = root.get_mut("simulation") {
        armcal_problem::noise::scale_key(simulation, "joint_noise", factor, None).map_err(|e| {
            let key = format!("simulation.{}", e.key.as_deref().unwrap_or("joint_noise"));
            cx.invalid(key, e.message)
        })?;
    }
    let text = toml::to_string(&root).map_err(|e| ScenarioError::Invalid {
        at: cx.whole_file(),
        key: None,
        message: format!("cannot write the scaled scenario: {e}"),
    })?;
    // An error of the rebuilt scenario is at a key of the edited text; the key is where it
    // was in the original file.
    self::scenario(&text, &scenario.path, registry).map_err(|mut e| {
        let located = e.key().map(|k| cx.at(k));
        if let Some(at) = e.location_mut() {
            *at = located.unwrap_or_else(|| cx.whole_file());
        }
        e
    })
}

/// What every step needs to report errors.
struct Cx<'a> {
    file: &'a Path,
    index: SpanIndex<'a>,
}

impl Cx<'_> {
    /// For errors with no place in the file (a required block that is missing).
    fn whole_file(&self) -> Location {
        Location {
            file: self.file.to_path_buf(),
            line: None,
            column: None,
        }
    }

    fn location_of(&self, span: &Range<usize>) -> Location {
        let (line, column) = self.index.line_col(span.start);
        Location {
            file: self.file.to_path_buf(),
            line: Some(line),
            column: Some(column),
        }
    }

    /// Where a key path is written: the key itself, or the closest enclosing entry that is
    /// (a missing key is reported at its table). A path not found at all has no line.
    fn at(&self, key: &str) -> Location {
        let resolved = self.index.resolve(key);
        if resolved.matched == 0 {
            return self.whole_file();
        }
        self.location_of(&resolved.span)
    }

    fn invalid(&self, key: impl Into<String>, message: impl Into<String>) -> ScenarioError {
        let key = key.into();
        ScenarioError::Invalid {
            at: self.at(&key),
            key: Some(key),
            message: message.into(),
        }
    }

    fn graph_error(&self, key: Option<String>, error: GraphError) -> ScenarioError {
        let at = match &key {
            Some(k) => self.at(k),
            None => self.whole_file(),
        };
        ScenarioError::Graph {
            at,
            key,
            error: Box::new(error),
        }
    }

    fn check_schema_version(&self, root: &DeTable<'_>) -> Result<()> {
        let Some(value) = root.get("schema_version") else {
            return Ok(()); // reported as a missing field by serde, with the other keys
        };
        match value.get_ref() {
            DeValue::Integer(i)
                if i64::from_str_radix(&i.as_str().replace('_', ""), i.radix()) == Ok(SCHEMA_VERSION) =>
            {
                Ok(())
            }
            DeValue::Integer(i) => Err(self.invalid(
                "schema_version",
                format!(
                    "unsupported schema_version {}: this version of armcal reads schema_version = {SCHEMA_VERSION}",
                    i.as_str()
                ),
            )),
            // Wrong types are reported by serde.
            _ => Ok(()),
        }
    }

    fn serde_error(&self, e: serde_path_to_error::Error<toml::de::Error>) -> ScenarioError {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let message = inner.message().to_string();
        let mut key = (path != ".").then(|| self.index.resolve(&path).canonical);
        // serde reports a missing field at its table; name the field itself.
        if let Some(field) = quoted_after(&message, "missing field `") {
            key = Some(join_key(key.as_deref(), &field));
        }
        let at = match (inner.span(), &key) {
            (Some(span), _) => self.location_of(&span),
            (None, Some(k)) => self.at(k),
            (None, None) => self.whole_file(),
        };
        ScenarioError::Invalid { at, key, message }
    }

    /// A plugin's error, with its block-relative key made absolute.
    fn spec_error(&self, block: &str, error: SpecError) -> ScenarioError {
        let key = match &error.key {
            Some(rel) => {
                let full = format!("{block}.{rel}");
                // An unknown field may be named twice (`block.foo.foo`) by some versions of
                // `parse_spec`; keep the path that is actually in the file.
                match quoted_after(&error.message, "unknown field `") {
                    Some(field) if !self.index.resolve(&full).complete => {
                        let shorter = full.strip_suffix(&format!(".{field}")).unwrap_or(&full);
                        if self.index.resolve(shorter).complete {
                            shorter.to_string()
                        } else {
                            full
                        }
                    }
                    _ => full,
                }
            }
            None => block.to_string(),
        };
        let key = self.index.resolve(&key).canonical;
        ScenarioError::Spec {
            at: self.at(&key),
            key: Some(key),
            error: Box::new(error),
        }
    }

    fn build(&self, raw: RawScenario, registry: &Registry) -> Result<Scenario> {
        let units = raw.units;
        if raw.schema_version != SCHEMA_VERSION {
            // Normally caught before deserialising; kept so the raw value is never ignored.
            return Err(self.invalid(
                "schema_version",
                format!("expected schema_version = {SCHEMA_VERSION}"),
            ));
        }
        if raw.name.trim().is_empty() {
            return Err(self.invalid("name", "expected a non-empty name"));
        }
        self.check_counts(&raw)?;
        let (system, reduced_parameters) = self.system(&raw.robots, &raw.frames, &units)?;

        let ctx = BuildContext {
            system: &system,
            units,
            registry,
        };
        let blocks = raw.constraints.len();
        let mut constraints: Vec<Block> = Vec::with_capacity(blocks);
        for (i, block) in raw.constraints.into_iter().enumerate() {
            let key = format!("constraints[{i}]");
            let (kind_name, mut spec) = self.plugin_name(&key, "type", block, || {
                registry.constraint_names().collect()
            })?;
            let name = self.block_name(&key, &mut spec, &kind_name, blocks, &constraints)?;
            let kind = registry.constraint(&kind_name).map_err(|error| {
                let key = format!("{key}.type");
                ScenarioError::Registry {
                    at: self.at(&key),
                    key: Some(key),
                    error: Box::new(error),
                }
            })?;
            let constraint = kind
                .build(&spec, &ctx)
                .map_err(|e| self.spec_error(&key, e))?;
            // Blocks may share a measurement column (two pose blocks both read `camera.x`): a
            // row's block says whose it is. The same name must mean the same quantity.
            for column in constraint.columns() {
                let clash = constraints.iter().enumerate().find_map(|(j, other)| {
                    other
                        .columns()
                        .into_iter()
                        .find(|c| c.name == column.name && c.quantity != column.quantity)
                        .map(|c| (j, c))
                });
                if let Some((j, other)) = clash {
                    return Err(self.invalid(
                        format!("{key}.type"),
                        format!(
                            "`{kind_name}` reads column `{}` as a {}, but constraints[{j}] reads it as a {}; \
                             the blocks' measurement columns must agree",
                            column.name,
                            column.quantity.unit(),
                            other.quantity.unit()
                        ),
                    ));
                }
            }
            constraints.push(Block::new(name, Arc::from(constraint)));
        }

        let base = self.file.parent().unwrap_or_else(|| Path::new(""));
        let data = raw.data.map(|d| DataFiles {
            measurements: base.join(d.measurements),
            validation: d.validation.map(|v| base.join(v)),
        });

        let block_names: Vec<&str> = constraints.iter().map(|b| b.name.as_str()).collect();
        let simulation = raw
            .simulation
            .map(|s| self.simulation(&s, &system, &units, &block_names))
            .transpose()?;

        if raw.solvers.is_empty() {
            let known: Vec<&str> = registry.solver_names().collect();
            return Err(self.invalid(
                "solvers",
                format!(
                    "at least one solver is required: add a [[solvers]] block with `name` = one of: {}",
                    known.join(", ")
                ),
            ));
        }
        let mut solvers = Vec::with_capacity(raw.solvers.len());
        for (i, block) in raw.solvers.into_iter().enumerate() {
            let key = format!("solvers[{i}]");
            let (name, settings) =
                self.plugin_name(&key, "name", block, || registry.solver_names().collect())?;
            let kind = registry.solver(&name).map_err(|error| {
                let key = format!("{key}.name");
                ScenarioError::Registry {
                    at: self.at(&key),
                    key: Some(key),
                    error: Box::new(error),
                }
            })?;
            let solver = kind
                .build(&settings, &ctx)
                .map_err(|e| self.spec_error(&key, e))?;
            solvers.push(SolverEntry { name, solver });
        }

        let problem = Problem {
            system,
            constraints,
        };
        // Before any data: every unknown on some block's path, every robot reached.
        Coverage::of(&problem)
            .map_err(CoverageError::from)
            .and_then(|c| c.check(&problem.system))
            .map_err(|e| self.coverage_error(e, &raw.robots, &raw.frames))?;
        Ok(Scenario {
            path: self.file.to_path_buf(),
            name: raw.name,
            description: raw.description,
            units,
            problem,
            data,
            simulation,
            solvers,
            reduced_parameters,
            text: String::new(), // set by `scenario`, which has the text
        })
    }

    /// The entry counts of [`crate::limits`], before anything is built from the entries: an
    /// error at the first entry past a bound.
    fn check_counts(&self, raw: &RawScenario) -> Result<()> {
        let at_most = |key: &str, len: usize, max: usize, what: &str| {
            if len > max {
                Err(self.invalid(
                    format!("{key}[{max}]"),
                    format!("too many {what}: a scenario declares at most {max}"),
                ))
            } else {
                Ok(())
            }
        };
        at_most("robots", raw.robots.len(), MAX_ROBOTS, "robots")?;
        for (i, robot) in raw.robots.iter().enumerate() {
            let rows = robot.links.as_ref().map_or(0, Vec::len);
            if rows > MAX_LINKS {
                return Err(self.invalid(
                    format!("robots[{i}].links[{MAX_LINKS}]"),
                    format!(
                        "too many links: a robot has at most {MAX_LINKS} (rows base → flange), \
                         `{}` has {}",
                        robot.name, rows
                    ),
                ));
            }
        }
        at_most("frames", raw.frames.len(), MAX_FRAMES, "frames")?;
        at_most(
            "constraints",
            raw.constraints.len(),
            MAX_BLOCKS,
            "constraint blocks",
        )?;
        at_most("solvers", raw.solvers.len(), MAX_SOLVERS, "solvers")
    }

    /// A coverage error at the `[[frames]]` or `[[robots]]` entry it is about.
    fn coverage_error(
        &self,
        error: CoverageError,
        robots: &[RawRobot],
        frames: &[RawFrame],
    ) -> ScenarioError {
        let key = match &error {
            CoverageError::UntouchedUnknown { frame, .. } => frames
                .iter()
                .position(|f| &f.name == frame)
                .map(|i| format!("frames[{i}].unknown")),
            CoverageError::UnreachedRobot { robot, .. } => robots
                .iter()
                .position(|r| &r.name == robot)
                .map(|i| format!("robots[{i}].name")),
            _ => None,
        };
        match key {
            Some(key) => self.invalid(key, error.to_string()),
            None => ScenarioError::Invalid {
                at: self.whole_file(),
                key: Some("constraints".into()),
                message: error.to_string(),
            },
        }
    }

    /// Splits a plugin block into its registry name (`type` or `name`) and the rest.
    fn plugin_name(
        &self,
        block: &str,
        field: &str,
        mut table: toml::Table,
        known: impl Fn() -> Vec<&'static str>,
    ) -> Result<(String, toml::Table)> {
        let key = format!("{block}.{field}");
        match table.remove(field) {
            Some(toml::Value::String(name)) => Ok((name, table)),
            Some(other) => Err(self.invalid(
                key,
                format!(
                    "invalid type: {}, expected a string (one of: {})",
                    other.type_str(),
                    known().join(", ")
                ),
            )),
            None => Err(self.invalid(
                key,
                format!("missing field `{field}` (one of: {})", known().join(", ")),
            )),
        }
    }

    /// The `name` of constraint block `key` (removed from its table): required when the
    /// scenario has several blocks, the kind otherwise; unique; usable as a CSV cell.
    fn block_name(
        &self,
        key: &str,
        spec: &mut toml::Table,
        kind: &str,
        blocks: usize,
        earlier: &[Block],
    ) -> Result<String> {
        let name_key = format!("{key}.name");
        let name = match spec.remove("name") {
            Some(toml::Value::String(name)) => name,
            Some(other) => {
                return Err(self.invalid(
                    name_key,
                    format!("invalid type: {}, expected a string", other.type_str()),
                ));
            }
            None if blocks > 1 => {
                return Err(self.invalid(
                    name_key,
                    format!(
                        "missing field `name`: a scenario with {blocks} constraint blocks names each \
                         (the measurement CSV's column `{}` holds the name)",
                        crate::BLOCK_COLUMN
                    ),
                ));
            }
            None => kind.to_string(),
        };
        check_cell_name(&name).map_err(|m| {
            self.invalid(
                name_key.clone(),
                format!(
                    "block {m}; it is written in the CSV column `{}`",
                    crate::BLOCK_COLUMN
                ),
            )
        })?;
        if let Some(j) = earlier.iter().position(|b| b.name == name) {
            return Err(self.invalid(
                name_key,
                format!("block name `{name}` is already used by constraints[{j}]"),
            ));
        }
        Ok(name)
    }

    /// The robots' kinematic chains, in SI.
    fn chains(&self, robots: &[RawRobot], units: &Units) -> Result<Vec<Chain>> {
        let mut chains = Vec::with_capacity(robots.len());
        let mut robot_names = BTreeSet::new();
        for (i, robot) in robots.iter().enumerate() {
            let key = format!("robots[{i}]");
            check_robot_name(&robot.name).map_err(|m| self.invalid(format!("{key}.name"), m))?;
            if !robot_names.insert(robot.name.as_str()) {
                return Err(self.invalid(
                    format!("{key}.name"),
                    format!("robot `{}` is declared twice", robot.name),
                ));
            }
            let chain = match (&robot.links, &robot.urdf) {
                (Some(_), Some(_)) => {
                    return Err(self.invalid(
                        format!("{key}.urdf"),
                        "a robot takes either `links` (a kinematic table) or `urdf` (a file), not both",
                    ));
                }
                (None, None) => {
                    return Err(self.invalid(
                        key,
                        "missing field `links`: a robot takes `links` (rows base → flange) or `urdf` with `base_link` and `tip_link`",
                    ));
                }
                (None, Some(file)) => self.urdf_chain(&key, robot, file)?,
                (Some(rows), None) => {
                    for field in ["base_link", "tip_link"] {
                        let given = match field {
                            "base_link" => robot.base_link.is_some(),
                            _ => robot.tip_link.is_some(),
                        };
                        if given {
                            return Err(self.invalid(
                                format!("{key}.{field}"),
                                format!(
                                    "`{field}` belongs with `urdf`: this robot has a `links` table"
                                ),
                            ));
                        }
                    }
                    if rows.is_empty() {
                        return Err(self.invalid(
                            format!("{key}.links"),
                            "expected at least one link (rows base → flange)",
                        ));
                    }
                    let links = rows
                        .iter()
                        .enumerate()
                        .map(|(j, l)| self.link(&format!("{key}.links[{j}]"), l, units))
                        .collect::<Result<Vec<_>>>()?;
                    Chain::new(links)
                }
            };
            if chain.links.len() > MAX_LINKS {
                return Err(self.invalid(
                    format!("{key}.tip_link"),
                    format!(
                        "too many links: a robot has at most {MAX_LINKS}, the URDF chain of `{}` has {}",
                        robot.name,
                        chain.links.len()
                    ),
                ));
            }
            chains.push(chain);
        }
        Ok(chains)
    }

    /// A robot's chain from its URDF file (relative to the scenario's folder), from
    /// `base_link` to `tip_link`.
    fn urdf_chain(&self, key: &str, robot: &RawRobot, file: &str) -> Result<Chain> {
        let link_name = |field: &str, v: &Option<String>| -> Result<String> {
            match v {
                Some(name) if !name.trim().is_empty() => Ok(name.clone()),
                _ => Err(self.invalid(
                    format!("{key}.{field}"),
                    format!("missing field `{field}`: a robot from a URDF names the links its chain runs between (`base_link`, `tip_link`)"),
                )),
            }
        };
        let base = link_name("base_link", &robot.base_link)?;
        let tip = link_name("tip_link", &robot.tip_link)?;
        let path = self
            .file
            .parent()
            .unwrap_or_else(|| Path::new("."))
            .join(file);
        armcal_urdf::load_chain(&path, &base, &tip).map_err(|e| {
            let field = match e {
                armcal_urdf::UrdfError::NoSuchLink { ref name, .. } if *name == base => "base_link",
                armcal_urdf::UrdfError::NoSuchLink { .. }
                | armcal_urdf::UrdfError::NotBelow { .. } => "tip_link",
                _ => "urdf",
            };
            self.invalid(format!("{key}.{field}"), format!("{}: {e}", path.display()))
        })
    }

    /// The frame graph, robots and unknowns with their nominal values.
    fn system(
        &self,
        robots: &[RawRobot],
        frames: &[RawFrame],
        units: &Units,
    ) -> Result<(System, Vec<ReducedParameter>)> {
        let chains = self.chains(robots, units)?;
        let (kinematic_unknowns, reduced) = self.kinematic_unknowns(robots, &chains, units)?;

        // `<robot>.base` and `<robot>.flange` exist without a [[frames]] entry; an entry for one
        // of them only adds its parent.
        let implied: BTreeSet<String> = robots
            .iter()
            .flat_map(|r| [base_name(&r.name), flange_name(&r.name)])
            .collect();
        let mut seen = BTreeSet::new();
        for (i, f) in frames.iter().enumerate() {
            if f.name.trim().is_empty() {
                return Err(self.invalid(
                    format!("frames[{i}].name"),
                    "expected a non-empty frame name",
                ));
            }
            if !seen.insert(f.name.as_str()) {
                return Err(self.graph_error(
                    Some(format!("frames[{i}].name")),
                    GraphError::DuplicateFrame(f.name.clone()),
                ));
            }
        }

        let mut builder = FrameGraph::builder();
        for (i, r) in robots.iter().enumerate() {
            builder
                .frame(base_name(&r.name))
                .frame(flange_name(&r.name));
            builder.link(
                base_name(&r.name),
                flange_name(&r.name),
                Link::Chain(RobotId(i)),
            );
        }
        for f in frames.iter().filter(|f| !implied.contains(&f.name)) {
            builder.frame(f.name.clone());
        }
        let mut nominal_unknowns = Vec::new();
        let mut unknown_frames = Vec::new();
        for (i, f) in frames.iter().enumerate() {
            let key = format!("frames[{i}]");
            if f.prior.is_some() && !f.unknown {
                return Err(self.invalid(
                    format!("{key}.prior"),
                    format!(
                        "frame `{}` is not unknown: a `prior` is only allowed with `unknown = true`",
                        f.name
                    ),
                ));
            }
            let Some(parent) = &f.parent else {
                if f.unknown {
                    return Err(self.invalid(
                        format!("{key}.unknown"),
                        format!("frame `{}` has no parent: only a transform from a parent can be unknown", f.name),
                    ));
                }
                if f.pose.is_some() {
                    return Err(self.invalid(
                        format!("{key}.pose"),
                        format!(
                            "frame `{}` has no parent: a pose is relative to a `parent`",
                            f.name
                        ),
                    ));
                }
                continue;
            };
            let nominal = self.pose(&format!("{key}.pose"), f.pose.as_ref(), units)?;
            let link = if f.unknown {
                let id = UnknownId(nominal_unknowns.len());
                nominal_unknowns.push(nominal);
                let prior = f
                    .prior
                    .as_ref()
                    .map(|p| self.frame_prior(&format!("{key}.prior"), p, units))
                    .transpose()?;
                unknown_frames.push((f.name.as_str(), parent.as_str(), prior));
                Link::Unknown(id)
            } else {
                Link::Fixed(nominal)
            };
            builder.link(parent.clone(), f.name.clone(), link);
        }
        let graph = builder
            .build()
            .map_err(|e| self.graph_error(graph_error_key(&e, robots, frames), e))?;

        let frame = |name: &str| graph.frame(name).map_err(|e| self.graph_error(None, e));
        let robots = robots
            .iter()
            .enumerate()
            .map(|(i, r)| {
                Ok(Robot {
                    name: r.name.clone(),
                    id: RobotId(i),
                    base: frame(&base_name(&r.name))?,
                    flange: frame(&flange_name(&r.name))?,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let unknowns = unknown_frames
            .iter()
            .enumerate()
            .map(|(i, (name, parent, prior))| {
                Ok(Unknown {
                    id: UnknownId(i),
                    frame: frame(name)?,
                    parent: frame(parent)?,
                    name: name.to_string(),
                    parent_name: parent.to_string(),
                    prior_sigma: *prior,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok((
            System {
                graph,
                robots,
                unknowns,
                nominal: Values {
                    unknowns: nominal_unknowns,
                    chains,
                },
                kinematic_unknowns,
            },
            reduced,
        ))
    }

    /// `frames[i].prior`: `[θx, θy, θz, ρx, ρy, ρz]` in SI, infinite where no key is given.
    fn frame_prior(&self, key: &str, raw: &RawFramePrior, units: &Units) -> Result<[f64; 6]> {
        let r = match raw.rotation {
            Some(v) => units.angle_to_si(self.sigma(&format!("{key}.rotation"), v)?),
            None => f64::INFINITY,
        };
        let t = match raw.translation {
            Some(v) => units.length_to_si(self.sigma(&format!("{key}.translation"), v)?),
            None => f64::INFINITY,
        };
        Ok([r, r, r, t, t, t])
    }

    /// A prior standard deviation: finite and > 0 (file units, unchanged).
    fn sigma(&self, key: &str, v: f64) -> Result<f64> {
        let v = self.finite(key, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(key, format!("expected a standard deviation > 0, got {v}")))
        }
    }

    /// The `[[robots.calibrate]]` entries of every robot: robots in order, each robot's
    /// parameters in `Chain::parameters()` order.
    fn kinematic_unknowns(
        &self,
        robots: &[RawRobot],
        chains: &[Chain],
        units: &Units,
    ) -> Result<(Vec<KinematicUnknown>, Vec<ReducedParameter>)> {
        let mut out = Vec::new();
        let mut reduced = Vec::new();
        for (r, (robot, chain)) in robots.iter().zip(chains).enumerate() {
            let params = chain.parameters();
            // Per chain parameter: the entry that selected it and its prior (SI).
            let mut selected: Vec<Option<(usize, Option<f64>)>> = vec![None; params.len()];
            for (c, entry) in robot.calibrate.iter().enumerate() {
                let key = format!("robots[{r}].calibrate[{c}]");
                for (k, prior) in self.calibrate_entry(&key, entry, chain, units)? {
                    if let Some((first, _)) = selected[k] {
                        let (link, param) = params[k];
                        return Err(self.invalid(
                            overlap_key(&key, entry, link, param),
                            format!(
                                "parameter `{}` is selected twice: `robots[{r}].calibrate[{first}]` already selects it",
                                kinematic_name(&robot.name, link, param)
                            ),
                        ));
                    }
                    selected[k] = Some((c, prior));
                }
            }
            // A URDF-native parameterisation repeats motions (a joint's offset and the yaw
            // about its axis, corrections along parallel axes): keep an identifiable set, and
            // name what is left at the file's values and why.
            if chain.links.iter().any(|l| l.model.name() == "urdf") {
                let candidates: Vec<usize> = (0..selected.len())
                    .filter(|&k| selected[k].is_some())
                    .collect();
                for removed in chain.reduce_parameters(&candidates).removed {
                    if let Some(s) = selected.get_mut(removed.parameter) {
                        *s = None;
                    }
                    let name_of = |k: usize| {
                        params
                            .get(k)
                            .map(|&(link, param)| kinematic_name(&robot.name, link, param))
                            .unwrap_or_default()
                    };
                    let terms: Vec<String> = removed
                        .combination
                        .iter()
                        .map(|&(k, c)| format!("{:+.4}·{}", c, name_of(k)))
                        .collect();
                    reduced.push(ReducedParameter {
                        name: name_of(removed.parameter),
                        same_as: terms.join(" "),
                    });
                }
            }
            for (k, s) in selected.into_iter().enumerate() {
                if let Some((_, prior_sigma)) = s {
                    let (link, param) = params[k];
                    out.push(KinematicUnknown {
                        robot: RobotId(r),
                        index: k,
                        name: kinematic_name(&robot.name, link, param),
                        prior_sigma,
                    });
                }
            }
        }
        Ok((out, reduced))
    }

    /// The chain parameters (indices into `Chain::parameters()`) one entry selects, with their
    /// prior standard deviations in SI.
    fn calibrate_entry(
        &self,
        key: &str,
        entry: &RawCalibrate,
        chain: &Chain,
        units: &Units,
    ) -> Result<Vec<(usize, Option<f64>)>> {
        let n = chain.links.len();
        let links: Vec<usize> = match &entry.links {
            Selection::All => (0..n).collect(),
            Selection::List(list) => {
                if list.is_empty() {
                    return Err(self.invalid(
                        format!("{key}.links"),
                        "expected \"all\" or a non-empty list of 1-based link indices",
                    ));
                }
                let mut links = Vec::with_capacity(list.len());
                for (j, &LinkIndex(i)) in list.iter().enumerate() {
                    let k = format!("{key}.links[{j}]");
                    let index = usize::try_from(i).ok().filter(|i| (1..=n).contains(i));
                    let Some(index) = index else {
                        return Err(self.invalid(
                            k,
                            format!("link {i} is out of range: the robot has links 1 to {n}"),
                        ));
                    };
                    if links.contains(&(index - 1)) {
                        return Err(self.invalid(k, format!("link {i} is listed twice")));
                    }
                    links.push(index - 1);
                }
                links
            }
        };
        // The parameters the selected links' models have, in first-seen order.
        let mut offered: Vec<Param> = Vec::new();
        for &l in &links {
            for p in chain.links[l].parameters() {
                if !offered.contains(p) {
                    offered.push(*p);
                }
            }
        }
        let wanted: Vec<Param> = match &entry.parameters {
            Selection::All => offered.clone(),
            Selection::List(list) => {
                if list.is_empty() {
                    return Err(self.invalid(
                        format!("{key}.parameters"),
                        "expected \"all\" or a non-empty list of parameter names",
                    ));
                }
                let mut wanted = Vec::with_capacity(list.len());
                for (j, RawParam(name)) in list.iter().enumerate() {
                    let k = format!("{key}.parameters[{j}]");
                    let Some(p) = offered.iter().find(|p| p.name() == name).copied() else {
                        let names: Vec<&str> = offered.iter().map(|p| p.name()).collect();
                        let message = match models_with(name) {
                            Some(models) => {
                                format!("no selected link has a `{name}`: only {models} links do")
                            }
                            None => format!(
                                "no selected link has a `{name}`: the selected links have {}",
                                names.join(", ")
                            ),
                        };
                        return Err(self.invalid(k, message));
                    };
                    if wanted.contains(&p) {
                        return Err(
                            self.invalid(k, format!("parameter `{}` is listed twice", p.name()))
                        );
                    }
                    wanted.push(p);
                }
                wanted
            }
        };
        let chosen: Vec<(usize, Param)> = chain
            .parameters()
            .into_iter()
            .enumerate()
            .filter(|(_, (l, p))| links.contains(l) && wanted.contains(p))
            .map(|(k, (_, p))| (k, p))
            .collect();
        let (mut angle, mut length) = (None, None);
        if let Some(prior) = &entry.prior {
            let pkey = format!("{key}.prior");
            if let Some(v) = prior.angle {
                let k = format!("{pkey}.angle");
                if !chosen.iter().any(|(_, p)| !is_length(*p)) {
                    return Err(self.invalid(
                        k,
                        "no parameter selected by this entry is an angle (alpha, theta, beta; a URDF joint's offset, droll, dpitch, dyaw)",
                    ));
                }
                angle = Some(units.angle_to_si(self.sigma(&k, v)?));
            }
            if let Some(v) = prior.length {
                let k = format!("{pkey}.length");
                if !chosen.iter().any(|(_, p)| is_length(*p)) {
                    return Err(
                        self.invalid(k, "no parameter selected by this entry is a length (a, d; a URDF joint's dx, dy, dz)")
                    );
                }
                length = Some(units.length_to_si(self.sigma(&k, v)?));
            }
        }
        Ok(chosen
            .into_iter()
            .map(|(k, p)| (k, if is_length(p) { length } else { angle }))
            .collect())
    }

    fn link(&self, key: &str, raw: &RawLink, units: &Units) -> Result<KinLink> {
        let model = raw.model.name();
        let (takes, forbidden) = match raw.model {
            RawModel::Dh | RawModel::ModifiedDh => ("alpha, a, d and theta", ("beta", raw.beta)),
            RawModel::Hayati => ("alpha, a, theta and beta", ("d", raw.d)),
        };
        if forbidden.1.is_some() {
            return Err(self.invalid(
                format!("{key}.{}", forbidden.0),
                format!(
                    "a `{model}` link has no `{}`: it takes {takes}",
                    forbidden.0
                ),
            ));
        }
        let get = |name: &str, v: Option<f64>| -> Result<f64> {
            let v = v.ok_or_else(|| {
                self.invalid(
                    format!("{key}.{name}"),
                    format!("missing field `{name}`: a `{model}` link takes {takes}"),
                )
            })?;
            self.finite(&format!("{key}.{name}"), v)
        };
        let angle = |name: &str, v: Option<f64>| get(name, v).map(|x| units.angle_to_si(x));
        let length = |name: &str, v: Option<f64>| get(name, v).map(|x| units.length_to_si(x));
        let mut link = match raw.model {
            RawModel::Dh => KinLink::dh(
                angle("alpha", raw.alpha)?,
                length("a", raw.a)?,
                length("d", raw.d)?,
                angle("theta", raw.theta)?,
            ),
            RawModel::ModifiedDh => KinLink::modified_dh(
                angle("alpha", raw.alpha)?,
                length("a", raw.a)?,
                length("d", raw.d)?,
                angle("theta", raw.theta)?,
            ),
            RawModel::Hayati => KinLink::hayati(
                angle("alpha", raw.alpha)?,
                length("a", raw.a)?,
                angle("theta", raw.theta)?,
                angle("beta", raw.beta)?,
            ),
        };
        link.joint = match raw.joint {
            RawJoint::Revolute => JointKind::Revolute,
            RawJoint::Prismatic => JointKind::Prismatic,
            RawJoint::Fixed => JointKind::Fixed,
        };
        if let Some([lo, hi]) = raw.limits {
            let lkey = format!("{key}.limits");
            let to_si = match raw.joint {
                RawJoint::Revolute => |u: &Units, x| u.angle_to_si(x),
                RawJoint::Prismatic => |u: &Units, x| u.length_to_si(x),
                RawJoint::Fixed => {
                    return Err(self.invalid(lkey, "a fixed link has no joint to limit"));
                }
            };
            let (lo, hi) = (self.finite(&lkey, lo)?, self.finite(&lkey, hi)?);
            if lo > hi {
                return Err(self.invalid(
                    lkey,
                    format!("expected [min, max] with min ≤ max, got [{lo}, {hi}]"),
                ));
            }
            link.limits = Some([to_si(units, lo), to_si(units, hi)]);
        }
        Ok(link)
    }

    /// A pose, its translation within [`MAX_LENGTH_M`].
    fn pose(&self, key: &str, raw: Option<&RawPose>, units: &Units) -> Result<Iso3> {
        let pose = self.parsed_pose(key, raw, units)?;
        // The largest coordinate: the norm of a huge vector overflows.
        let distance = pose.translation.vector.amax();
        if distance > MAX_LENGTH_M {
            let which = match raw {
                Some(r) if r.matrix.is_some() => "matrix",
                _ => "xyz",
            };
            return Err(self.invalid(
                format!("{key}.{which}"),
                format!(
                    "a translation of {:e} {} is beyond any robot cell: at most {:e} {} ({} km)",
                    units.length_from_si(distance),
                    units.length_name(),
                    units.length_from_si(MAX_LENGTH_M),
                    units.length_name(),
                    MAX_LENGTH_M / 1e3
                ),
            ));
        }
        Ok(pose)
    }

    fn parsed_pose(&self, key: &str, raw: Option<&RawPose>, units: &Units) -> Result<Iso3> {
        let Some(raw) = raw else {
            return Ok(Iso3::identity());
        };
        let finite = |k: &str, values: &[f64]| {
            values
                .iter()
                .try_for_each(|v| self.finite(&format!("{key}.{k}"), *v).map(drop))
        };
        finite("xyz", raw.xyz.as_ref().map_or(&[], |v| v.as_slice()))?;
        finite("rpy", raw.rpy.as_ref().map_or(&[], |v| v.as_slice()))?;
        finite(
            "quat_wxyz",
            raw.quat_wxyz.as_ref().map_or(&[], |v| v.as_slice()),
        )?;
        finite(
            "matrix",
            raw.matrix.as_ref().map_or(&[], |m| m.as_flattened()),
        )?;
        let geometry = |k: &str, e: armcal_geometry::GeometryError| {
            self.invalid(format!("{key}.{k}"), e.to_string())
        };
        if let Some(rows) = raw.matrix {
            if raw.xyz.is_some() || raw.rpy.is_some() || raw.quat_wxyz.is_some() {
                return Err(self.invalid(
                    format!("{key}.matrix"),
                    "`matrix` cannot be combined with `xyz`, `rpy` or `quat_wxyz`",
                ));
            }
            let mut m = Matrix4::from_fn(|i, j| rows[i][j]);
            for i in 0..3 {
                m[(i, 3)] = units.length_to_si(m[(i, 3)]);
            }
            return pose::from_matrix(&m).map_err(|e| geometry("matrix", e));
        }
        let xyz = raw.xyz.unwrap_or([0.0; 3]).map(|v| units.length_to_si(v));
        match (raw.rpy, raw.quat_wxyz) {
            (Some(_), Some(_)) => Err(self.invalid(
                format!("{key}.quat_wxyz"),
                "give either `rpy` or `quat_wxyz`, not both",
            )),
            (_, Some(q)) => pose::from_xyz_quat_wxyz(xyz, q).map_err(|e| geometry("quat_wxyz", e)),
            (rpy, None) => {
                let rpy = rpy.unwrap_or([0.0; 3]).map(|v| units.angle_to_si(v));
                pose::from_xyz_rpy(xyz, rpy).map_err(|e| geometry("rpy", e))
            }
        }
    }

    fn simulation(
        &self,
        raw: &RawSimulation,
        system: &System,
        units: &Units,
        block_names: &[&str],
    ) -> Result<Simulation> {
        let plan_size = |key: &str, v: usize| {
            if v == 0 {
                Err(self.invalid(key, "expected at least 1"))
            } else if v > MAX_SIMULATED_STOPS {
                Err(self.invalid(
                    key,
                    format!("expected at most {MAX_SIMULATED_STOPS}, got {v}"),
                ))
            } else {
                Ok(v)
            }
        };
        // Reported at `key`: the plan's `points_per_constraint`, or its `constraints` when the
        // file gives only that.
        let stops = |key: &str, plan: SimPlan| {
            let n = plan.constraints.saturating_mul(plan.points_per_constraint);
            if n > MAX_SIMULATED_STOPS {
                Err(self.invalid(
                    key,
                    format!(
                        "{} constraints × {} points_per_constraint = {n} stops: expected at most \
                         {MAX_SIMULATED_STOPS} stops in one simulation",
                        plan.constraints, plan.points_per_constraint
                    ),
                ))
            } else {
                Ok(plan)
            }
        };
        let joint_noise = self.finite("simulation.joint_noise", raw.joint_noise.unwrap_or(0.0))?;
        let joint_noise_rad = units.angle_to_si(joint_noise);
        // A reading scattered by more than a quarter turn is not a joint reading; past that
        // the simulation would only clip noise at the joint limits.
        if !(0.0..MAX_JOINT_NOISE_RAD).contains(&joint_noise_rad) {
            return Err(self.invalid(
                "simulation.joint_noise",
                format!(
                    "expected a standard deviation ≥ 0 and below {} {}, got {joint_noise}",
                    units.angle_from_si(MAX_JOINT_NOISE_RAD),
                    units.angle_name()
                ),
            ));
        }
        let max_attempts = raw.max_attempts.unwrap_or(DEFAULT_MAX_ATTEMPTS);
        if !(1..=MAX_ATTEMPTS).contains(&max_attempts) {
            return Err(self.invalid(
                "simulation.max_attempts",
                format!("expected at least 1 and at most {MAX_ATTEMPTS}, got {max_attempts}"),
            ));
        }
        let plan = stops(
            "simulation.points_per_constraint",
            SimPlan {
                constraints: plan_size("simulation.constraints", raw.constraints)?,
                points_per_constraint: plan_size(
                    "simulation.points_per_constraint",
                    raw.points_per_constraint,
                )?,
                joint_noise_rad,
                first_id: 1,
                block: 0,
                max_attempts,
            },
        )?;
        let validation = raw
            .validation
            .as_ref()
            .map(|v| {
                stops(
                    "simulation.validation.points_per_constraint",
                    SimPlan {
                        constraints: plan_size("simulation.validation.constraints", v.constraints)?,
                        points_per_constraint: plan_size(
                            "simulation.validation.points_per_constraint",
                            v.points_per_constraint,
                        )?,
                        joint_noise_rad,
                        first_id: 1,
                        block: 0,
                        max_attempts,
                    },
                )
            })
            .transpose()?;

        let mut truth = system.nominal.clone();
        let mut random_truth = Vec::new();
        for (name, t) in &raw.truth {
            let key = format!("simulation.truth.{}", quote_key(name));
            let unknown = system.unknown_named(name).ok_or_else(|| {
                let unknowns: Vec<&str> = system.unknowns.iter().map(|u| u.name.as_str()).collect();
                let what = if system.graph.frame(name).is_ok() {
                    format!("frame `{name}` is not unknown (its [[frames]] entry has no `unknown = true`)")
                } else {
                    format!("there is no frame `{name}`")
                };
                self.invalid(
                    key.clone(),
                    format!("{what}; a true value can only be given for an unknown frame: {}", unknowns.join(", ")),
                )
            })?;
            let nominal = system
                .nominal
                .unknowns
                .get(unknown.id.0)
                .copied()
                .unwrap_or_else(Iso3::identity);
            let perturbation = self.perturbation(&key, t, units, &nominal)?;
            let fixed = perturbation.apply(&nominal);
            if let Some(slot) = truth.unknowns.get_mut(unknown.id.0) {
                *slot = fixed;
            }
            if t.random_rotation.is_some() || t.random_translation.is_some() {
                let angle = t.angle_unit.unwrap_or(units.angle);
                let sigma = |name: &str, v: Option<f64>| -> Result<f64> {
                    let k = format!("{key}.{name}");
                    let v = self.finite(&k, v.unwrap_or(0.0))?;
                    if v < 0.0 {
                        return Err(
                            self.invalid(k, format!("expected a standard deviation ≥ 0, got {v}"))
                        );
                    }
                    Ok(v)
                };
                random_truth.push(RandomTruth {
                    unknown: unknown.id,
                    frame: name.clone(),
                    fixed,
                    rotation: sigma("random_rotation", t.random_rotation)?
                        * Units { angle, ..*units }.radians_per_angle(),
                    translation: units
                        .length_to_si(sigma("random_translation", t.random_translation)?),
                });
            }
        }
        draw_random_truth(&random_truth, raw.seed, &mut truth.unknowns);
        let kinematic_error = raw
            .kinematic_error
            .as_ref()
            .map(|k| self.kinematic_error(k, system, units))
            .transpose()?;
        truth.chains = true_chains(&system.nominal.chains, kinematic_error.as_ref(), raw.seed);
        for name in raw.blocks.keys() {
            if !block_names.contains(&name.as_str()) {
                return Err(self.invalid(
                    format!("simulation.blocks.{}", quote_key(name)),
                    format!(
                        "there is no constraint block `{name}`; blocks: {}",
                        block_names.join(", ")
                    ),
                ));
            }
        }
        let blocks = block_names
            .iter()
            .map(|name| {
                let Some(sizes) = raw.blocks.get(*name) else {
                    return Ok(BlockPlans {
                        measurements: plan.clone(),
                        validation: validation.clone(),
                    });
                };
                let key = format!("simulation.blocks.{}", quote_key(name));
                let given = if sizes.points_per_constraint.is_some() {
                    "points_per_constraint"
                } else {
                    "constraints"
                };
                let measurements = stops(
                    &format!("{key}.{given}"),
                    SimPlan {
                        constraints: match sizes.constraints {
                            Some(n) => plan_size(&format!("{key}.constraints"), n)?,
                            None => plan.constraints,
                        },
                        points_per_constraint: match sizes.points_per_constraint {
                            Some(n) => plan_size(&format!("{key}.points_per_constraint"), n)?,
                            None => plan.points_per_constraint,
                        },
                        ..plan.clone()
                    },
                )?;
                let block_validation = match (&sizes.validation, &validation) {
                    (Some(v), Some(base)) => Some(stops(
                        &format!("{key}.validation.points_per_constraint"),
                        SimPlan {
                            constraints: plan_size(
                                &format!("{key}.validation.constraints"),
                                v.constraints,
                            )?,
                            points_per_constraint: plan_size(
                                &format!("{key}.validation.points_per_constraint"),
                                v.points_per_constraint,
                            )?,
                            ..base.clone()
                        },
                    )?),
                    (Some(_), None) => {
                        return Err(self.invalid(
                            format!("{key}.validation"),
                            "a block's validation size needs a [simulation.validation] table",
                        ));
                    }
                    (None, v) => v.clone(),
                };
                Ok(BlockPlans {
                    measurements,
                    validation: block_validation,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Simulation {
            seed: raw.seed,
            plan,
            validation,
            truth,
            kinematic_error,
            random_truth,
            blocks,
        })
    }

    /// `[simulation.kinematic_error]` in SI.
    fn kinematic_error(
        &self,
        raw: &RawKinematicError,
        system: &System,
        units: &Units,
    ) -> Result<KinematicError> {
        const KEY: &str = "simulation.kinematic_error";
        let sigma = |name: &str, v: Option<f64>| -> Result<Option<f64>> {
            v.map(|v| {
                let key = format!("{KEY}.{name}");
                let v = self.finite(&key, v)?;
                if v < 0.0 {
                    return Err(
                        self.invalid(key, format!("expected a standard deviation ≥ 0, got {v}"))
                    );
                }
                Ok(v)
            })
            .transpose()
        };
        let angle = sigma("angle", raw.angle)?.unwrap_or(0.0);
        let length = sigma("length", raw.length)?.unwrap_or(0.0);
        let angle_of = |name: &str, v: Option<f64>| -> Result<f64> {
            Ok(units.angle_to_si(sigma(name, v)?.unwrap_or(angle)))
        };
        let length_of = |name: &str, v: Option<f64>| -> Result<f64> {
            Ok(units.length_to_si(sigma(name, v)?.unwrap_or(length)))
        };
        let robots = match &raw.robots {
            None => system.robots.iter().map(|r| r.id).collect(),
            Some(names) => {
                let key = format!("{KEY}.robots");
                if names.is_empty() {
                    return Err(self.invalid(
                        key,
                        "expected at least one robot name (leave `robots` out for all robots)",
                    ));
                }
                let mut ids = BTreeSet::new();
                for (j, name) in names.iter().enumerate() {
                    let k = format!("{key}[{j}]");
                    let robot = system.robot(name).ok_or_else(|| {
                        let known: Vec<&str> =
                            system.robots.iter().map(|r| r.name.as_str()).collect();
                        self.invalid(
                            k.clone(),
                            format!("there is no robot `{name}`; robots: {}", known.join(", ")),
                        )
                    })?;
                    if !ids.insert(robot.id) {
                        return Err(self.invalid(k, format!("robot `{name}` is listed twice")));
                    }
                }
                ids.into_iter().collect()
            }
        };
        Ok(KinematicError {
            angle: units.angle_to_si(angle),
            length: units.length_to_si(length),
            alpha: angle_of("alpha", raw.alpha)?,
            a: length_of("a", raw.a)?,
            d: length_of("d", raw.d)?,
            theta: angle_of("theta", raw.theta)?,
            beta: angle_of("beta", raw.beta)?,
            robots,
        })
    }

    fn perturbation(
        &self,
        key: &str,
        raw: &RawTruth,
        units: &Units,
        nominal: &Iso3,
    ) -> Result<Perturbation> {
        let angle_units = Units {
            angle: raw.angle_unit.unwrap_or(units.angle),
            ..*units
        };
        let vector =
            |name: &str, v: Option<[f64; 3]>, scale: f64| -> Result<Option<Vector3<f64>>> {
                v.map(|v| {
                    let k = format!("{key}.{name}");
                    Ok(Vector3::new(
                        self.finite(&k, v[0])?,
                        self.finite(&k, v[1])?,
                        self.finite(&k, v[2])?,
                    ) * scale)
                })
                .transpose()
            };
        let p = Perturbation {
            rotation: vector("rotation", raw.rotation, angle_units.radians_per_angle())?,
            child_from_parent_rotation: vector(
                "child_from_parent_rotation",
                raw.child_from_parent_rotation,
                angle_units.radians_per_angle(),
            )?,
            z_axis: vector("z_axis", raw.z_axis, 1.0)?,
            translation: vector("translation", raw.translation, units.metres_per_length())?,
        };
        if let Some(dz) = p.z_axis {
            // `Perturbation::apply` would silently skip a Δz that cancels the axis.
            let rotated = Perturbation {
                z_axis: None,
                translation: None,
                ..p
            }
            .apply(nominal);
            if s2::direction(&(rotated.rotation * Vector3::z() + dz)).is_err() {
                return Err(self.invalid(
                    format!("{key}.z_axis"),
                    "z + Δz is (nearly) zero: expected a small change of the z axis",
                ));
            }
        }
        Ok(p)
    }

    fn finite(&self, key: &str, v: f64) -> Result<f64> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.invalid(key, format!("expected a finite number, got {v}")))
        }
    }
}

/// The true robots of a simulation from `seed`: the nominal chains with the random kinematic
/// error `k` applied, if there is one.
pub(crate) fn true_chains(nominal: &[Chain], k: Option<&KinematicError>, seed: u64) -> Vec<Chain> {
    let mut chains = nominal.to_vec();
    if let Some(k) = k {
        apply_kinematic_error(k, seed, &mut chains);
    }
    chains
}

/// Sets the true value of each unknown with a random truth: its fixed value perturbed by the
/// draws of its own stream from `seed` (see [`RandomTruth`]).
pub(crate) fn draw_random_truth(random: &[RandomTruth], seed: u64, unknowns: &mut [Iso3]) {
    for r in random {
        let mut rng = armcal_sim::stream(seed, &format!("truth:{}", r.frame));
        let w = armcal_sim::normal3(&mut rng) * r.rotation;
        let n = armcal_sim::normal3(&mut rng) * r.translation;
        if let Some(slot) = unknowns.get_mut(r.unknown.0) {
            *slot = Iso3::from_parts(
                (r.fixed.translation.vector + n).into(),
                r.fixed.rotation * nalgebra::UnitQuaternion::from_scaled_axis(w),
            );
        }
    }
}

/// Adds `sigma·N(0, 1)` to every kinematic parameter of the listed robots: one stream, robots
/// in id order, parameters in `Chain::parameters()` order.
fn apply_kinematic_error(k: &KinematicError, seed: u64, chains: &mut [Chain]) {
    let mut rng = armcal_sim::stream(seed, "kinematic_error");
    for id in &k.robots {
        let Some(chain) = chains.get_mut(id.0) else {
            continue;
        };
        for (link, param) in chain.parameters() {
            let n: f64 = StandardNormal.sample(&mut rng);
            let l = &mut chain.links[link];
            if let Some(v) = l.get(param) {
                l.set(param, v + k.sigma(param) * n);
            }
        }
    }
}

/// `<robot>.link<i>.<param>` with i 1-based, as `KinematicUnknown::name`.
fn kinematic_name(robot: &str, link: usize, param: Param) -> String {
    format!("{robot}.link{}.{}", link + 1, param.name())
}

/// The built-in link models that have a parameter of this name, for messages.
fn models_with(name: &str) -> Option<String> {
    use armcal_kinematics::{Dh, Hayati, LinkModel, ModifiedDh, UrdfJoint};
    let urdf = UrdfJoint::new("", Iso3::identity(), Vector3::z(), JointKind::Revolute);
    let models: [&dyn LinkModel; 4] = [&Dh, &ModifiedDh, &Hayati, &urdf];
    let names: Vec<String> = models
        .iter()
        .filter(|m| m.parameters().iter().any(|p| p.name() == name))
        .map(|m| format!("`{}`", m.name()))
        .collect();
    (!names.is_empty()).then(|| names.join(" and "))
}

/// Whether a parameter is a length; the others are angles.
fn is_length(param: Param) -> bool {
    param.is_length()
}

/// The most precise key of a `[[robots.calibrate]]` entry that selects `(link, param)` again:
/// the parameter in its `parameters` list, else the link in its `links` list, else the entry.
fn overlap_key(key: &str, entry: &RawCalibrate, link: usize, param: Param) -> String {
    let in_parameters = match &entry.parameters {
        Selection::List(list) => list.iter().position(|p| p.0 == param.name()),
        Selection::All => None,
    };
    let in_links = match &entry.links {
        Selection::List(list) => list
            .iter()
            .position(|&LinkIndex(i)| usize::try_from(i) == Ok(link + 1)),
        Selection::All => None,
    };
    match (in_parameters, in_links) {
        (Some(j), _) => format!("{key}.parameters[{j}]"),
        (None, Some(j)) => format!("{key}.links[{j}]"),
        (None, None) => key.to_string(),
    }
}

fn base_name(robot: &str) -> String {
    format!("{robot}.base")
}

fn flange_name(robot: &str) -> String {
    format!("{robot}.flange")
}

/// Robot names become frame names and CSV column prefixes.
fn check_robot_name(name: &str) -> std::result::Result<(), String> {
    check_cell_name(name)
        .map_err(|m| format!("robot {m}; it is used in CSV column names (`{name}.q1`)"))
}

/// A name written into a CSV header or cell: non-empty, without spaces, commas or quotes.
/// The message completes "robot …" or "block …".
fn check_cell_name(name: &str) -> std::result::Result<(), String> {
    if name.is_empty() {
        return Err("name is empty: expected a non-empty name".into());
    }
    match name
        .chars()
        .find(|c| c.is_whitespace() || c.is_control() || *c == ',' || *c == '"')
    {
        Some(c) => Err(format!("name `{name}` contains {c:?}")),
        None => Ok(()),
    }
}

/// The [[frames]] (or [[robots]]) entry a graph error is about, as a key path.
fn graph_error_key(e: &GraphError, robots: &[RawRobot], frames: &[RawFrame]) -> Option<String> {
    let entry = |pred: &dyn Fn(&RawFrame) -> bool, field: &str| {
        frames
            .iter()
            .position(pred)
            .map(|i| format!("frames[{i}]{field}"))
    };
    let robot_with = |name: &str| {
        robots
            .iter()
            .position(|r| base_name(&r.name) == name || flange_name(&r.name) == name)
            .map(|i| format!("robots[{i}].name"))
    };
    match e {
        GraphError::UnknownFrame { name, .. } => {
            entry(&|f| f.parent.as_deref() == Some(name), ".parent")
        }
        GraphError::DuplicateFrame(name) => {
            entry(&|f| &f.name == name, ".name").or_else(|| robot_with(name))
        }
        GraphError::TwoParents { child, second, .. } => entry(
            &|f| &f.name == child && f.parent.as_deref() == Some(second),
            ".parent",
        ),
        GraphError::Cycle { frames: names } => entry(
            &|f| names.contains(&f.name) && f.parent.is_some(),
            ".parent",
        ),
        GraphError::Disconnected { frames: names, .. } => entry(&|f| names.contains(&f.name), "")
            .or_else(|| names.iter().find_map(|n| robot_with(n))),
        _ => None,
    }
}

/// The text between `prefix` and the next backtick: the field of ``missing field `x` ``.
fn quoted_after(message: &str, prefix: &str) -> Option<String> {
    let rest = message.strip_prefix(prefix)?;
    Some(rest[..rest.find('`')?].to_string())
}

fn join_key(parent: Option<&str>, key: &str) -> String {
    match parent {
        Some(p) => format!("{p}.{}", quote_key(key)),
        None => quote_key(key),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec_key(text: &str, rel: &str) -> (String, Option<usize>) {
        let cx = Cx {
            file: Path::new("x.toml"),
            index: SpanIndex::new(text, DeTable::parse(text).unwrap()),
        };
        let field = rel.rsplit('.').next().unwrap();
        let e = cx.spec_error(
            "constraints[0]",
            SpecError::at(rel, format!("unknown field `{field}`, expected `d`")),
        );
        (e.key().unwrap().to_string(), e.location().unwrap().line)
    }

    #[test]
    fn plugin_keys_are_located_with_or_without_a_repeated_unknown_field() {
        let text = "[[constraints]]\ntype = \"t\"\n[constraints.simulation]\ndistanse = 1\n";
        let want = ("constraints[0].simulation.distanse".to_string(), Some(4));
        assert_eq!(spec_key(text, "simulation.distanse"), want);
        assert_eq!(spec_key(text, "simulation.distanse.distanse"), want);
        // A key that really repeats its table's name is kept.
        let text = "[[constraints]]\ntype = \"t\"\n[constraints.simulation]\nsimulation = 1\n";
        assert_eq!(
            spec_key(text, "simulation.simulation").0,
            "constraints[0].simulation.simulation"
        );
    }
}
