//! Observability and pose selection on the reference scenario: unobservable directions named,
//! the pool's information consistent with a fresh analysis, the relaxation a bound of the
//! exact designs, exchange locally optimal, and designs far better than random choices.

use std::path::Path;
use std::sync::OnceLock;

use armcal_design::{
    Choice, Criterion, DesignSpec, Objective, Observability, Pool, PoolSpec, design,
};
use armcal_problem::Dataset;
use armcal_scenario::Scenario;
use rand::SeedableRng;

fn reference() -> Scenario {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/zhu2019_dual_reinovo.toml");
    armcal_scenario::load(&path, &armcal::default_registry().unwrap()).unwrap()
}

/// The reference scenario and its pool of 500 candidate lines (generated once).
fn pool() -> &'static (Scenario, Pool) {
    static POOL: OnceLock<(Scenario, Pool)> = OnceLock::new();
    POOL.get_or_init(|| {
        let scenario = reference();
        let pool = Pool::generate(
            &scenario,
            &PoolSpec {
                candidates: 500,
                stops: None,
                seed: 2019,
            },
        )
        .unwrap();
        (scenario, pool)
    })
}

fn spec(criterion: &str, choose_stops: bool) -> DesignSpec {
    DesignSpec {
        criterion: criterion.parse().unwrap(),
        select: None,
        choose_stops,
        starts: armcal_design::DEFAULT_STARTS,
        seed: 1,
    }
}

/// The first `lines` lines of a simulated data set.
fn first_lines(data: &Dataset, lines: u32) -> Dataset {
    Dataset {
        rows: data
            .rows
            .iter()
            .filter(|r| r.line <= lines)
            .cloned()
            .collect(),
        source: None,
    }
}

#[test]
fn a_pose_set_that_leaves_a_parameter_unobservable_names_it() {
    let scenario = reference();
    let simulated = armcal_pipeline::simulate(&scenario).unwrap();
    let nominal = &scenario.problem.system.nominal;
    let all =
        Observability::of(&scenario.problem, &simulated.measurements.dataset, nominal).unwrap();
    assert!(all.unobservable.is_empty(), "{:?}", all.unobservable);
    assert!(all.sigmas.iter().all(|p| p.sigma.is_some()));
    assert!(all.indices.o3 > 0.0 && all.criteria.log_det.is_some());

    // Two lines cannot fix the base-base rotation (section 4.1 asks for three).
    let two = first_lines(&simulated.measurements.dataset, 2);
    let o = Observability::of(&scenario.problem, &two, nominal).unwrap();
    assert!(!o.unobservable.is_empty());
    let named: Vec<&str> = o
        .unobservable
        .iter()
        .flat_map(|d| d.coordinates.iter().map(|(n, _)| n.as_str()))
        .collect();
    assert!(
        named.iter().any(|n| n.starts_with("active.base.")),
        "{named:?}"
    );
    for name in &named {
        assert_eq!(o.sigma(name), None, "{name} is unobservable");
    }
    assert_eq!(o.indices.o3, 0.0);
    assert_eq!(o.criteria.log_det, None);
    let text = armcal_design::observability_text(&o);
    assert!(text.contains("(unobservable)") && text.contains("unobservable directions:\n"));
}

#[test]
fn the_pools_information_is_that_of_a_fresh_analysis() {
    let (scenario, pool) = pool();
    assert_eq!(pool.lines.len(), 500);
    assert!(pool.lines.iter().all(|l| l.rows.len() == 10));
    assert_eq!(pool.default_stops(0), vec![0, 3, 6, 9]);
    // Lines far apart in the pool: their rows map to their own Jacobian rows.
    for l in [0, 137, 499] {
        let choice = Choice {
            lines: vec![(l, (0..10).collect())],
        };
        let data = pool.dataset(&choice);
        let info = armcal_lm::identification_unchecked(
            &scenario.problem,
            &data,
            &scenario.problem.system.nominal,
            true,
        )
        .unwrap();
        assert_eq!(info.names, pool.names);
        let mut j = info.jacobian.clone();
        for (c, s) in pool.scaling.scale.iter().enumerate() {
            j.column_mut(c).unscale_mut(*s);
        }
        let fresh = j.tr_mul(&j);
        let from_pool = pool.line_information(l, &(0..10).collect::<Vec<_>>());
        let err = (&fresh - &from_pool).norm() / fresh.norm();
        assert!(err < 1e-12, "line {l}: {err}");
    }
    // Every stop lies on the nominal axis: the candidates satisfy the constraint exactly.
    let block = &scenario.problem.constraints[0];
    for row in pool.data.rows.iter().step_by(97) {
        let m = block
            .mismatch(
                &scenario.problem.system,
                &scenario.problem.system.nominal,
                row,
            )
            .unwrap();
        assert!(m < 1e-9, "{m}");
    }
}

#[test]
fn the_relaxation_bounds_the_exact_designs() {
    let (_, pool) = pool();
    for criterion in ["D", "A", "c:active.base.translation", "c:camera.rotation"] {
        let d = design(pool, &spec(criterion, false)).unwrap();
        let r = d
            .relaxation
            .clone()
            .expect("D, A and c have cone formulations");
        // Lower loss is better: no exact design at eq. 15's depths beats the relaxation.
        let slack = 1e-7 * r.bound.abs();
        assert!(r.bound <= r.exact + slack, "{criterion}: {r:?}");
        assert!(r.bound <= r.rounded + slack, "{criterion}: {r:?}");
        assert!(r.exact <= r.rounded + slack, "{criterion}: {r:?}");
        assert!(
            (d.loss - r.exact).abs() <= slack,
            "{criterion}: {} {r:?}",
            d.loss
        );
        // The bound is tight to a few per cent (the relaxation's weights are nearly 0 or 1):
        // for D per dimension, as (det M)^(1/n).
        let gap = match criterion {
            "D" => (r.exact - r.bound) / pool.dim() as f64,
            _ => (r.exact - r.bound) / r.bound,
        };
        assert!(gap < 0.1, "{criterion}: gap {gap}");
    }
    // E has no cone formulation without the PSD cone: exchange only.
    let e = design(pool, &spec("E", false)).unwrap();
    assert!(e.relaxation.is_none());
    assert!(e.relaxation_note.unwrap().contains("PSD cone"));
}

#[test]
fn exchange_ends_where_no_single_swap_helps() {
    let (_, pool) = pool();
    for criterion in ["D", "E"] {
        let d = design(pool, &spec(criterion, false)).unwrap();
        let objective = Objective::new(
            &criterion.parse::<Criterion>().unwrap(),
            &pool.names,
            &pool.scaling.scale,
        )
        .unwrap();
        let info = |c: &Choice| {
            let mut m = pool.prior.clone();
            for (l, s) in &c.lines {
                m += pool.line_information(*l, s);
            }
            m
        };
        assert!((objective.loss(&info(&d.choice)) - d.loss).abs() < 1e-9 * d.loss.abs());
        let chosen: Vec<usize> = d.choice.lines.iter().map(|(l, _)| *l).collect();
        for a in 0..chosen.len() {
            for c in (0..pool.lines.len()).step_by(7) {
                if chosen.contains(&c) {
                    continue;
                }
                let mut other = d.choice.clone();
                other.lines[a] = (c, pool.default_stops(c));
                let loss = objective.loss(&info(&other));
                assert!(
                    loss >= d.loss - 1e-9 * d.loss.abs(),
                    "{criterion}: swap {a}→{c}"
                );
            }
        }
    }
}

/// The bound of `active.base`'s translation (mm) for a choice, at the truth.
fn base_translation_bound(scenario: &Scenario, pool: &Pool, choice: &Choice) -> Option<f64> {
    let truth = &scenario.simulation.as_ref().unwrap().truth;
    Observability::of(&scenario.problem, &pool.dataset(choice), truth)
        .unwrap()
        .sigma("active.base.translation")
}

#[test]
fn designs_determine_the_base_far_better_than_random_choices() {
    let (scenario, pool) = pool();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut random: Vec<f64> = (0..200)
        .filter_map(|_| base_translation_bound(scenario, pool, &pool.random(&[7], &mut rng)))
        .collect();
    assert!(
        random.len() >= 195,
        "nearly every random choice determines the base"
    );
    random.sort_by(f64::total_cmp);
    let median = random[random.len() / 2];
    for (criterion, limit) in [("D", 0.6), ("c:active.base.translation", 0.5)] {
        let mut ratios = Vec::new();
        for choose_stops in [false, true] {
            let d = design(pool, &spec(criterion, choose_stops)).unwrap();
            let ratio = base_translation_bound(scenario, pool, &d.choice).unwrap() / median;
            assert!(
                ratio <= limit,
                "{criterion} (depths chosen: {choose_stops}): {ratio}"
            );
            ratios.push(ratio);
        }
        // Choosing the depths too helps further.
        assert!(ratios[1] < ratios[0], "{criterion}: {ratios:?}");
    }
}

fn load(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name);
    armcal_scenario::load(&path, &armcal::default_registry().unwrap()).unwrap()
}

#[test]
fn every_scenario_has_an_analysis_of_its_poses() {
    for name in [
        "zhu2019_dual_reinovo.toml",
        "zhu2019_dual_reinovo_kinematics.toml",
        "axxb_dual_reinovo.toml",
        "axyb_dual_reinovo.toml",
        "axbycz_dual_reinovo.toml",
        "laser_line_dual_reinovo.toml",
        "three_arm_mixed.toml",
        "four_arm_star.toml",
    ] {
        let scenario = load(name);
        let o = armcal_design::observe(&scenario, None).unwrap();
        assert!(o.rows > 0 && !o.names.is_empty(), "{name}");
        // Every unknown's quantities are reported, determined or named as not.
        for u in &scenario.problem.system.unknowns {
            assert!(
                o.quantities
                    .iter()
                    .any(|q| q.name.starts_with(&format!("{}.", u.name))),
                "{name}: {}",
                u.name
            );
        }
        let determined = o.sigmas.iter().filter(|p| p.sigma.is_some()).count();
        assert!(determined > 0, "{name}");
        if name.contains("kinematics") {
            assert!(
                o.names.iter().any(|n| n.contains(".link")),
                "{name}: kinematics free"
            );
        }
    }
}

#[test]
fn pose_blocks_and_several_blocks_are_designed_too() {
    // AX = YB: every stop its own candidate; three arms, three blocks: one budget per block
    // (no relaxation), swaps within a block.
    for (name, candidates) in [("axyb_dual_reinovo.toml", 60), ("three_arm_mixed.toml", 30)] {
        let scenario = load(name);
        let pool = Pool::generate(
            &scenario,
            &PoolSpec {
                candidates,
                stops: None,
                seed: 3,
            },
        )
        .unwrap();
        let blocks = scenario.problem.constraints.len();
        assert_eq!(pool.lines.len(), blocks * candidates, "{name}");
        let d = design(&pool, &spec("D", true)).unwrap();
        assert_eq!(d.relaxation.is_some(), blocks == 1, "{name}");
        let select = spec("D", true).select(&pool);
        for (b, &k) in select.iter().enumerate() {
            let chosen = d
                .choice
                .lines
                .iter()
                .filter(|(l, _)| pool.lines[*l].block == b)
                .count();
            assert_eq!(chosen, k, "{name}: block {b}");
        }
        assert!(
            d.loss < d.baseline_loss,
            "{name}: {} vs {}",
            d.loss,
            d.baseline_loss
        );
        // The chosen poses satisfy every block exactly on the nominal system.
        let data = pool.dataset(&d.choice);
        for row in &data.rows {
            let c = &scenario.problem.constraints[row.block];
            let m = c
                .mismatch(
                    &scenario.problem.system,
                    &scenario.problem.system.nominal,
                    row,
                )
                .unwrap();
            assert!(m < 1e-9, "{name}: {m}");
        }
    }
}

#[test]
fn a_design_that_cannot_determine_every_parameter_says_so() {
    // Two lines leave the base-base rotation free, whichever two are chosen.
    let (_, pool) = pool();
    let mut s = spec("D", false);
    s.select = Some(2);
    let err = design(pool, &s).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("no choice of [2] lines"), "{text}");
    assert!(text.contains("active.base.rot_"), "{text}");
}
