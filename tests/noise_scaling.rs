//! `Scenario::with_noise_factor` on every shipped scenario: factor 1 is the scenario as
//! written, factor 2 doubles every block's weighting σ and nothing else of the simulation but
//! the joint noise.

use armcal::scenario::Scenario;

use crate::common::root;

fn shipped() -> Vec<(String, Scenario)> {
    let registry = armcal::default_registry().unwrap();
    let mut paths: Vec<_> = std::fs::read_dir(root().join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    paths.sort();
    assert!(paths.len() >= 10, "{paths:?}");
    paths
        .into_iter()
        .map(|p| {
            let s = armcal::scenario::load(&p, &registry).unwrap_or_else(|e| panic!("{e}"));
            (p.display().to_string(), s)
        })
        .collect()
}

fn blocks(s: &Scenario) -> Vec<String> {
    s.problem
        .constraints
        .iter()
        .map(|b| format!("{}: {:?}", b.name, b.constraint))
        .collect()
}

#[test]
fn every_shipped_scenario_scales_its_noise() {
    let registry = armcal::default_registry().unwrap();
    for (path, s) in shipped() {
        let same = s
            .with_noise_factor(1.0, &registry)
            .unwrap_or_else(|e| panic!("{path}: {e}"));
        assert_eq!(blocks(&same), blocks(&s), "{path}");
        assert_eq!(same.simulation, s.simulation, "{path}");
        let names = |s: &Scenario| s.solvers.iter().map(|e| e.name.clone()).collect::<Vec<_>>();
        assert_eq!(names(&same), names(&s), "{path}");

        let double = s
            .with_noise_factor(2.0, &registry)
            .unwrap_or_else(|e| panic!("{path}: {e}"));
        for (a, b) in s
            .problem
            .constraints
            .iter()
            .zip(&double.problem.constraints)
        {
            let (one, two) = (a.weighting().sigma, b.weighting().sigma);
            assert!(
                (two - 2.0 * one).abs() <= 1e-12 * one,
                "{path} {}: {one} → {two}",
                a.name
            );
            assert_ne!(format!("{:?}", a.constraint), format!("{:?}", b.constraint));
        }
        let (mut a, b) = (
            s.simulation.clone().unwrap(),
            double.simulation.clone().unwrap(),
        );
        assert_eq!(
            b.plan.joint_noise_rad,
            2.0 * a.plan.joint_noise_rad,
            "{path}"
        );
        // Nothing else of the simulation changes.
        let scale = |p: &mut armcal::problem::SimPlan| p.joint_noise_rad *= 2.0;
        scale(&mut a.plan);
        a.validation.iter_mut().for_each(scale);
        for plans in &mut a.blocks {
            scale(&mut plans.measurements);
            plans.validation.iter_mut().for_each(scale);
        }
        assert_eq!(a, b, "{path}");
    }
}
