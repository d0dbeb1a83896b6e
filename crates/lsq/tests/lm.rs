//! Levenberg–Marquardt on small problems with known answers.

use std::sync::Arc;

use armcal_geometry::{Iso3, Vector3, Vector6, se3, skew};
use armcal_lsq::*;
use nalgebra::{DMatrix, DVector};

mod common;
use common::{Closure, solve};

fn block(name: &str, value: Vec<f64>) -> ParameterBlock {
    ParameterBlock::new(name, Arc::new(Euclidean(value.len())), value)
}

/// r = A·x − b: LM must land on the normal-equations solution with covariance (AᵀA)⁻¹.
#[test]
fn linear_least_squares_and_its_covariance() {
    let a = DMatrix::from_row_slice(4, 2, &[1.0, 0.0, 1.0, 1.0, 1.0, 2.0, 1.0, 3.0]);
    let b = DVector::from_row_slice(&[0.1, 0.9, 2.2, 2.9]);
    let (a2, b2) = (a.clone(), b.clone());
    let problem = Closure {
        groups: (0..4)
            .map(|_| GroupSpec {
                rows: 1,
                blocks: vec![0],
                loss: Loss::Trivial,
            })
            .collect(),
        residual: move |bl: &[ParameterBlock], r: &mut [f64]| {
            let x = DVector::from_column_slice(&bl[0].value);
            r.copy_from_slice((&a2 * x - &b2).as_slice());
        },
        jacobian: move |_: &[ParameterBlock], j: &mut [Vec<DMatrix<f64>>]| {
            for (i, g) in j.iter_mut().enumerate() {
                g[0] = a.rows(i, 1).into_owned();
            }
        },
    };
    let report = solve(&problem, vec![block("x", vec![5.0, -5.0])]);
    assert_eq!(report.status, LmStatus::Converged);
    let at = DMatrix::from_row_slice(4, 2, &[1.0, 0.0, 1.0, 1.0, 1.0, 2.0, 1.0, 3.0]);
    let ata = at.transpose() * &at;
    let expected = ata.clone().cholesky().unwrap().solve(&(at.transpose() * b));
    assert!((DVector::from_column_slice(&report.blocks[0].value) - expected).norm() < 1e-10);
    let cov = report.covariance.unwrap();
    assert!((cov.matrix - ata.try_inverse().unwrap()).norm() < 1e-10);
    assert_eq!(cov.names, ["x.0", "x.1"]);
}

/// A gauge: only x + y is seen. The difference stays where it started and is reported.
#[test]
fn a_null_direction_is_held_and_named() {
    let problem = Closure {
        groups: vec![GroupSpec {
            rows: 1,
            blocks: vec![0],
            loss: Loss::Trivial,
        }],
        residual: |b: &[ParameterBlock], r: &mut [f64]| r[0] = b[0].value[0] + b[0].value[1] - 1.0,
        jacobian: |_: &[ParameterBlock], j: &mut [Vec<DMatrix<f64>>]| {
            j[0][0] = DMatrix::from_row_slice(1, 2, &[1.0, 1.0])
        },
    };
    let mut b = block("p", vec![2.0, 0.0]);
    b.coordinate_names = vec!["p.x".into(), "p.y".into()];
    let report = solve(&problem, vec![b]);
    assert_eq!(report.status, LmStatus::Converged);
    let (x, y) = (report.blocks[0].value[0], report.blocks[0].value[1]);
    assert!(
        (x + y - 1.0).abs() < 1e-12 && (x - y - 2.0).abs() < 1e-12,
        "x = {x}, y = {y}"
    );
    assert_eq!(report.null_space.len(), 1);
    let w = &report.null_space[0].weights;
    assert_eq!(w.len(), 2);
    assert!(
        (w[0].1.abs() - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9 && w[0].1 * w[1].1 < 0.0,
        "{w:?}"
    );
}

#[test]
fn priors_fixed_and_frozen_coordinates() {
    // r = x − 1 with σ = 1 and a prior N(0, 1): the posterior mean is ½.
    let problem = Closure {
        groups: vec![GroupSpec {
            rows: 2,
            blocks: vec![0],
            loss: Loss::Trivial,
        }],
        residual: |b: &[ParameterBlock], r: &mut [f64]| {
            r[0] = b[0].value[0] - 1.0;
            r[1] = b[0].value[1] - 1.0;
        },
        jacobian: |_: &[ParameterBlock], j: &mut [Vec<DMatrix<f64>>]| {
            j[0][0] = DMatrix::identity(2, 2)
        },
    };
    let mut b = block("p", vec![3.0, 3.0]);
    b.prior = Some(Prior {
        mean: vec![0.0, 0.0],
        sigma: vec![1.0, f64::INFINITY],
    });
    let report = solve(&problem, vec![b.clone()]);
    assert!(
        (report.blocks[0].value[0] - 0.5).abs() < 1e-10,
        "{:?} {:?} {:?}",
        report.blocks[0].value,
        report.status,
        report.termination
    );
    assert!(
        (report.blocks[0].value[1] - 1.0).abs() < 1e-10,
        "an infinite σ is no prior"
    );
    b.frozen = vec![false, true];
    let report = solve(&problem, vec![b.clone()]);
    assert_eq!(
        report.blocks[0].value[1], 3.0,
        "a frozen coordinate does not move"
    );
    b.fixed = true;
    let err = LevenbergMarquardt::new(LmSettings::default())
        .unwrap()
        .solve(&problem, vec![b])
        .unwrap_err();
    assert_eq!(err, LmError::NoFreeParameters);
}

/// A line y = a·x + c with one gross outlier: Huber and Cauchy stay near the truth.
#[test]
fn robust_losses_resist_an_outlier() {
    let xs: Vec<f64> = (0..10).map(f64::from).collect();
    let ys: Vec<f64> = xs
        .iter()
        .enumerate()
        .map(|(i, x)| {
            2.0 * x
                + 1.0
                + if i == 7 {
                    50.0
                } else {
                    0.01 * (i as f64).sin()
                }
        })
        .collect();
    let fit = |loss: Loss| {
        let (xs, ys, xs2) = (xs.clone(), ys.clone(), xs.clone());
        let problem = Closure {
            groups: (0..10)
                .map(|_| GroupSpec {
                    rows: 1,
                    blocks: vec![0],
                    loss,
                })
                .collect(),
            residual: move |b: &[ParameterBlock], r: &mut [f64]| {
                for i in 0..10 {
                    r[i] = b[0].value[0] * xs[i] + b[0].value[1] - ys[i];
                }
            },
            jacobian: move |_: &[ParameterBlock], j: &mut [Vec<DMatrix<f64>>]| {
                for i in 0..10 {
                    j[i][0] = DMatrix::from_row_slice(1, 2, &[xs2[i], 1.0]);
                }
            },
        };
        let report = solve(&problem, vec![block("line", vec![0.0, 0.0])]);
        (report.blocks[0].value[0] - 2.0).abs()
    };
    let plain = fit(Loss::Trivial);
    for loss in [Loss::Huber { scale: 0.1 }, Loss::Cauchy { scale: 0.1 }] {
        let robust = fit(loss);
        assert!(
            robust < 0.05 && robust * 10.0 < plain,
            "{loss:?}: slope error {robust} vs {plain} without"
        );
    }
}

/// A pose on SE(3) from point pairs, with analytic tangent Jacobians: exact recovery.
#[test]
fn a_pose_on_se3_is_recovered_exactly() {
    let truth = se3::exp(&Vector6::new(0.3, -1.2, 2.0, 0.5, -0.2, 1.0));
    let points: Vec<Vector3<f64>> = (0..6)
        .map(|i| {
            Vector3::new(
                f64::from(i).sin(),
                f64::from(i * i).cos(),
                0.3 * f64::from(i),
            )
        })
        .collect();
    let targets: Vec<Vector3<f64>> = points
        .iter()
        .map(|p| truth * nalgebra::Point3::from(*p))
        .map(|p| p.coords)
        .collect();
    let (p2, t2) = (points.clone(), targets.clone());
    let problem = Closure {
        groups: (0..6)
            .map(|_| GroupSpec {
                rows: 3,
                blocks: vec![0],
                loss: Loss::Trivial,
            })
            .collect(),
        residual: move |b: &[ParameterBlock], r: &mut [f64]| {
            let t = Se3::load(&b[0].value);
            for i in 0..6 {
                let e = (t * nalgebra::Point3::from(p2[i])).coords - t2[i];
                r[3 * i..3 * i + 3].copy_from_slice(e.as_slice());
            }
        },
        // ∂(T·Exp(δ)·p)/∂[θ; ρ] = R·[−[p]×, I].
        jacobian: move |b: &[ParameterBlock], j: &mut [Vec<DMatrix<f64>>]| {
            let r = Se3::load(&b[0].value)
                .rotation
                .to_rotation_matrix()
                .into_inner();
            for i in 0..6 {
                let mut m = DMatrix::zeros(3, 6);
                m.view_mut((0, 0), (3, 3))
                    .copy_from(&(-r * skew(&points[i])));
                m.view_mut((0, 3), (3, 3)).copy_from(&r);
                j[i][0] = m;
            }
        },
    };
    let start = Iso3::identity();
    let report = solve(
        &problem,
        vec![ParameterBlock::new(
            "pose",
            Arc::new(Se3),
            Se3::store(&start),
        )],
    );
    assert_eq!(report.status, LmStatus::Converged);
    let estimate = Se3::load(&report.blocks[0].value);
    assert!(
        se3::minus(&estimate, &truth).norm() < 1e-9,
        "{}",
        se3::minus(&estimate, &truth).norm()
    );
    assert!(report.final_cost < 1e-20);
    assert!(
        report.history.windows(2).all(|w| w[1].cost <= w[0].cost),
        "LM never increases the cost"
    );
}

#[test]
fn bad_settings_are_rejected() {
    let bad = |s: LmSettings| LevenbergMarquardt::new(s).is_err();
    assert!(bad(LmSettings {
        max_iterations: 0,
        ..LmSettings::default()
    }));
    assert!(bad(LmSettings {
        function_tolerance: -1.0,
        ..LmSettings::default()
    }));
    assert!(bad(LmSettings {
        null_space_tolerance: 1.5,
        ..LmSettings::default()
    }));
    assert!(bad(LmSettings {
        initial_damping: 0.0,
        ..LmSettings::default()
    }));
}

/// Many 2-D points, each seen directly and through one shared offset: a block-sparse problem
/// (one block per point plus the offset) above the sparse threshold.
struct Points {
    groups: Vec<GroupSpec>,
    direct: Vec<[f64; 2]>,
    shifted: Vec<[f64; 2]>,
    with_direct: bool,
}

impl Points {
    fn new(n: usize, with_direct: bool) -> Points {
        let offset = [0.3, -0.7];
        let truth: Vec<[f64; 2]> = (0..n)
            .map(|i| [f64::from(i as u32).sin(), 0.1 * f64::from(i as u32)])
            .collect();
        let noise = |i: usize, k: f64| 1e-3 * (f64::from(i as u32) * k).cos();
        let direct = truth
            .iter()
            .enumerate()
            .map(|(i, p)| [p[0] + noise(i, 1.3), p[1] + noise(i, 2.1)])
            .collect();
        let shifted = truth
            .iter()
            .enumerate()
            .map(|(i, p)| {
                [
                    p[0] + offset[0] + noise(i, 0.7),
                    p[1] + offset[1] + noise(i, 3.3),
                ]
            })
            .collect();
        let mut groups = Vec::new();
        for i in 0..n {
            if with_direct {
                groups.push(GroupSpec {
                    rows: 2,
                    blocks: vec![i],
                    loss: Loss::Trivial,
                });
            }
            groups.push(GroupSpec {
                rows: 2,
                blocks: vec![i, n],
                loss: Loss::Trivial,
            });
        }
        Points {
            groups,
            direct,
            shifted,
            with_direct,
        }
    }

    fn blocks(&self) -> Vec<ParameterBlock> {
        let n = self.direct.len();
        (0..=n)
            .map(|i| block(&format!("b{i}"), vec![0.0, 0.0]))
            .collect()
    }
}

impl Residuals for Points {
    fn groups(&self) -> &[GroupSpec] {
        &self.groups
    }
    fn evaluate(
        &self,
        b: &[ParameterBlock],
        r: &mut [f64],
        j: Option<&mut [Vec<DMatrix<f64>>]>,
    ) -> Result<(), EvalError> {
        let n = self.direct.len();
        let o = &b[n].value;
        let mut row = 0;
        for ((block, direct), shifted) in b[..n].iter().zip(&self.direct).zip(&self.shifted) {
            let p = &block.value;
            if self.with_direct {
                r[row] = p[0] - direct[0];
                r[row + 1] = p[1] - direct[1];
                row += 2;
            }
            r[row] = p[0] + o[0] - shifted[0];
            r[row + 1] = p[1] + o[1] - shifted[1];
            row += 2;
        }
        if let Some(j) = j {
            for g in j.iter_mut() {
                for m in g.iter_mut() {
                    *m = DMatrix::identity(2, 2);
                }
            }
        }
        Ok(())
    }
}

#[test]
fn sparse_cholesky_agrees_with_dense() {
    let problem = Points::new(200, true);
    let run = |linear_solver| {
        LevenbergMarquardt::new(LmSettings {
            linear_solver,
            ..LmSettings::default()
        })
        .unwrap()
        .solve(&problem, problem.blocks())
        .unwrap()
    };
    let (auto, dense) = (run(LinearSolver::Auto), run(LinearSolver::Dense));
    assert_eq!(auto.status, LmStatus::Converged);
    assert_eq!(dense.status, LmStatus::Converged);
    // Auto goes sparse above the threshold (402 coordinates); the sparse solver has a
    // covariance too.
    let (ca, cd) = (auto.covariance.unwrap(), dense.covariance.unwrap());
    assert!((&ca.matrix - &cd.matrix).norm() <= 1e-8 * cd.matrix.norm());
    for (a, d) in auto.blocks.iter().zip(&dense.blocks) {
        for (x, y) in a.value.iter().zip(&d.value) {
            assert!((x - y).abs() < 1e-9, "sparse {x} vs dense {y}");
        }
    }
    let offset = &auto.blocks[200].value;
    assert!(
        (offset[0] - 0.3).abs() < 1e-3 && (offset[1] + 0.7).abs() < 1e-3,
        "{offset:?}"
    );
}

#[test]
fn a_rank_deficient_sparse_problem_names_its_null_space_as_dense_does() {
    // Seen only through the offset: points and offset trade off (a 2-d gauge).
    let problem = Points::new(160, false);
    let sparse = LevenbergMarquardt::new(LmSettings {
        linear_solver: LinearSolver::Sparse,
        ..LmSettings::default()
    })
    .unwrap()
    .solve(&problem, problem.blocks())
    .unwrap();
    assert_eq!(
        sparse.status,
        LmStatus::Converged,
        "{:?}",
        sparse.termination
    );
    let dense = LevenbergMarquardt::new(LmSettings {
        linear_solver: LinearSolver::Dense,
        ..LmSettings::default()
    })
    .unwrap()
    .solve(&problem, problem.blocks())
    .unwrap();
    assert_eq!(dense.status, LmStatus::Converged);
    assert_eq!(dense.null_space.len(), 2);
    assert_eq!(sparse.null_space, dense.null_space);
}

#[test]
fn logging_through_the_argmin_observer_changes_nothing() {
    let problem = Points::new(20, true);
    let run = |verbose| {
        LevenbergMarquardt::new(LmSettings {
            verbose,
            ..LmSettings::default()
        })
        .unwrap()
        .solve(&problem, problem.blocks())
        .unwrap()
    };
    let (quiet, logged) = (run(false), run(true));
    assert_eq!(quiet.iterations, logged.iterations);
    for (a, b) in quiet.blocks.iter().zip(&logged.blocks) {
        assert_eq!(a.value, b.value);
    }
}
