//! `Scenario::with_noise_factor` (every stated noise times a factor) and the random true errors
//! of `[simulation.truth."<frame>"]` (`random_rotation`, `random_translation`).

mod common;

use std::any::Any;
use std::f64::consts::PI;
use std::path::Path;

use armcal_geometry::{Iso3, Vector3};
use armcal_problem::noise::{file_length, scale_key};
use armcal_problem::{
    BuildContext, Constraint, ConstraintKind, DataError, Dataset, FrameId, GraphError, Loss,
    Registry, Row, SimError, SimOutput, SimPlan, SpecError, System, Units, Values, Weighting,
    parse_spec,
};
use armcal_scenario::{Scenario, ScenarioError};
use serde::Deserialize;

const DEG: f64 = PI / 180.0;

/// The default `sigma` of `noisy_line` (m).
const DEFAULT_SIGMA_M: f64 = 1e-4;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct NoisySpec {
    camera: String,
    point: String,
    /// Length unit; [`DEFAULT_SIGMA_M`] by default.
    sigma: Option<f64>,
    simulation: Option<NoisySimulation>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct NoisySimulation {
    #[allow(dead_code)] // a required key, not used by the test
    distance: [f64; 2],
    /// Length unit; 0 by default.
    noise: Option<f64>,
}

/// `test_line` with a stated noise: a kind that can scale it.
#[derive(Debug)]
struct NoisyLine {
    camera: FrameId,
    point: FrameId,
    sigma: f64,
    noise: Option<f64>,
}

impl Constraint for NoisyLine {
    fn kind(&self) -> &'static str {
        "noisy_line"
    }
    fn residual_dim(&self) -> usize {
        2
    }
    fn check(&self, _: &System, _: &Dataset) -> Result<(), DataError> {
        Ok(())
    }
    fn residual(
        &self,
        s: &System,
        v: &Values,
        row: &Row,
        out: &mut [f64],
    ) -> Result<(), GraphError> {
        let t = s.graph.transform(self.camera, self.point, v, &row.sample)?;
        out[0] = t.translation.vector.x;
        out[1] = t.translation.vector.y;
        Ok(())
    }
    fn weighting(&self) -> Weighting {
        Weighting {
            sigma: self.sigma,
            loss: Loss::Trivial,
        }
    }
    fn simulate(
        &self,
        _: &System,
        _: &Values,
        _: &SimPlan,
        _: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        Err(SimError::Structure("noisy_line does not simulate".into()))
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

struct NoisyKind;

impl ConstraintKind for NoisyKind {
    fn name(&self) -> &'static str {
        "noisy_line"
    }
    fn summary(&self) -> &'static str {
        "test only"
    }
    fn build(
        &self,
        spec: &toml::Table,
        ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Constraint>, SpecError> {
        let spec: NoisySpec = parse_spec(spec)?;
        let frame = |key: &str, name: &str| {
            ctx.system
                .graph
                .frame(name)
                .map_err(|e| SpecError::at(key, e.to_string()))
        };
        Ok(Box::new(NoisyLine {
            camera: frame("camera", &spec.camera)?,
            point: frame("point", &spec.point)?,
            sigma: spec
                .sigma
                .map_or(DEFAULT_SIGMA_M, |s| ctx.units.length_to_si(s)),
            noise: spec
                .simulation
                .and_then(|s| s.noise)
                .map(|n| ctx.units.length_to_si(n)),
        }))
    }
    fn scale_noise(
        &self,
        spec: &toml::Table,
        factor: f64,
        units: &Units,
    ) -> Result<Option<toml::Table>, SpecError> {
        let mut spec = spec.clone();
        scale_key(
            &mut spec,
            "sigma",
            factor,
            Some(file_length(units, DEFAULT_SIGMA_M)),
        )?;
        scale_key(&mut spec, "simulation.noise", factor, None)?;
        Ok(Some(spec))
    }
}

/// `test_line` (cannot scale its noise), `noisy_line` (can), and the test solvers.
fn registry() -> Registry {
    let mut r = common::registry();
    r.add_constraint(Box::new(NoisyKind)).unwrap();
    r
}

/// Two robots, the unknown `active.base`, one `noisy_line` block and a `[simulation]` with a
/// random kinematic error, its tables appended after `extra`.
fn text(kind: &str, seed: u64, extra: &str) -> String {
    format!(
        r#"schema_version = 1
name = "noise"

[units]
length = "mm"
angle = "deg"

[[robots]]
name = "active"
links = [
  {{ model = "dh", alpha = 90, a = 100, d = 130, theta = 0 }},
  {{ model = "hayati", alpha = 0.2, a = 290, theta = 90, beta = 0.05 }},
]

[[robots]]
name = "passive"
links = [{{ model = "dh", alpha = 90, a = 100, d = 130, theta = 0 }}]

[[frames]]
name = "active.base"
parent = "passive.base"
pose = {{ xyz = [1200, 0, 0], rpy = [0, 0, 180] }}
unknown = true

[[frames]]
name = "camera"
parent = "active.flange"
pose = {{ xyz = [0, 0, 26] }}

[[frames]]
name = "target"
parent = "passive.flange"
pose = {{ xyz = [0, 0, 50] }}

[[constraints]]
type = "{kind}"
camera = "camera"
point = "target"
[constraints.simulation]
distance = [300, 500]

[[solvers]]
name = "test_solver"

[simulation]
seed = {seed}
constraints = 3
points_per_constraint = 3
joint_noise = 0.01
{extra}
[simulation.kinematic_error]
angle = 0.05
length = 0.1
"#
    )
}

fn load(text: &str) -> Result<Scenario, ScenarioError> {
    armcal_scenario::from_str(text, Path::new("scenarios/x.toml"), &registry())
}

fn build(text: &str) -> Scenario {
    load(text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

fn noisy(s: &Scenario) -> &NoisyLine {
    s.problem.constraints[0]
        .as_any()
        .downcast_ref::<NoisyLine>()
        .unwrap()
}

/// The 1-based line of the first line containing `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .unwrap_or_else(|| panic!("`{needle}` not in text"))
        + 1
}

const TRUTH: &str = r#"[simulation.truth."active.base"]
rotation = [0.1, 0, 0]
translation = [1, 2, 3]
random_rotation = 0.5
random_translation = 2
"#;

/// The true `active.base` and its fixed value (the table without its random keys).
fn truth_and_fixed(s: &Scenario) -> (Iso3, Iso3) {
    let sim = s.simulation.as_ref().unwrap();
    (sim.truth.unknowns[0], sim.random_truth[0].fixed)
}

/// The random part of the truth: `Log(R_fixed⁻¹·R_true)` (rad) and `t_true − t_fixed` (m).
fn random_part(s: &Scenario) -> (Vector3<f64>, Vector3<f64>) {
    let (truth, fixed) = truth_and_fixed(s);
    (
        (fixed.rotation.inverse() * truth.rotation).scaled_axis(),
        truth.translation.vector - fixed.translation.vector,
    )
}

#[test]
fn random_truth_is_drawn_per_seed_and_again_by_reseed() {
    let a = build(&text("noisy_line", 7, TRUTH));
    let b = build(&text("noisy_line", 7, TRUTH));
    let c = build(&text("noisy_line", 8, TRUTH));
    let (sa, sc) = (
        a.simulation.as_ref().unwrap(),
        c.simulation.as_ref().unwrap(),
    );
    assert_eq!(a.simulation, b.simulation);
    assert_ne!(sa.truth.unknowns, sc.truth.unknowns);
    // The fixed parts are applied first, and are the same for every seed.
    let fixed = build(&text(
        "noisy_line",
        7,
        "[simulation.truth.\"active.base\"]\nrotation = [0.1, 0, 0]\ntranslation = [1, 2, 3]\n",
    ));
    let fixed_truth = fixed.simulation.as_ref().unwrap().truth.unknowns[0];
    assert!(fixed.simulation.as_ref().unwrap().random_truth.is_empty());
    assert_eq!(sa.random_truth[0].fixed, fixed_truth);
    assert_eq!(sc.random_truth[0].fixed, fixed_truth);
    assert_eq!(sa.random_truth[0].frame, "active.base");
    assert!((sa.random_truth[0].rotation - 0.5 * DEG).abs() < 1e-15);
    assert!((sa.random_truth[0].translation - 2e-3).abs() < 1e-15);
    assert_ne!(sa.truth.unknowns[0], fixed_truth);
    // A perturbation of the size asked for.
    let (w, n) = random_part(&a);
    assert!(w.norm() > 0.0 && w.norm() < 5.0 * 0.5 * DEG, "{w}");
    assert!(n.norm() > 0.0 && n.norm() < 5.0 * 2e-3, "{n}");

    // Reseeding is editing the seed in the file: the random truth is drawn again.
    let mut reseeded = build(&text("noisy_line", 7, TRUTH));
    assert!(reseeded.reseed(8));
    assert_eq!(reseeded.simulation, c.simulation);
    assert!(reseeded.reseed(7));
    assert_eq!(reseeded.simulation, a.simulation);
}

#[test]
fn random_truth_has_the_stated_standard_deviation() {
    let mut s = build(&text("noisy_line", 0, TRUTH));
    let seeds = 2000;
    let (mut w2, mut n2) = (Vector3::zeros(), Vector3::zeros());
    let (mut w1, mut n1) = (Vector3::zeros(), Vector3::zeros());
    for seed in 0..seeds {
        s.reseed(seed);
        let (w, n) = random_part(&s);
        w1 += w;
        n1 += n;
        w2 += w.component_mul(&w);
        n2 += n.component_mul(&n);
    }
    let k = seeds as f64;
    for axis in 0..3 {
        let std_w = (w2[axis] / k).sqrt();
        let std_n = (n2[axis] / k).sqrt();
        assert!(
            (std_w / (0.5 * DEG) - 1.0).abs() < 0.1,
            "axis {axis}: {std_w}"
        );
        assert!((std_n / 2e-3 - 1.0).abs() < 0.1, "axis {axis}: {std_n}");
        // Centred on the fixed value (4σ/√k).
        assert!((w1[axis] / k).abs() < 4.0 * 0.5 * DEG / k.sqrt());
        assert!((n1[axis] / k).abs() < 4.0 * 2e-3 / k.sqrt());
    }
}

#[test]
fn random_truth_units_and_parts() {
    // `angle_unit` of the table applies to `random_rotation`; either key alone.
    let rad = "[simulation.truth.\"active.base\"]\nangle_unit = \"rad\"\nrandom_rotation = 0.01\n";
    let s = build(&text("noisy_line", 3, rad));
    let r = &s.simulation.as_ref().unwrap().random_truth[0];
    assert_eq!((r.rotation, r.translation), (0.01, 0.0));
    let (w, n) = random_part(&s);
    assert!(w.norm() > 0.0);
    assert_eq!(n, Vector3::zeros());
    // No fixed part: the nominal value is perturbed.
    assert_eq!(r.fixed, s.problem.system.nominal.unknowns[0]);

    let only_t = "[simulation.truth.\"active.base\"]\nrandom_translation = 1\n";
    let s = build(&text("noisy_line", 3, only_t));
    let (w, n) = random_part(&s);
    assert_eq!(w, Vector3::zeros());
    assert!(n.norm() > 0.0);
    // Per frame its own stream: the draw does not depend on the kinematic error.
    let without_kinematics = text("noisy_line", 3, only_t).replace(
        "[simulation.kinematic_error]\nangle = 0.05\nlength = 0.1\n",
        "",
    );
    let t = build(&without_kinematics);
    assert_eq!(random_part(&t).1, n);
}

#[test]
fn random_truth_keys_are_checked() {
    for (line, message) in [
        (
            "random_rotation = -0.1",
            "expected a standard deviation ≥ 0",
        ),
        ("random_translation = nan", "expected a finite number"),
        ("random_translation = inf", "expected a finite number"),
    ] {
        let text = text(
            "noisy_line",
            1,
            &format!("[simulation.truth.\"active.base\"]\n{line}\n"),
        );
        let e = load(&text).unwrap_err();
        let key = format!(
            "simulation.truth.\"active.base\".{}",
            line.split(' ').next().unwrap()
        );
        assert_eq!(e.key(), Some(key.as_str()), "{e}");
        let at = e.location().unwrap();
        assert_eq!(at.line, Some(line_of(&text, line)), "{e}");
        let shown = e.to_string();
        assert!(
            shown.starts_with(&format!("scenarios/x.toml:{}:", line_of(&text, line))),
            "{shown}"
        );
        assert!(shown.contains(&format!("key `{key}`: ")), "{shown}");
        assert!(shown.contains(message), "{shown}");
    }
    let text = text(
        "noisy_line",
        1,
        "[simulation.truth.\"active.base\"]\nrandom_rotation = \"a\"\n",
    );
    let e = load(&text).unwrap_err();
    assert_eq!(
        e.key(),
        Some("simulation.truth.\"active.base\".random_rotation"),
        "{e}"
    );
}

#[test]
fn noise_factor_scales_every_stated_noise_and_keeps_the_seed() {
    let mut s = build(&text("noisy_line", 7, TRUTH));
    assert!(s.reseed(11));
    let double = s.with_noise_factor(2.0, &registry()).unwrap();
    // The block's weighting (its default written in) and its simulated noise (absent: none).
    assert!((noisy(&double).sigma - 2.0 * DEFAULT_SIGMA_M).abs() < 1e-18);
    assert_eq!(noisy(&double).noise, None);
    // The joint noise.
    let (a, b) = (
        s.simulation.as_ref().unwrap(),
        double.simulation.as_ref().unwrap(),
    );
    assert!((b.plan.joint_noise_rad - 2.0 * 0.01 * DEG).abs() < 1e-18);
    assert_eq!(
        b.blocks[0].measurements.joint_noise_rad,
        b.plan.joint_noise_rad
    );
    // The seed override stays, and with it the random truth and kinematic error of seed 11.
    assert_eq!(b.seed, 11);
    assert_eq!(b.truth, a.truth);
    assert_eq!(b.random_truth, a.random_truth);
    // Twice again: factors compose on the scaled text.
    let quadruple = double.with_noise_factor(2.0, &registry()).unwrap();
    assert!((noisy(&quadruple).sigma - 4.0 * DEFAULT_SIGMA_M).abs() < 1e-18);
    assert_eq!(quadruple.simulation.as_ref().unwrap().seed, 11);
    // A stated simulation noise scales too; the original is untouched.
    let stated = text("noisy_line", 7, "").replace(
        "distance = [300, 500]",
        "distance = [300, 500]\nnoise = 0.02",
    );
    let s = build(&stated.replace("point = \"target\"", "point = \"target\"\nsigma = 0.05"));
    let half = s.with_noise_factor(0.5, &registry()).unwrap();
    assert!((noisy(&half).sigma - 0.025e-3).abs() < 1e-18);
    assert!((noisy(&half).noise.unwrap() - 0.01e-3).abs() < 1e-18);
    assert!((noisy(&s).sigma - 0.05e-3).abs() < 1e-18);
    assert!(half.text.contains("noise"));
    assert_eq!(half.path, s.path);
}

#[test]
fn noise_factor_one_is_the_scenario_as_written() {
    let s = build(&text("noisy_line", 7, TRUTH));
    let same = s.with_noise_factor(1.0, &registry()).unwrap();
    assert_eq!(same.simulation, s.simulation);
    assert_eq!(format!("{:?}", noisy(&same)), format!("{:?}", noisy(&s)));
    assert_eq!(noisy(&same).sigma, DEFAULT_SIGMA_M);
    assert_eq!(same.name, s.name);
    assert_eq!(
        same.problem.constraints[0].name,
        s.problem.constraints[0].name
    );
    assert_eq!(same.solvers.len(), s.solvers.len());
}

#[test]
fn noise_factor_must_be_finite_and_positive() {
    let s = build(&text("noisy_line", 7, ""));
    for factor in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = s.with_noise_factor(factor, &registry()).unwrap_err();
        assert!(
            matches!(e, ScenarioError::NoiseFactor { factor: f } if f.to_bits() == factor.to_bits()),
            "{e}"
        );
        assert!(
            e.to_string().contains("expected a finite number > 0"),
            "{e}"
        );
        assert!(e.location().is_none());
    }
}

#[test]
fn noise_factor_names_a_block_that_cannot_scale() {
    // `test_line` keeps the default `scale_noise`: `None`.
    let text = text("test_line", 7, "");
    let s = build(&text);
    let e = s.with_noise_factor(2.0, &registry()).unwrap_err();
    assert!(
        matches!(&e, ScenarioError::NoiseNotScalable { block, kind, .. } if block == "test_line" && *kind == "test_line"),
        "{e}"
    );
    assert_eq!(e.key(), Some("constraints[0].type"));
    let line = line_of(&text, "type = \"test_line\"");
    assert_eq!(e.location().unwrap().line, Some(line));
    let shown = e.to_string();
    assert!(
        shown.starts_with(&format!("scenarios/x.toml:{line}:")),
        "{shown}"
    );
    assert!(
        shown.contains("block `test_line` of type `test_line` cannot scale its measurement noise"),
        "{shown}"
    );
}

#[test]
fn noise_factor_errors_are_located_in_the_original_file() {
    // 50° of joint noise is allowed; 100° is not, and is reported at the file's key.
    let text = text("noisy_line", 7, "").replace("joint_noise = 0.01", "joint_noise = 50");
    let s = build(&text);
    let e = s.with_noise_factor(2.0, &registry()).unwrap_err();
    assert_eq!(e.key(), Some("simulation.joint_noise"), "{e}");
    assert_eq!(
        e.location().unwrap().line,
        Some(line_of(&text, "joint_noise = 50")),
        "{e}"
    );
    assert!(e.to_string().starts_with("scenarios/x.toml:"), "{e}");
}
