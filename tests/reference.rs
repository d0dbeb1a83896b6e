//! The paper's experiment (sections 4–6) on the reference scenario.

use armcal::problem::Status;

use crate::common::{error_of, make_noise_free, reference_table, run, scenario_from, table_at};

fn noise_free() -> armcal::scenario::Scenario {
    let mut t = reference_table();
    make_noise_free(&mut t);
    scenario_from(&t)
}

#[test]
fn noise_free_data_recover_every_observable_quantity() {
    let scenario = noise_free();
    for seed in [1, 2, 3] {
        let out = run(&scenario, seed);
        assert_eq!(out.report.status, Status::Converged);
        let base = error_of(&out.errors, "active.base");
        assert!(
            base.rot_rad.unwrap() < 1e-6,
            "seed {seed}: base-base rotation error {:?}",
            base.rot_rad
        );
        assert!(
            base.pos_m.unwrap() * 1e3 < 1e-4,
            "seed {seed}: base-base translation error {:?} m",
            base.pos_m
        );
        let camera = error_of(&out.errors, "camera");
        assert!(
            camera.axis_rad.unwrap() < 1e-6,
            "seed {seed}: camera axis error {:?}",
            camera.axis_rad
        );
        assert!(
            camera.perp_m.unwrap() * 1e3 < 1e-4,
            "seed {seed}: camera position error {:?} m",
            camera.perp_m
        );
        // Only the observable parts are compared for the camera.
        assert!(camera.rot_rad.is_none() && camera.pos_m.is_none());
        assert!(out.mismatch.after.max < 1e-9);
    }
}

#[test]
fn paper_noise_reduces_the_mismatch_by_99_percent_and_converges_fast() {
    let scenario = scenario_from(&reference_table());
    for seed in [2019, 7, 42] {
        let out = run(&scenario, seed);
        // The rotation iteration settles by its step test. With the alignment noise stated
        // (σ = 0.0165 mm) the χ² test may call the paper's method `inconsistent`: it leaves
        // about 3× the misfit `lm` leaves on the same data (efficiency ~0.1 on the base-base
        // translation, docs/studies.md), which is what that verdict is for.
        assert_eq!(
            out.report.termination.reason, "rotation_step",
            "seed {seed}"
        );
        assert!(
            matches!(out.report.status, Status::Converged | Status::Inconsistent),
            "seed {seed}: {:?}",
            out.report.status
        );
        let reduction = out.mismatch.mean_reduction_percent();
        assert!(
            reduction >= 99.0,
            "seed {seed}: mean mismatch reduced by only {reduction:.2}%"
        );
        let first_small = out
            .report
            .history
            .iter()
            .position(|h| h.step < 0.01)
            .unwrap()
            + 1;
        assert!(
            first_small <= 10,
            "seed {seed}: rotation step below 0.01 only at iteration {first_small}"
        );
        // Errors within what 0.087 mm of alignment noise on 28 points allows.
        let base = error_of(&out.errors, "active.base");
        assert!(
            base.rot_rad.unwrap().to_degrees() < 0.05,
            "seed {seed}: {base:?}"
        );
        assert!(base.pos_m.unwrap() < 0.5e-3, "seed {seed}: {base:?}");
        let camera = error_of(&out.errors, "camera");
        assert!(
            camera.axis_rad.unwrap().to_degrees() < 0.05,
            "seed {seed}: {camera:?}"
        );
        assert!(camera.perp_m.unwrap() < 0.5e-3, "seed {seed}: {camera:?}");
    }
}

#[test]
fn same_seed_same_numbers() {
    let scenario = scenario_from(&reference_table());
    let (a, b) = (run(&scenario, 5), run(&scenario, 5));
    assert_eq!(a.data, b.data);
    assert_eq!(a.report.values, b.report.values);
    assert_eq!(a.mismatch, b.mismatch);
    let c = run(&scenario, 6);
    assert_ne!(a.data, c.data);
}

#[test]
fn the_omega_convention_decides_the_mismatch_before_calibration() {
    // The paper's convention (R_P^A(true) = R_P^A(nominal)·Exp(ω)) puts the mismatch before
    // calibration in the range of its 60.8 mm; applying ω to R_A^P instead roughly quadruples it.
    let papers = scenario_from(&reference_table());
    let mut t = reference_table();
    let truth = table_at(&mut t, &["simulation", "truth", "active.base"]);
    let omega = truth.remove("child_from_parent_rotation").unwrap();
    truth.insert("rotation".into(), omega);
    let other = scenario_from(&t);
    let mean = |s: &armcal::scenario::Scenario| {
        let means: Vec<f64> = (0..4)
            .map(|seed| run(s, seed).mismatch.before.mean)
            .collect();
        means.iter().sum::<f64>() / means.len() as f64
    };
    let (ours, theirs) = (mean(&papers) * 1e3, mean(&other) * 1e3);
    assert!(
        (20.0..120.0).contains(&ours),
        "paper's convention: mean mismatch before {ours:.1} mm"
    );
    assert!(
        theirs > 150.0 && theirs > 3.0 * ours,
        "other convention: {theirs:.1} mm vs {ours:.1} mm"
    );
}
