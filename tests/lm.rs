//! The joint Levenberg–Marquardt solver (`lm`) on the reference system.

use armcal::geometry::{Iso3, Vector3};
use armcal::problem::{SolveReport, Status};
use armcal::scenario::Scenario;

use crate::common::{reference_table, scenario_from, simulate, table_at};

/// The reference scenario with `zhu2019` and `lm` (from nominal), optionally noise-free.
fn both(noise_free: bool) -> Scenario {
    let mut t = reference_table();
    if noise_free {
        let sim = table_at(&mut t, &["constraints", "simulation"]);
        sim.insert(
            "alignment".into(),
            toml::Value::Table(toml::from_str(r#"model = "none""#).unwrap()),
        );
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
