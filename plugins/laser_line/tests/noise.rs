//! Noise scaling of the `laser_line` block (`ConstraintKind::scale_noise`, through
//! `Scenario::with_noise_factor`) on the reference scenario.

mod common;

use armcal_laser_line::{DEFAULT_SIGMA_M, LaserLine};
use armcal_scenario::Scenario;
use common::{constraint_block, reference, reference_table, registry, scenario, simulation_block};

fn laser(s: &Scenario) -> &LaserLine {
    s.problem.constraints[0]
        .as_any()
        .downcast_ref::<LaserLine>()
        .unwrap()
}

fn scaled(s: &Scenario, factor: f64) -> Scenario {
    s.with_noise_factor(factor, &registry())
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The reference table without `sigma` and `spot_noise`: both at their defaults.
fn defaults() -> Scenario {
    let mut t = reference_table();
    constraint_block(&mut t).remove("sigma").unwrap();
    simulation_block(&mut t).remove("spot_noise").unwrap();
    scenario(&t)
}

/// Each row's joints and its residual at the truth (predicted hit − reading: the spot noise),
/// simulated from one stream.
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
    for s in [reference(), defaults()] {
        let same = scaled(&s, 1.0);
        assert_eq!(format!("{:?}", laser(&same)), format!("{:?}", laser(&s)));
        assert_eq!(same.simulation, s.simulation);
    }
    let d = defaults();
    assert_eq!(laser(&d).weighting.sigma, DEFAULT_SIGMA_M);
    assert_eq!(
        laser(&d).simulation.as_ref().unwrap().spot_noise,
        DEFAULT_SIGMA_M
    );
}

#[test]
fn factor_two_doubles_the_weighting_and_the_spot_noise() {
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * b.abs();
    for s in [reference(), defaults()] {
        let double = scaled(&s, 2.0);
        let (one, two) = (laser(&s), laser(&double));
        assert!(close(two.weighting.sigma, 2.0 * one.weighting.sigma));
        let (a, b) = (
            one.simulation.as_ref().unwrap(),
            two.simulation.as_ref().unwrap(),
        );
        assert!(close(b.spot_noise, 2.0 * a.spot_noise), "{b:?}");
        // Nothing else changes.
        assert_eq!(two.half_size, one.half_size);
        assert_eq!(two.max_incidence, one.max_incidence);
        assert_eq!(
            (b.distance, b.tilt, b.offset),
            (a.distance, a.tilt, a.offset)
        );
        assert_eq!(double.simulation, s.simulation);
    }
    // A stated sigma with the spot noise at its default (= sigma): both double.
    let mut t = reference_table();
    simulation_block(&mut t).remove("spot_noise").unwrap();
    let s = scenario(&t);
    let double = laser(&scaled(&s, 2.0)).clone();
    assert!(close(double.weighting.sigma, 2.0 * 0.0667e-3));
    assert!(close(
        double.simulation.unwrap().spot_noise,
        2.0 * 0.0667e-3
    ));

    // The same seed: every reading drawn from the same numbers, twice as far off.
    let s = reference();
    let (one, two) = (residuals_at_truth(&s), residuals_at_truth(&scaled(&s, 2.0)));
    let mut compared = 0;
    for ((q1, r1), (q2, r2)) in one.iter().zip(&two) {
        if q1 != q2 {
            break;
        }
        for k in 0..2 {
            assert!(
                (r2[k] - 2.0 * r1[k]).abs() < 1e-12,
                "row {compared}: {r1:?} → {r2:?}"
            );
        }
        compared += 1;
    }
    assert!(
        compared >= one.len() / 2,
        "only {compared} of {} rows agree",
        one.len()
    );
}
