//! Noise scaling of the `optical_axis` block (`ConstraintKind::scale_noise`, through
//! `Scenario::with_noise_factor`) on the reference scenario `scenarios/zhu2019_dual_reinovo.toml`.

use std::path::PathBuf;

use armcal_optical_axis::{AlignmentNoise, OpticalAxis, OpticalAxisPlugin};
use armcal_problem::{
    BuildContext, Dataset, Problem, Registry, SolveError, SolveReport, Solver, SolverKind,
    SpecError, Unsupported, Values,
};
use armcal_scenario::Scenario;

/// A solver that is never run: the reference scenario names `zhu2019`, a plugin this crate
/// must not depend on, so the tests replace its `[[solvers]]` block.
#[derive(Debug)]
struct Noop;

impl Solver for Noop {
    fn name(&self) -> &str {
        "noop"
    }
    fn supports(&self, _: &Problem) -> Result<(), Unsupported> {
        Ok(())
    }
    fn solve(&self, _: &Problem, _: &Dataset, _: &Values) -> Result<SolveReport, SolveError> {
        Err(Unsupported {
            solver: "noop".into(),
            reason: "test only".into(),
        }
        .into())
    }
}

struct NoopKind;

impl SolverKind for NoopKind {
    fn name(&self) -> &'static str {
        "noop"
    }
    fn summary(&self) -> &'static str {
        "test only"
    }
    fn build(&self, _: &toml::Table, _: &BuildContext<'_>) -> Result<Box<dyn Solver>, SpecError> {
        Ok(Box::new(Noop))
    }
}

fn registry() -> Registry {
    let mut r = Registry::new();
    r.add_plugin(&OpticalAxisPlugin).unwrap();
    r.add_solver(Box::new(NoopKind)).unwrap();
    r
}

fn path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/zhu2019_dual_reinovo.toml")
}

/// The reference scenario with its solvers replaced by `noop`, without a stated `sigma` (so
/// that its default is used), edited by `edit`.
fn reference(edit: impl Fn(String) -> String) -> Scenario {
    let text = std::fs::read_to_string(path()).unwrap();
    let (head, _) = text.split_once("[[solvers]]").unwrap();
    let head: String = head
        .lines()
        .filter(|l| !l.starts_with("sigma ="))
        .map(|l| format!("{l}\n"))
        .collect();
    let text = edit(format!("{head}[[solvers]]\nname = \"noop\"\n"));
    armcal_scenario::from_str(&text, &path(), &registry()).unwrap_or_else(|e| panic!("{e}"))
}

fn axis(s: &Scenario) -> &OpticalAxis {
    s.problem.constraints[0]
        .as_any()
        .downcast_ref::<OpticalAxis>()
        .unwrap()
}

fn scaled(s: &Scenario, factor: f64) -> Scenario {
    s.with_noise_factor(factor, &registry())
        .unwrap_or_else(|e| panic!("{e}"))
}

/// Each row's joints and its residual at the truth (the point's offset across the true axis:
/// the alignment error), simulated from one stream.
fn residuals_at_truth(s: &Scenario) -> Vec<(Vec<Vec<f64>>, [f64; 2])> {
    let sim = s.simulation.as_ref().unwrap();
    let system = &s.problem.system;
    let block = &s.problem.constraints[0];
    let mut rng = armcal_sim::stream(sim.seed, "measurements");
    let out = block
        .simulate(system, &sim.truth, &sim.blocks[0].measurements, &mut rng)
        .unwrap();
    out.dataset
        .rows
        .iter()
        .map(|row| {
            let mut r = [0.0; 2];
            block.residual(system, &sim.truth, row, &mut r).unwrap();
            (row.sample.joints.clone(), r)
        })
        .collect()
}

#[test]
fn factor_one_builds_the_same_constraint() {
    // The reference block states no `sigma`: its default (0.1 mm) is written in.
    let s = reference(|t| t);
    let same = scaled(&s, 1.0);
    assert_eq!(
        axis(&s).weighting.sigma,
        armcal_optical_axis::DEFAULT_SIGMA_M
    );
    assert_eq!(format!("{:?}", axis(&same)), format!("{:?}", axis(&s)));
    assert_eq!(same.simulation, s.simulation);
    // A stated sigma and the Gaussian model.
    let gaussian = |t: String| {
        t.replace("point = \"target\"", "point = \"target\"\nsigma = 0.03")
            .replace(
                "{ model = \"pixel\", du_max = 0.1, dv_max = 0.1, kx = 813, ky = 813 }",
                "{ model = \"gaussian\", sigma = 0.03, max = 0.09 }",
            )
    };
    let s = reference(gaussian);
    let same = scaled(&s, 1.0);
    assert_eq!(format!("{:?}", axis(&same)), format!("{:?}", axis(&s)));
    let double = scaled(&s, 2.0);
    let close = |a: f64, b: f64| (a - b).abs() < 1e-18;
    assert!(close(axis(&s).weighting.sigma, 3e-5));
    assert!(close(axis(&double).weighting.sigma, 6e-5));
    let AlignmentNoise::Gaussian { sigma_m, max_m } =
        axis(&double).simulation.as_ref().unwrap().alignment
    else {
        panic!("not gaussian");
    };
    assert!(close(sigma_m, 6e-5) && close(max_m.unwrap(), 1.8e-4));
}

#[test]
fn factor_two_doubles_the_weighting_and_the_alignment_error() {
    let s = reference(|t| t);
    let double = scaled(&s, 2.0);
    let sigma = axis(&double).weighting.sigma;
    assert!(
        (sigma - 2.0 * armcal_optical_axis::DEFAULT_SIGMA_M).abs() < 1e-18,
        "{sigma}"
    );
    let settings = axis(&double).simulation.as_ref().unwrap();
    assert_eq!(
        settings.alignment,
        AlignmentNoise::Pixel {
            du_max: 0.2,
            dv_max: 0.2,
            kx: 813.0,
            ky: 813.0
        }
    );
    // Everything else is the scenario as written.
    let original = axis(&s).simulation.as_ref().unwrap();
    assert_eq!(settings.distance, original.distance);
    assert_eq!(settings.plate_angle, original.plate_angle);
    assert_eq!(double.simulation, s.simulation);

    // The same seed: the points are placed on the true axis with twice the alignment error.
    // The draws agree up to the first IK that takes another path; a line whose camera pose
    // agrees has drawn its errors from the same numbers.
    let (one, two) = (residuals_at_truth(&s), residuals_at_truth(&double));
    let mut compared = 0;
    for ((q1, r1), (q2, r2)) in one.iter().zip(&two) {
        if q1[0] != q2[0] {
            break;
        }
        for k in 0..2 {
            assert!(
                (r2[k] - 2.0 * r1[k]).abs() < 1e-9,
                "row {compared}: {r1:?} → {r2:?}"
            );
        }
        compared += 1;
    }
    // At least the first line (its errors are drawn before any IK).
    let m = s.simulation.as_ref().unwrap().plan.points_per_constraint;
    assert!(compared >= m, "only {compared} rows agree");
    let rms = |rows: &[(Vec<Vec<f64>>, [f64; 2])]| {
        (rows
            .iter()
            .map(|(_, r)| r[0] * r[0] + r[1] * r[1])
            .sum::<f64>()
            / rows.len() as f64)
            .sqrt()
    };
    let ratio = rms(&two) / rms(&one);
    assert!((1.6..2.4).contains(&ratio), "{ratio}");
}
