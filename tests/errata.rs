//! Each printed equation that ERRATA.md corrects fails where the corrected form works.

use armcal::problem::Solver;
use armcal::problem::{SolveReport, Status};
use armcal::zhu2019::{Settings, Zhu2019};

use crate::common::{reference_table, scenario_from, simulate, truth};

fn solve_with(settings: Settings, seed: u64) -> (SolveReport, f64) {
    let scenario = scenario_from(&reference_table());
    let plan = scenario.simulation.as_ref().unwrap().plan.clone();
    let data = simulate(&scenario, &plan, "measurements", seed).dataset;
    let report = Zhu2019::new(settings)
        .unwrap()
        .solve(&scenario.problem, &data, &scenario.problem.system.nominal)
        .unwrap();
    let errors = armcal::metrics::truth_errors(
        &scenario.problem,
        &report.values,
        truth(&scenario),
        &report.unobservable,
    );
    let base_rot_deg = errors
        .iter()
        .find(|e| e.frame == "active.base")
        .unwrap()
        .rot_rad
        .unwrap()
        .to_degrees();
    (report, base_rot_deg)
}

#[test]
fn eq25_must_average_not_sum() {
    for seed in [1, 2, 3] {
        let (corrected, err) = solve_with(Settings::default(), seed);
        // The corrected iteration settles by its step test (its χ² verdict is another matter:
        // the method is not efficient at the stated alignment noise).
        assert_eq!(corrected.termination.reason, "rotation_step");
        assert!(err < 0.05);
        let (printed, _) = solve_with(
            Settings {
                printed_eq25: true,
                ..Settings::default()
            },
            seed,
        );
        assert_ne!(
            printed.status,
            Status::Converged,
            "seed {seed}: the printed sum of eq. 25 converged"
        );
        let last = printed.history.last().unwrap().step;
        assert!(
            last > 1e-3,
            "seed {seed}: the printed eq. 25 still settles (last step {last:e})"
        );
    }
}

#[test]
fn eq29_needs_the_minus_sign() {
    for seed in [1, 2, 3] {
        let (printed, err) = solve_with(
            Settings {
                printed_eq29: true,
                ..Settings::default()
            },
            seed,
        );
        assert_eq!(
            printed.status,
            Status::Diverged,
            "seed {seed}: a wrong answer must not pass as converged"
        );
        assert!(
            err > 10.0,
            "seed {seed}: with the printed sign the base-base rotation error is only {err:.3}°"
        );
    }
}
