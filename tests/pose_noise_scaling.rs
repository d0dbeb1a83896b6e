//! Noise scaling of the pose blocks — `axxb`, `axyb` and `axbycz`, which share the pose
//! residual's weighting and the PnP noise (`ConstraintKind::scale_noise`, through
//! `Scenario::with_noise_factor`) — on their reference scenarios.

use std::path::PathBuf;

use armcal::problem::Registry;
use armcal::problem::measured_pose::{DEFAULT_SIGMA_POSITION_M, DEFAULT_SIGMA_ROTATION_RAD};
use armcal::scenario::Scenario;

const KINDS: [&str; 3] = ["axxb", "axyb", "axbycz"];

fn registry() -> Registry {
    armcal::default_registry().unwrap()
}

fn path(kind: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{kind}_dual_reinovo.toml"))
}

/// The reference scenario, without the lines starting with any of `drop`.
fn load(kind: &str, drop: &[&str]) -> Scenario {
    let text: String = std::fs::read_to_string(path(kind))
        .unwrap()
        .lines()
        .filter(|l| !drop.iter().any(|d| l.starts_with(d)))
        .map(|l| format!("{l}\n"))
        .collect();
    armcal::scenario::from_str(&text, &path(kind), &registry()).unwrap_or_else(|e| panic!("{e}"))
}

/// The reference scenario, and the same with the weighting keys at their defaults.
fn variants(kind: &str) -> [Scenario; 2] {
    [
        load(kind, &[]),
        load(kind, &["sigma_rotation", "sigma_position"]),
    ]
}

fn scaled(s: &Scenario, factor: f64) -> Scenario {
    s.with_noise_factor(factor, &registry())
        .unwrap_or_else(|e| panic!("{e}"))
}

fn debug(s: &Scenario) -> String {
    format!("{:?}", s.problem.constraints[0].constraint)
}

/// Each row's joints and its 6-dof residual at the truth (the PnP noise, rotation rows scaled
/// by σ_position/σ_rotation), simulated from one stream.
fn residuals_at_truth(s: &Scenario) -> Vec<(Vec<Vec<f64>>, Vec<f64>)> {
    let sim = s.simulation.as_ref().unwrap();
    let system = &s.problem.system;
    let block = &s.problem.constraints[0];
    let mut rng = armcal::sim::stream(sim.seed, "measurements");
    let out = block
        .simulate(system, &sim.truth, &sim.blocks[0].measurements, &mut rng)
        .unwrap();
    out.dataset
        .rows
        .iter()
        .map(|row| {
            let mut r = vec![0.0; block.residual_dim()];
            block.residual(system, &sim.truth, row, &mut r).unwrap();
            (row.sample.joints.clone(), r)
        })
        .collect()
}

#[test]
fn factor_one_builds_the_same_constraint() {
    for kind in KINDS {
        for s in variants(kind) {
            let same = scaled(&s, 1.0);
            assert_eq!(debug(&same), debug(&s), "{kind}");
            assert_eq!(same.simulation, s.simulation);
        }
        let d = &variants(kind)[1];
        assert_eq!(
            d.problem.constraints[0].weighting().sigma,
            DEFAULT_SIGMA_POSITION_M
        );
        // The default rotation σ, as the block's Debug prints it.
        assert!(
            debug(d).contains(&format!("sigma_rotation: {DEFAULT_SIGMA_ROTATION_RAD:?}")),
            "{}",
            debug(d)
        );
    }
}

#[test]
fn factor_two_doubles_the_weighting_and_the_pnp_noise() {
    for kind in KINDS {
        for s in variants(kind) {
            let double = scaled(&s, 2.0);
            let (one, two) = (
                s.problem.constraints[0].weighting().sigma,
                double.problem.constraints[0].weighting().sigma,
            );
            assert!(
                (two - 2.0 * one).abs() <= 1e-15 * one,
                "{kind}: {one} → {two}"
            );
            assert_eq!(double.simulation, s.simulation);
            // The views are drawn before the noise: every row has the same joints, its
            // measurement twice as far off (both σ double, so the rotation rows' scale stays;
            // the residual is the noise to first order: second-order terms are ~ the rotation
            // noise, 1e-3, relative).
            let (one, two) = (residuals_at_truth(&s), residuals_at_truth(&double));
            assert_eq!(one.len(), two.len());
            for (i, ((q1, r1), (q2, r2))) in one.iter().zip(&two).enumerate() {
                assert_eq!(q1, q2, "{kind} row {i}");
                let size = r1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                assert!(size > 0.0);
                for k in 0..6 {
                    assert!(
                        (r2[k] - 2.0 * r1[k]).abs() < 1e-2 * size,
                        "{kind} row {i}: {r1:?} → {r2:?}"
                    );
                }
            }
        }
    }
}
