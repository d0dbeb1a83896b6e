//! The joint Levenberg–Marquardt solver (`lm`) on the reference system.

use armcal::geometry::{Iso3, Vector3};
use armcal::problem::{SolveReport, Status};
use armcal::scenario::Scenario;

use crate::common::{make_noise_free, parallel_lines, reference_table, scenario_from, simulate};

/// The reference scenario with `zhu2019` and `lm` (from nominal), optionally noise-free.
fn both(noise_free: bool) -> Scenario {
    let mut t = reference_table();
    if noise_free {
        make_noise_free(&mut t);
    }
    let solvers: toml::Table =
        toml::from_str("[[solvers]]\nname = \"zhu2019\"\n[[solvers]]\nname = \"lm\"\n").unwrap();
    t.insert("solvers".into(), solvers["solvers"].clone());
    scenario_from(&t)
}

fn solve_both(s: &Scenario, seed: u64) -> (SolveReport, SolveReport, armcal::problem::Dataset) {
    let sim = s.simulation.as_ref().unwrap();
    let data = simulate(s, &sim.plan, "measurements", seed).dataset;
    let validation = simulate(s, sim.validation.as_ref().unwrap(), "validation", seed).dataset;
    let nominal = &s.problem.system.nominal;
    let zhu = s.solvers[0]
        .solver
        .solve(&s.problem, &data, nominal)
        .unwrap();
    let lm = s.solvers[1]
        .solver
        .solve(&s.problem, &data, nominal)
        .unwrap();
    (zhu, lm, validation)
}

/// The observable parts of the camera transform: the axis direction in the parent frame and
/// the position across the axis.
fn camera_observables(t: &Iso3) -> (Vector3<f64>, Vector3<f64>) {
    let z = t.rotation * Vector3::z();
    let p = t.translation.vector;
    (z, p - z * z.dot(&p))
}

#[test]
fn noise_free_lm_recovers_what_zhu2019_recovers() {
    let s = both(true);
    for seed in [3, 4] {
        let (zhu, lm, _) = solve_both(&s, seed);
        assert_eq!(lm.status, Status::Converged, "{:?}", lm.termination);
        let (bz, bl) = (zhu.values.unknowns[0], lm.values.unknowns[0]);
        let rel = (bz.to_homogeneous() - bl.to_homogeneous()).norm() / bz.to_homogeneous().norm();
        assert!(
            rel < 1e-9,
            "seed {seed}: base-base differs by {rel:e} (relative)"
        );
        let (zz, zp) = camera_observables(&zhu.values.unknowns[1]);
        let (lz, lp) = camera_observables(&lm.values.unknowns[1]);
        assert!((zz - lz).norm() < 1e-9, "seed {seed}: camera axis");
        assert!(
            (zp - lp).norm() / zp.norm() < 1e-9,
            "seed {seed}: camera position across the axis"
        );
        let names: Vec<&str> = lm
            .unobservable
            .iter()
            .map(|u| u.parameter.as_str())
            .collect();
        assert_eq!(names, ["camera.rot_z", "camera.pos_z"]);
        // One standard deviation per estimated coordinate.
        assert_eq!(lm.standard_deviations.len(), 10);
        assert!(
            lm.standard_deviations
                .iter()
                .all(|(_, s)| s.is_finite() && *s > 0.0)
        );
    }
}

#[test]
fn with_the_papers_noise_lm_is_at_least_as_good_as_zhu2019() {
    let s = both(false);
    for seed in [2019, 7, 42] {
        let (zhu, lm, validation) = solve_both(&s, seed);
        assert_eq!(lm.status, Status::Converged);
        let m_zhu =
            armcal::metrics::MismatchComparison::compute(&s.problem, &zhu.values, &validation)
                .unwrap();
        let m_lm =
            armcal::metrics::MismatchComparison::compute(&s.problem, &lm.values, &validation)
                .unwrap();
        assert!(
            m_lm.after.mean <= m_zhu.after.mean * 1.0001,
            "seed {seed}: lm {:.4} mm vs zhu2019 {:.4} mm",
            m_lm.after.mean * 1e3,
            m_zhu.after.mean * 1e3
        );
    }
}

fn kinematics_scenario() -> Scenario {
    armcal::scenario::load(
        &crate::common::root().join("scenarios/zhu2019_dual_reinovo_kinematics.toml"),
        &armcal::default_registry().unwrap(),
    )
    .unwrap()
}

#[test]
fn with_unmodelled_kinematic_error_lm_over_everything_wins_tenfold() {
    let s = kinematics_scenario();
    let sim = s.simulation.as_ref().unwrap();
    assert_ne!(
        sim.truth.chains, s.problem.system.nominal.chains,
        "the true robots differ from their tables"
    );
    let data = simulate(&s, &sim.plan, "measurements", sim.seed).dataset;
    let validation = simulate(&s, sim.validation.as_ref().unwrap(), "validation", sim.seed).dataset;
    assert_eq!((data.rows.len(), validation.rows.len()), (200, 50));
    let nominal = &s.problem.system.nominal;
    let mean_after = |i: usize| {
        let report = s.solvers[i]
            .solver
            .solve(&s.problem, &data, nominal)
            .unwrap();
        // Taking the tables as true leaves a misfit far above the alignment noise: those
        // solves are honest about it; freeing the kinematics brings it down to the noise.
        let expected = if i == 2 {
            Status::Converged
        } else {
            Status::Inconsistent
        };
        assert_eq!(
            report.status, expected,
            "{}: {:?}",
            report.solver, report.consistency
        );
        let m =
            armcal::metrics::MismatchComparison::compute(&s.problem, &report.values, &validation)
                .unwrap();
        (m.after.mean, report)
    };
    let (zhu, _) = mean_after(0);
    let (transforms_only, _) = mean_after(1);
    let (everything, report) = mean_after(2);
    assert!(
        everything * 10.0 <= zhu,
        "lm {:.4} mm vs zhu2019 {:.4} mm",
        everything * 1e3,
        zhu * 1e3
    );
    // LM over the transforms alone cannot fix kinematic error either.
    assert!(
        transforms_only > 0.5 * zhu,
        "transforms only {:.4} mm vs zhu2019 {:.4} mm",
        transforms_only * 1e3,
        zhu * 1e3
    );

    // Only what no optical-axis data can see is held; the combinations these data leave free
    // are fixed by the parameters' priors, so they move with them and are named as such
    // (issue 11: they were held at nominal, the priors unable to act).
    let names: Vec<&str> = report
        .unobservable
        .iter()
        .map(|u| u.parameter.as_str())
        .collect();
    assert_eq!(
        names,
        [
            "camera.rot_z",
            "camera.pos_z",
            "target.rot_x",
            "target.rot_y",
            "target.rot_z"
        ],
        "held: {names:?}"
    );
    let info = armcal::lm::identification(&s.problem, &data, &report.values, true).unwrap();
    assert!(info.null_space.is_empty(), "{:?}", info.null_space);
    let text: Vec<String> = info
        .data_null_space
        .iter()
        .map(|d| {
            d.weights
                .iter()
                .map(|(n, _)| n.as_str())
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    let trades = |a: &str, b: &str| text.iter().any(|t| t.contains(a) && t.contains(b));
    assert!(
        trades("active.link1.theta", "active.base.rot_z"),
        "link-1 offset against the base-base rotation: {text:#?}"
    );
    assert!(
        trades("passive.link1.d", "active.base.pos_z"),
        "link-1 d against the base-base height: {text:#?}"
    );
    assert!(
        trades("active.link7", "camera."),
        "the last links against the hand-eye line: {text:#?}"
    );
    let verdict = armcal::pipeline::verdict(&s.problem, &data, &report);
    assert!(
        verdict
            .weak
            .iter()
            .any(|w| w.reason == "fixed by its prior alone"),
        "{}",
        verdict.summary
    );
    // One standard deviation per estimated coordinate, kinematics included.
    assert!(
        report
            .standard_deviations
            .iter()
            .any(|(n, s)| n == "passive.link2.beta" && s.is_finite())
    );
}

#[test]
fn lm_seeded_by_zhu2019_recovers_from_30_degrees_and_200_mm() {
    let mut t = reference_table();
    let solvers: toml::Table =
        toml::from_str("[[solvers]]\nname = \"lm\"\ninit = \"zhu2019\"\n").unwrap();
    t.insert("solvers".into(), solvers["solvers"].clone());
    let s = scenario_from(&t);
    let sim = s.simulation.as_ref().unwrap();
    let data = simulate(&s, &sim.plan, "measurements", 9).dataset;
    let mut far = s.problem.system.nominal.clone();
    let turn = armcal::geometry::UnitQuaternion::from_scaled_axis(
        Vector3::new(1.0, -2.0, 0.5).normalize() * 30f64.to_radians(),
    );
    let base = far.unknowns[0];
    far.unknowns[0] = Iso3::from_parts(
        (base.translation.vector + Vector3::new(0.2, -0.1, 0.1).normalize() * 0.2).into(),
        turn * base.rotation,
    );
    let report = s.solvers[0].solver.solve(&s.problem, &data, &far).unwrap();
    let errors =
        armcal::metrics::truth_errors(&s.problem, &report.values, &sim.truth, &report.unobservable);
    let base = crate::common::error_of(&errors, "active.base");
    let recovered = base.rot_rad.unwrap().to_degrees() < 0.05 && base.pos_m.unwrap() < 0.5e-3;
    // Either it finds the truth, or it says it did not: never a silent wrong answer.
    assert!(
        recovered || report.status != Status::Converged,
        "{:?}: {base:?}",
        report.status
    );
    assert!(recovered, "from 30°/200 mm: {:?}, {base:?}", report.status);
}

#[test]
fn parallel_axes_name_what_lm_cannot_determine() {
    let s = both(false);
    let data = parallel_lines(&s, 3);
    let report = s.solvers[1]
        .solver
        .solve(&s.problem, &data, &s.problem.system.nominal)
        .unwrap();
    let text: Vec<String> = report
        .unobservable
        .iter()
        .map(|u| format!("{} {}", u.parameter, u.description))
        .collect();
    assert!(
        report.status == Status::NumericallySingular
            || text.iter().any(|t| t.contains("active.base.rot")),
        "{:?}: {text:#?}",
        report.status
    );
    assert!(
        report.unobservable.len() > 2,
        "more than the structural directions: {text:#?}"
    );
}
