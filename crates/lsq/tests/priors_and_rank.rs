//! The engine's rank analysis with priors and at the solution, and the priors' Jacobian away
//! from their mean (issue 11, item 3). Each test failed before its mend.

use std::sync::Arc;

use armcal_geometry::{Vector3, so3};
use armcal_lsq::*;
use nalgebra::{DMatrix, UnitQuaternion};

mod common;
use common::{Closure, solve};

fn one_group(rows: usize) -> Vec<GroupSpec> {
    vec![GroupSpec {
        rows,
        blocks: vec![0],
        loss: Loss::Trivial,
    }]
}

/// The data see only `a + b`; priors `a ~ N(0, 1)`, `b ~ N(1, 1)` fix the difference. The
/// data-only rank analysis held `a − b` at its start, so the prior could not act and the
/// answer depended on where the solve began (the two-axis positioner of issue 11: 107 mm
/// from the optimum, `converged`).
#[test]
fn a_combination_only_the_priors_fix_moves_as_they_want_from_any_start() {
    let problem = Closure {
        groups: one_group(1),
        residual: |b: &[ParameterBlock], r: &mut [f64]| {
            r[0] = (b[0].value[0] + b[0].value[1] - 3.0) / 0.1
        },
        jacobian: |_: &[ParameterBlock], j: &mut [Vec<DMatrix<f64>>]| {
            j[0][0] = DMatrix::from_row_slice(1, 2, &[10.0, 10.0])
        },
    };
    // The minimum of 100·(a + b − 3)² + a² + (b − 1)²: the normal equations
    // [[101, 100], [100, 101]]·(a, b) = (300, 301).
    let m = nalgebra::Matrix2::new(101.0, 100.0, 100.0, 101.0);
    let optimum = m.try_inverse().unwrap() * nalgebra::Vector2::new(300.0, 301.0);
    for start in [[5.0, 0.0], [-2.0, 4.0], [0.0, 0.0]] {
        let mut block = ParameterBlock::new("p", Arc::new(Euclidean(2)), start.to_vec());
        block.coordinate_names = vec!["p.a".into(), "p.b".into()];
        block.prior = Some(Prior {
            mean: vec![0.0, 1.0],
            sigma: vec![1.0, 1.0],
        });
        let report = solve(&problem, vec![block]);
        assert_eq!(report.status, LmStatus::Converged, "from {start:?}");
        let (a, b) = (report.blocks[0].value[0], report.blocks[0].value[1]);
        assert!(
            (a - optimum[0]).abs() < 1e-9 && (b - optimum[1]).abs() < 1e-9,
            "from {start:?}: ({a}, {b}) instead of {optimum:?}"
        );
        assert!(
            report.null_space.is_empty(),
            "nothing is held: {:?}",
            report.null_space
        );
        // What the data alone leave free is still said: a − b.
        assert_eq!(report.data_null_space.len(), 1, "from {start:?}");
        let w = &report.data_null_space[0].weights;
        assert!(w.len() == 2 && w[0].1 * w[1].1 < 0.0, "{w:?}");
        // And the covariance is the posterior's.
        let cov = report.covariance.as_ref().unwrap();
        assert!((&cov.matrix - m.try_inverse().unwrap()).norm() < 1e-9);
    }

    // The information analysis agrees: nothing held, a − b free in the data.
    let mut block = ParameterBlock::new("p", Arc::new(Euclidean(2)), vec![1.0, 2.0]);
    block.prior = Some(Prior {
        mean: vec![0.0, 1.0],
        sigma: vec![1.0, 1.0],
    });
    let info = information(&problem, &[block], 1e-7).unwrap();
    assert!(info.null_space.is_empty());
    assert_eq!(info.data_null_space.len(), 1);
    assert!(!info.in_null_space("p.0") && info.in_data_null_space("p.0"));
}

/// `r = (x − 1, x·(y − 2))` from `(0, 0)`: at the start `y` is invisible (its column is
/// `x = 0`), at the solution it is determined. The solve held `y` at 0 throughout, ending at
/// `x = 0.2` with cost 1.6 and `y` reported unobservable, because it re-checked the rank
/// only for directions that appear.
#[test]
fn a_direction_determined_only_at_the_solution_is_freed() {
    let problem = Closure {
        groups: one_group(2),
        residual: |b: &[ParameterBlock], r: &mut [f64]| {
            let (x, y) = (b[0].value[0], b[0].value[1]);
            r[0] = x - 1.0;
            r[1] = x * (y - 2.0);
        },
        jacobian: |b: &[ParameterBlock], j: &mut [Vec<DMatrix<f64>>]| {
            let (x, y) = (b[0].value[0], b[0].value[1]);
            j[0][0] = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, y - 2.0, x]);
        },
    };
    let block = ParameterBlock::new("p", Arc::new(Euclidean(2)), vec![0.0, 0.0]);
    let report = solve(&problem, vec![block]);
    assert_eq!(
        report.status,
        LmStatus::Converged,
        "{:?}",
        report.termination
    );
    let (x, y) = (report.blocks[0].value[0], report.blocks[0].value[1]);
    assert!(
        (x - 1.0).abs() < 1e-9 && (y - 2.0).abs() < 1e-9,
        "({x}, {y}), cost {}, held {:?}",
        report.final_cost,
        report.null_space
    );
    assert!(report.null_space.is_empty());
    assert!(report.final_cost < 1e-18);
}

/// A rotation pulled by two measurements and by a prior whose mean is 150° away: the solve
/// stops where the cost's gradient vanishes, and its covariance is the Gauss–Newton one of the
/// true Jacobians. With the prior's Jacobian taken as the identity (exact only at the prior's
/// mean) the optimum was the same (`J_r⁻¹(ω)ᵀ·ω = ω`) but the prior's information was taken
/// as `1/σ²·I` 150° from its mean, and the covariance was wrong.
#[test]
fn a_rotation_prior_far_from_its_mean_pulls_along_its_true_gradient() {
    let targets = [
        UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 0.3)),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.4, 0.0, 0.0)),
    ];
    let mean = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 150f64.to_radians(), 0.2));
    let (sigma_data, sigma_prior) = (0.2, 0.15);
    let log_from =
        |q: &UnitQuaternion<f64>, x: &UnitQuaternion<f64>| (q.inverse() * x).scaled_axis();
    let value = |b: &ParameterBlock| quaternion(&b.value);
    let problem = Closure {
        groups: one_group(6),
        residual: move |b: &[ParameterBlock], r: &mut [f64]| {
            let x = value(&b[0]);
            for (k, t) in targets.iter().enumerate() {
                let d = log_from(t, &x) / sigma_data;
                r[3 * k..3 * k + 3].copy_from_slice(d.as_slice());
            }
        },
        jacobian: move |b: &[ParameterBlock], j: &mut [Vec<DMatrix<f64>>]| {
            let x = value(&b[0]);
            let mut m = DMatrix::zeros(6, 3);
            for (k, t) in targets.iter().enumerate() {
                let jr = so3::right_jacobian_inverse(&log_from(t, &x)) / sigma_data;
                m.view_mut((3 * k, 0), (3, 3)).copy_from(&jr);
            }
            j[0][0] = m;
        },
    };
    let q = UnitQuaternion::identity();
    let mut block = ParameterBlock::new("r", Arc::new(So3), vec![q.w, q.i, q.j, q.k]);
    block.prior = Some(Prior {
        mean: vec![mean.w, mean.i, mean.j, mean.k],
        sigma: vec![sigma_prior; 3],
    });
    let report = solve(&problem, vec![block]);
    assert_eq!(
        report.status,
        LmStatus::Converged,
        "{:?}",
        report.termination
    );
    let x = quaternion(&report.blocks[0].value);
    let cost = |x: &UnitQuaternion<f64>| {
        let data: f64 = targets
            .iter()
            .map(|t| log_from(t, x).norm_squared() / (sigma_data * sigma_data))
            .sum();
        0.5 * (data + log_from(&mean, x).norm_squared() / (sigma_prior * sigma_prior))
    };
    let h = 1e-6;
    let gradient: Vec<f64> = (0..3)
        .map(|i| {
            let mut d = Vector3::zeros();
            d[i] = h;
            let plus = x * UnitQuaternion::from_scaled_axis(d);
            let minus = x * UnitQuaternion::from_scaled_axis(-d);
            (cost(&plus) - cost(&minus)) / (2.0 * h)
        })
        .collect();
    let norm = gradient.iter().map(|g| g * g).sum::<f64>().sqrt();
    assert!(
        norm < 1e-5,
        "the cost's gradient at the solution is {gradient:?} (cost {})",
        cost(&x)
    );
    let mut information = DMatrix::<f64>::zeros(3, 3);
    for t in &targets {
        let j = so3::right_jacobian_inverse(&log_from(t, &x)) / sigma_data;
        information += j.transpose() * j;
    }
    let j = so3::right_jacobian_inverse(&log_from(&mean, &x)) / sigma_prior;
    information += j.transpose() * j;
    let expected = DMatrix::from_column_slice(3, 3, information.try_inverse().unwrap().as_slice());
    let covariance = &report.covariance.as_ref().unwrap().matrix;
    assert!(
        (covariance - &expected).norm() < 1e-9 * expected.norm(),
        "covariance {covariance} instead of {expected}"
    );
    // The reported cost is the cost.
    assert!((report.final_cost - cost(&x)).abs() < 1e-9 * cost(&x));
}

/// Every manifold's `minus_jacobian` against central differences of `⊞` and `⊟`, far from
/// the identity.
#[test]
fn minus_jacobians_match_central_differences() {
    let q = |v: [f64; 3]| {
        let q = UnitQuaternion::from_scaled_axis(Vector3::from(v));
        vec![q.w, q.i, q.j, q.k]
    };
    // (manifold, y, x)
    type Case = (Arc<dyn Manifold>, Vec<f64>, Vec<f64>);
    let cases: Vec<Case> = vec![
        (Arc::new(So3), q([0.3, 2.0, -0.5]), q([-1.0, 0.2, 0.4])),
        (
            Arc::new(Se3),
            [vec![0.4, -1.2, 2.0], q([1.5, -0.3, 0.8])].concat(),
            [vec![-0.5, 0.1, 0.3], q([0.0, 0.9, -1.1])].concat(),
        ),
        (
            Arc::new(Euclidean(3)),
            vec![1.0, 2.0, 3.0],
            vec![-1.0, 0.5, 0.0],
        ),
    ];
    for (manifold, y, x) in cases {
        let analytic = manifold.minus_jacobian(&y, &x);
        let k = manifold.tangent_dim();
        let h = 1e-6;
        let mut numeric = DMatrix::zeros(k, k);
        let mut moved = vec![0.0; manifold.ambient_dim()];
        let (mut a, mut b) = (vec![0.0; k], vec![0.0; k]);
        for j in 0..k {
            let mut d = vec![0.0; k];
            d[j] = h;
            manifold.plus(&y, &d, &mut moved);
            manifold.minus(&moved, &x, &mut a);
            d[j] = -h;
            manifold.plus(&y, &d, &mut moved);
            manifold.minus(&moved, &x, &mut b);
            for i in 0..k {
                numeric[(i, j)] = (a[i] - b[i]) / (2.0 * h);
            }
        }
        assert!(
            (&analytic - &numeric).norm() < 1e-7,
            "{}: {analytic} against {numeric}",
            manifold.kind()
        );
        assert!(
            (&analytic - DMatrix::identity(k, k)).norm() > 0.05 || manifold.kind() == "rn",
            "{}: far from the identity the Jacobian is not the identity",
            manifold.kind()
        );
    }
}
