//! The AXB = YCZ maths on synthetic stops: exact recovery, noise, degenerate data.

use armcal_axbycz::wu2016::{
    self, AxbyczError, AxbyczResiduals, Data, Degeneracy, Estimate, Lifting, NullDirection,
    Options, ROWS_PER_STOP, Start,
};
use armcal_geometry::{Iso3, Vector3, Vector6, se3};
use armcal_lsq::{Loss, Manifold, Residuals, Se3};
use armcal_problem::Status;
use armcal_sim::{SimRng, noisy_pose, normal3, stream, uniform};
use nalgebra::{DMatrix, Matrix3, Quaternion, Translation3, UnitQuaternion};

/// A random pose: rotation uniform-ish (angle up to π), translation up to `reach` metres.
fn pose(rng: &mut SimRng, reach: f64) -> Iso3 {
    let w = normal3(rng);
    let w = w / w.norm() * uniform(rng, 0.0, 3.1);
    Iso3::from_parts(
        Translation3::from(normal3(rng) * reach),
        UnitQuaternion::from_scaled_axis(w),
    )
}

fn truth(rng: &mut SimRng) -> Estimate {
    Estimate {
        x: pose(rng, 0.1),
        y: pose(rng, 1.0),
        z: pose(rng, 0.1),
    }
}

/// `B_i = (A_i·X)⁻¹·Y·C_i·Z`: the camera measurement of a noise-free stop.
fn measure(t: &Estimate, a: &Iso3, c: &Iso3) -> Iso3 {
    (a * t.x).inverse() * t.y * c * t.z
}

struct Stops {
    a: Vec<Iso3>,
    b: Vec<Iso3>,
    c: Vec<Iso3>,
}

fn generic(rng: &mut SimRng, t: &Estimate, n: usize) -> Stops {
    let a: Vec<Iso3> = (0..n).map(|_| pose(rng, 0.5)).collect();
    let c: Vec<Iso3> = (0..n).map(|_| pose(rng, 0.5)).collect();
    let b = a.iter().zip(&c).map(|(a, c)| measure(t, a, c)).collect();
    Stops { a, b, c }
}

/// Rotation error (rad) and translation error relative to the true translation's norm.
fn errors(estimate: &Iso3, truth: &Iso3) -> (f64, f64) {
    let d = truth.inverse() * estimate;
    (
        d.rotation.angle(),
        (estimate.translation.vector - truth.translation.vector).norm()
            / truth.translation.vector.norm(),
    )
}

fn assert_recovers(e: &Estimate, t: &Estimate, rot: f64, rel: f64) {
    for (name, est, tru) in [("X", e.x, t.x), ("Y", e.y, t.y), ("Z", e.z, t.z)] {
        let (r, p) = errors(&est, &tru);
        assert!(
            r <= rot && p <= rel,
            "{name}: rotation {r:.3e} rad, translation {p:.3e} relative"
        );
    }
}

#[test]
fn noise_free_generic_stops_give_the_truth() {
    let mut rng = stream(2016, "wu2016 noise-free");
    for trial in 0..20 {
        let t = truth(&mut rng);
        let n = 10 + trial;
        let s = generic(&mut rng, &t, n);
        let solution = wu2016::solve(&s.a, &s.b, &s.c, &Options::default()).unwrap();
        assert_eq!(solution.status, Status::Converged, "trial {trial}");
        assert_recovers(&solution.estimate(), &t, 1e-9, 1e-9);
        // The engine's cost is whitened (every row divided by σ_rot, the rotation rows by
        // √2·σ_rot): times σ_rot² it is at most the old algebraic cost ½Σ(‖F‖² + ‖e‖²/ℓ²).
        let sigma = Options::default().sigma_rotation;
        assert!(
            solution.final_cost * sigma * sigma < 1e-20,
            "{}",
            solution.final_cost
        );
        let (closed, _) = wu2016::closed_form(&s.a, &s.b, &s.c, &Options::default()).unwrap();
        assert_recovers(&closed, &t, 1e-9, 1e-9);
    }
}

/// The data the scenario simulates: the passive arm holds each configuration while the active
/// arm takes several views. Lifting around C needs nine passive rotations spanning the 3×3
/// matrices, so the closed form must pick A or B.
#[test]
fn passive_arm_holding_still_in_groups_is_solved() {
    let mut rng = stream(2016, "wu2016 groups");
    let t = truth(&mut rng);
    let (mut a, mut b, mut c) = (vec![], vec![], vec![]);
    for _ in 0..4 {
        let cg = pose(&mut rng, 0.5);
        for _ in 0..4 {
            let ai = pose(&mut rng, 0.5);
            b.push(measure(&t, &ai, &cg));
            a.push(ai);
            c.push(cg);
        }
    }
    let solution = wu2016::solve(&a, &b, &c, &Options::default()).unwrap();
    assert_ne!(solution.lifting, Some(Lifting::AroundC));
    assert_recovers(&solution.estimate(), &t, 1e-9, 1e-9);
}

#[test]
fn iteration_from_rough_values_converges() {
    let mut rng = stream(2016, "wu2016 from");
    let t = truth(&mut rng);
    let s = generic(&mut rng, &t, 6);
    let off = |p: &Iso3| p * se3::exp(&Vector6::new(0.1, -0.08, 0.05, 0.02, 0.03, -0.01));
    let options = Options {
        start: Start::From(Estimate {
            x: off(&t.x),
            y: off(&t.y),
            z: off(&t.z),
        }),
        ..Options::default()
    };
    let solution = wu2016::solve(&s.a, &s.b, &s.c, &options).unwrap();
    assert_eq!(solution.status, Status::Converged);
    assert_eq!(solution.lifting, None);
    assert_recovers(&solution.estimate(), &t, 1e-9, 1e-9);
    // Quadratic convergence: a handful of iterations.
    assert!(solution.iterations <= 8, "{}", solution.iterations);
}

/// PnP-like noise on the camera measurements: σ_rot = 1 mrad (0.057°) per axis, σ_pos = 0.3 mm.
#[test]
fn noisy_measurements_give_errors_of_the_noise_over_root_n() {
    let (sigma_rot, sigma_pos, n) = (1e-3, 3e-4, 60);
    let mut rng = stream(2016, "wu2016 noisy");
    for _ in 0..5 {
        let t = truth(&mut rng);
        let a: Vec<Iso3> = (0..n).map(|_| pose(&mut rng, 0.5)).collect();
        let c: Vec<Iso3> = (0..n).map(|_| pose(&mut rng, 0.5)).collect();
        let b: Vec<Iso3> = a
            .iter()
            .zip(&c)
            .map(|(a, c)| noisy_pose(&mut rng, &measure(&t, a, c), sigma_rot, sigma_pos))
            .collect();
        let options = Options {
            length_scale: sigma_pos / sigma_rot,
            ..Options::default()
        };
        let solution = wu2016::solve(&a, &b, &c, &options).unwrap();
        assert_eq!(solution.status, Status::Converged);
        // Each unknown averages n independent stops: its error is σ/√n times a geometry factor,
        // which stayed below 5 over 100 random systems (rotations and translations); 8 leaves
        // room for the seed without admitting a biased estimate (the noise-free error is 0).
        let root_n = (n as f64).sqrt();
        let e = solution.estimate();
        for (name, est, tru) in [("X", e.x, t.x), ("Y", e.y, t.y), ("Z", e.z, t.z)] {
            let rot = (tru.inverse() * est).rotation.angle();
            let pos = (est.translation.vector - tru.translation.vector).norm();
            assert!(rot < 8.0 * sigma_rot / root_n, "{name}: {rot:.3e} rad");
            assert!(pos < 8.0 * sigma_pos / root_n, "{name}: {pos:.3e} m");
        }
    }
}

/// The largest `‖Log((A·X·B)⁻¹·Y·C·Z)‖` over the stops (rotation rows only if `rotations`).
fn worst_residual(e: &Estimate, s: &Stops, rotations: bool) -> f64 {
    (0..s.a.len())
        .map(|i| {
            let r = se3::log(&((s.a[i] * e.x * s.b[i]).inverse() * e.y * s.c[i] * e.z));
            if rotations {
                r.fixed_rows::<3>(0).norm()
            } else {
                r.norm()
            }
        })
        .fold(0.0, f64::max)
}

fn moved(t: &Estimate, d: &NullDirection, eps: f64) -> Estimate {
    Estimate {
        x: t.x * se3::exp(&(d.x * eps)),
        y: t.y * se3::exp(&(d.y * eps)),
        z: t.z * se3::exp(&(d.z * eps)),
    }
}

/// Every reported direction is a true symmetry: moving along it by ε changes the equations
/// only to second order, while a generic direction changes them to first order. A pure
/// rotation direction of a rotation-only degeneracy is a symmetry of the rotation equations.
fn assert_gauge(t: &Estimate, s: &Stops, directions: &[NullDirection]) {
    let eps = 1e-5;
    assert!(!directions.is_empty());
    for d in directions {
        let rotation_only = [d.x, d.y, d.z]
            .iter()
            .all(|v| v.fixed_rows::<3>(3).norm() < 1e-15);
        let r = worst_residual(&moved(t, d, eps), s, rotation_only);
        assert!(r < 1e-8, "not a null direction: residual {r:.3e} for {d:?}");
    }
    let generic = NullDirection {
        x: Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        y: Vector6::zeros(),
        z: Vector6::zeros(),
    };
    assert!(worst_residual(&moved(t, &generic, eps), s, true) > 1e-6);
}

fn reference(t: &Estimate) -> Options {
    Options {
        reference: Some(*t),
        ..Options::default()
    }
}

#[test]
fn passive_arm_that_never_moves_is_degenerate() {
    let mut rng = stream(2016, "wu2016 still");
    let t = truth(&mut rng);
    let mut s = generic(&mut rng, &t, 15);
    let c0 = s.c[0];
    s.c = vec![c0; 15];
    s.b = s.a.iter().map(|a| measure(&t, a, &c0)).collect();
    let err = wu2016::solve(&s.a, &s.b, &s.c, &reference(&t)).unwrap_err();
    let AxbyczError::Degenerate { kind, directions } = &err else {
        panic!("{err}")
    };
    assert_eq!(*kind, Degeneracy::Still(Data::Passive));
    assert!(
        err.to_string()
            .contains("Y and Z separate only up to a composite"),
        "{err}"
    );
    assert_eq!(directions.len(), 6);
    assert_gauge(&t, &s, directions);
}

#[test]
fn active_arm_that_never_moves_is_degenerate() {
    let mut rng = stream(2016, "wu2016 active still");
    let t = truth(&mut rng);
    let mut s = generic(&mut rng, &t, 15);
    let a0 = s.a[0];
    s.a = vec![a0; 15];
    s.b = s.c.iter().map(|c| measure(&t, &a0, c)).collect();
    let err = wu2016::solve(&s.a, &s.b, &s.c, &reference(&t)).unwrap_err();
    let AxbyczError::Degenerate { kind, directions } = &err else {
        panic!("{err}")
    };
    assert_eq!(*kind, Degeneracy::Still(Data::Active));
    assert_gauge(&t, &s, directions);
}

/// Only the first joint of the active arm turns: every A_i is a rotation about one line.
fn about_one_axis(rng: &mut SimRng, t: &Estimate, n: usize, translate: bool) -> Stops {
    let a0 = pose(rng, 0.5);
    let a: Vec<Iso3> = (0..n)
        .map(|_| {
            let turn = UnitQuaternion::from_scaled_axis(Vector3::z() * uniform(rng, -2.0, 2.0));
            let shift = if translate {
                normal3(rng) * 0.3
            } else {
                Vector3::zeros()
            };
            Iso3::from_parts(Translation3::from(shift), turn) * a0
        })
        .collect();
    let c: Vec<Iso3> = (0..n).map(|_| pose(rng, 0.5)).collect();
    let b = a.iter().zip(&c).map(|(a, c)| measure(t, a, c)).collect();
    Stops { a, b, c }
}

#[test]
fn active_rotations_about_one_axis_are_degenerate() {
    let mut rng = stream(2016, "wu2016 one axis");
    let t = truth(&mut rng);
    let s = about_one_axis(&mut rng, &t, 15, true);
    // Also from initial values: the translation along the axis is never determined.
    for start in [Start::ClosedForm, Start::From(t)] {
        let options = Options {
            start,
            reference: Some(t),
            ..Options::default()
        };
        let err = wu2016::solve(&s.a, &s.b, &s.c, &options).unwrap_err();
        let AxbyczError::Degenerate { kind, directions } = &err else {
            panic!("{err}")
        };
        let Degeneracy::SingleAxis { data, axis } = kind else {
            panic!("{kind}")
        };
        assert_eq!(*data, Data::Active);
        assert!((axis[2].abs() - 1.0).abs() < 1e-9, "{axis:?}");
        assert_eq!(directions.len(), 2);
        assert_gauge(&t, &s, directions);
    }
}

/// With the named checks off (`axis_tolerance` 0), the rank test at the solution still finds
/// what A_i all turning about one fixed line leaves free: the rotation about the line and the
/// translation along it, traded between X and Y.
#[test]
fn the_rank_test_at_the_solution_catches_what_the_named_checks_would() {
    let mut rng = stream(2016, "wu2016 screw");
    let t = truth(&mut rng);
    let s = about_one_axis(&mut rng, &t, 15, false);
    let near = moved(
        &t,
        &NullDirection {
            x: Vector6::new(0.01, -0.02, 0.01, 0.001, 0.0, 0.002),
            y: Vector6::new(0.0, 0.01, 0.02, 0.0, 0.003, 0.0),
            z: Vector6::new(0.02, 0.0, -0.01, 0.001, 0.001, 0.0),
        },
        1.0,
    );
    let options = Options {
        start: Start::From(near),
        axis_tolerance: 0.0,
        ..Options::default()
    };
    let err = wu2016::solve(&s.a, &s.b, &s.c, &options).unwrap_err();
    let AxbyczError::Degenerate { kind, directions } = &err else {
        panic!("{err}")
    };
    assert_eq!(*kind, Degeneracy::Undetermined { nullity: 2 }, "{err}");
    assert_eq!(directions.len(), 2);
}

#[test]
fn an_arm_that_only_translates_is_degenerate() {
    let mut rng = stream(2016, "wu2016 translating");
    let t = truth(&mut rng);
    let mut s = generic(&mut rng, &t, 12);
    let r0 = s.c[0].rotation;
    for c in &mut s.c {
        c.rotation = r0;
    }
    s.b =
        s.a.iter()
            .zip(&s.c)
            .map(|(a, c)| measure(&t, a, c))
            .collect();
    let err = wu2016::solve(&s.a, &s.b, &s.c, &reference(&t)).unwrap_err();
    let AxbyczError::Degenerate { kind, directions } = &err else {
        panic!("{err}")
    };
    assert_eq!(*kind, Degeneracy::FixedOrientation(Data::Passive));
    assert_eq!(directions.len(), 6);
    assert_gauge(&t, &s, directions);
}

/// The camera sees the target turn about one of its axes only (the arms move in step).
#[test]
fn camera_measurements_about_one_axis_are_degenerate() {
    let mut rng = stream(2016, "wu2016 camera axis");
    let t = truth(&mut rng);
    let b0 = pose(&mut rng, 0.5);
    let (mut a, mut b, mut c) = (vec![], vec![], vec![]);
    for _ in 0..12 {
        let turn = UnitQuaternion::from_scaled_axis(Vector3::x() * uniform(&mut rng, -1.0, 1.0));
        let bi = b0 * Iso3::from_parts(Translation3::from(normal3(&mut rng) * 0.1), turn);
        let ci = pose(&mut rng, 0.5);
        // A_i = Y·C_i·Z·B_i⁻¹·X⁻¹.
        a.push(t.y * ci * t.z * bi.inverse() * t.x.inverse());
        b.push(bi);
        c.push(ci);
    }
    let s = Stops { a, b, c };
    let err = wu2016::solve(&s.a, &s.b, &s.c, &reference(&t)).unwrap_err();
    let AxbyczError::Degenerate { kind, directions } = &err else {
        panic!("{err}")
    };
    assert!(
        matches!(kind, Degeneracy::SingleAxis { data: Data::Camera, axis } if (axis[0].abs() - 1.0).abs() < 1e-9),
        "{kind}"
    );
    assert_gauge(&t, &s, directions);
}

#[test]
fn bad_input_is_named() {
    let mut rng = stream(2016, "wu2016 input");
    let t = truth(&mut rng);
    let s = generic(&mut rng, &t, 12);
    let o = Options::default();
    let err = wu2016::solve(&s.a[..9], &s.b[..9], &s.c[..9], &o).unwrap_err();
    assert_eq!(
        err,
        AxbyczError::TooFewStops {
            what: "AXB = YCZ",
            needed: 10,
            got: 9
        }
    );
    assert!(matches!(
        wu2016::solve(&s.a, &s.b[..11], &s.c, &o),
        Err(AxbyczError::LengthMismatch {
            a: 12,
            b: 11,
            c: 12
        })
    ));
    let mut b = s.b.clone();
    b[4].translation.vector.y = f64::NAN;
    let err = wu2016::solve(&s.a, &b, &s.c, &o).unwrap_err();
    assert_eq!(
        err,
        AxbyczError::NonFinite {
            data: Data::Camera,
            index: 4
        }
    );
    assert!(
        err.to_string().contains("camera measurement (B) at stop 4"),
        "{err}"
    );
    let mut c = s.c.clone();
    c[7].rotation = UnitQuaternion::new_unchecked(Quaternion::new(1.0, 0.1, 0.0, 0.0));
    let err = wu2016::solve(&s.a, &s.b, &c, &o).unwrap_err();
    assert!(
        matches!(
            err,
            AxbyczError::NotOrthonormal {
                data: Data::Passive,
                index: 7,
                ..
            }
        ),
        "{err}"
    );
    // Three stops suffice for the iteration from given values, two do not.
    let from = Options {
        start: Start::From(t),
        ..o
    };
    assert!(matches!(
        wu2016::solve(&s.a[..2], &s.b[..2], &s.c[..2], &from),
        Err(AxbyczError::TooFewStops { needed: 3, .. })
    ));
}

/// Stops with given camera measurements: `A_i = Y·C_i·Z·B_i⁻¹·X⁻¹` for random `C_i`.
fn from_measurements(rng: &mut SimRng, t: &Estimate, b: Vec<Iso3>) -> Stops {
    let c: Vec<Iso3> = b.iter().map(|_| pose(rng, 0.5)).collect();
    let a = b
        .iter()
        .zip(&c)
        .map(|(b, c)| t.y * c * t.z * b.inverse() * t.x.inverse())
        .collect();
    Stops { a, b, c }
}

/// The remaining named cases: each reported direction is a symmetry of the equations.
#[test]
fn every_named_degeneracy_reports_true_symmetries() {
    let mut rng = stream(2016, "wu2016 named");
    let t = truth(&mut rng);
    let n = 12;
    let turn = |rng: &mut SimRng, axis: Vector3<f64>| {
        UnitQuaternion::from_scaled_axis(axis * uniform(rng, -1.5, 1.5))
    };
    let shift = |rng: &mut SimRng| Translation3::from(normal3(rng) * 0.3);
    // The camera sees the same pose at every stop: the arms move in step.
    let b0 = pose(&mut rng, 0.5);
    let camera_still = from_measurements(&mut rng, &t, vec![b0; n]);
    // The camera sees the target at a fixed orientation, from different positions.
    let b = (0..n)
        .map(|_| Iso3::from_parts(shift(&mut rng), b0.rotation))
        .collect();
    let camera_fixed = from_measurements(&mut rng, &t, b);
    // The passive arm turns about one axis of its base (and translates).
    let mut passive_axis = generic(&mut rng, &t, n);
    let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
    let c0 = passive_axis.c[0];
    passive_axis.c = (0..n)
        .map(|_| Iso3::from_parts(shift(&mut rng), turn(&mut rng, axis)) * c0)
        .collect();
    passive_axis.b = passive_axis
        .a
        .iter()
        .zip(&passive_axis.c)
        .map(|(a, c)| measure(&t, a, c))
        .collect();
    // The active arm keeps its orientation.
    let mut active_fixed = generic(&mut rng, &t, n);
    let r0 = active_fixed.a[0].rotation;
    for a in &mut active_fixed.a {
        a.rotation = r0;
    }
    active_fixed.b = active_fixed
        .a
        .iter()
        .zip(&active_fixed.c)
        .map(|(a, c)| measure(&t, a, c))
        .collect();
    let cases = [
        (camera_still, "Still(Camera)", 6),
        (camera_fixed, "FixedOrientation(Camera)", 6),
        (passive_axis, "SingleAxis { data: Passive", 2),
        (active_fixed, "FixedOrientation(Active)", 6),
    ];
    for (s, name, count) in cases {
        let err = wu2016::solve(&s.a, &s.b, &s.c, &reference(&t)).unwrap_err();
        let AxbyczError::Degenerate { kind, directions } = &err else {
            panic!("{err}")
        };
        assert!(format!("{kind:?}").starts_with(name), "{name}: {kind:?}");
        assert_eq!(directions.len(), count, "{name}");
        assert_gauge(&t, &s, directions);
    }
}

/// Generic stops whose camera measurements carry PnP-like noise (`R·Exp(w)`, `t + n`).
fn noisy(rng: &mut SimRng, t: &Estimate, n: usize, sigma_rot: f64, sigma_pos: f64) -> Stops {
    let mut s = generic(rng, t, n);
    for b in &mut s.b {
        *b = noisy_pose(rng, b, sigma_rot, sigma_pos);
    }
    s
}

/// The engine's view at `e`: the residual rows and one 12×6 Jacobian per stop and block.
fn linearise(r: &AxbyczResiduals, e: &Estimate) -> (Vec<f64>, Vec<Vec<DMatrix<f64>>>) {
    let n = r.stops();
    let mut rows = vec![0.0; ROWS_PER_STOP * n];
    let mut jacobians: Vec<Vec<DMatrix<f64>>> = (0..n)
        .map(|_| vec![DMatrix::zeros(ROWS_PER_STOP, 6); 3])
        .collect();
    r.evaluate(&AxbyczResiduals::blocks(e), &mut rows, Some(&mut jacobians))
        .unwrap();
    (rows, jacobians)
}

/// The rows are (W8) whitened (`F/(√2·σ_rot)`, `e/(ℓ·σ_rot)`), and their analytic Jacobians
/// with respect to the right tangents of X, Y, Z match central differences of the rows
/// through the engine's own SE(3) `⊞`.
#[test]
fn the_engine_residuals_and_their_jacobians_match_the_equations_and_finite_differences() {
    let mut rng = stream(2016, "wu2016 jacobian");
    let t = truth(&mut rng);
    let s = noisy(&mut rng, &t, 5, 1e-2, 3e-3);
    let (sigma, ell) = (2e-3, 0.4);
    let options = Options {
        length_scale: ell,
        sigma_rotation: sigma,
        ..Options::default()
    };
    let residuals = AxbyczResiduals::new(&s.a, &s.b, &s.c, &options).unwrap();
    // Away from the truth, so that every term of the Jacobian matters.
    let at = moved(
        &t,
        &NullDirection {
            x: Vector6::new(0.1, -0.2, 0.05, 0.01, 0.02, -0.03),
            y: Vector6::new(-0.05, 0.1, 0.15, 0.05, -0.04, 0.02),
            z: Vector6::new(0.2, 0.05, -0.1, -0.02, 0.01, 0.03),
        },
        1.0,
    );
    let (rows, jacobians) = linearise(&residuals, &at);
    for i in 0..5 {
        let (ra, rb, rc) = (rot(&s.a[i]), rot(&s.b[i]), rot(&s.c[i]));
        let (rx, ry, rz) = (rot(&at.x), rot(&at.y), rot(&at.z));
        let f = ra * rx * rb - ry * rc * rz;
        let e =
            (s.a[i] * at.x * s.b[i]).translation.vector - (at.y * s.c[i] * at.z).translation.vector;
        let r = &rows[ROWS_PER_STOP * i..ROWS_PER_STOP * (i + 1)];
        for (k, v) in f.iter().enumerate() {
            assert!((r[k] - v / (2f64.sqrt() * sigma)).abs() < 1e-9 * (1.0 + r[k].abs()));
        }
        for k in 0..3 {
            assert!((r[9 + k] - e[k] / (ell * sigma)).abs() < 1e-9 * (1.0 + r[9 + k].abs()));
        }
    }
    let blocks = AxbyczResiduals::blocks(&at);
    let h = 1e-6;
    let shifted = |k: usize, j: usize, by: f64| {
        let mut moved = blocks.clone();
        let mut d = [0.0; 6];
        d[j] = by;
        Se3.plus(&blocks[k].value, &d, &mut moved[k].value);
        let mut r = vec![0.0; rows.len()];
        residuals.evaluate(&moved, &mut r, None).unwrap();
        r
    };
    for k in 0..3 {
        for j in 0..6 {
            let (plus, minus) = (shifted(k, j, h), shifted(k, j, -h));
            for (g, stop) in jacobians.iter().enumerate() {
                for i in 0..ROWS_PER_STOP {
                    let row = ROWS_PER_STOP * g + i;
                    let fd = (plus[row] - minus[row]) / (2.0 * h);
                    let analytic = stop[k][(i, j)];
                    assert!(
                        (fd - analytic).abs() < 1e-6 * (1.0 + fd.abs()),
                        "stop {g}, row {i}, block {k}, coordinate {j}: {analytic} against {fd}"
                    );
                }
            }
        }
    }
}

fn rot(t: &Iso3) -> Matrix3<f64> {
    t.rotation.to_rotation_matrix().into_inner()
}

/// The engine's status and termination pass through unchanged: an iteration limit is
/// `max_iterations`, never `converged`.
#[test]
fn the_engines_status_and_termination_are_reported_as_they_are() {
    let mut rng = stream(2016, "wu2016 status");
    let t = truth(&mut rng);
    let s = generic(&mut rng, &t, 12);
    let off = |p: &Iso3| p * se3::exp(&Vector6::new(0.1, -0.08, 0.05, 0.02, 0.03, -0.01));
    let rough = Estimate {
        x: off(&t.x),
        y: off(&t.y),
        z: off(&t.z),
    };
    let one = Options {
        max_iterations: 1,
        ..Options::default()
    };
    let r = wu2016::refine_from(&s.a, &s.b, &s.c, &rough, &one).unwrap();
    assert_eq!(r.status, Status::MaxIterations, "{:?}", r.termination);
    assert_eq!(r.termination.reason, "max_iterations");
    assert_eq!(r.history.len(), 1);
    assert!(r.final_cost < r.initial_cost);
    let r = wu2016::refine_from(&s.a, &s.b, &s.c, &rough, &Options::default()).unwrap();
    assert_eq!(r.status, Status::Converged);
    assert!(
        [
            "step_in_standard_deviations",
            "gradient",
            "function",
            "parameter",
            "predicted_decrease"
        ]
        .contains(&r.termination.reason.as_str()),
        "{}",
        r.termination
    );
    assert!(r.null_space.is_empty());
    assert_recovers(&r.estimate, &t, 1e-9, 1e-9);
}

/// The largest error of `e` against `reference` in units of the measurement noise:
/// rotation / σ_rot and translation / σ_pos over X, Y, Z.
fn in_sigmas(e: &Estimate, reference: &Estimate, sigma_rot: f64, sigma_pos: f64) -> f64 {
    [(e.x, reference.x), (e.y, reference.y), (e.z, reference.z)]
        .iter()
        .map(|(a, b)| {
            let d = b.inverse() * a;
            f64::max(
                d.rotation.angle() / sigma_rot,
                (a.translation.vector - b.translation.vector).norm() / sigma_pos,
            )
        })
        .fold(0.0, f64::max)
}

/// One stop's measurement 3° and 30 mm off (≈ 60σ and 100σ): the plain least squares is
/// pulled away from the clean solution, a Cauchy loss on the stops' rows keeps close to it,
/// and at its estimate the stop's robust weight is that of an outlier.
#[test]
fn a_robust_loss_down_weights_a_gross_outlier_stop() {
    let (sigma_rot, sigma_pos, n) = (1e-3, 3e-4, 40);
    let mut rng = stream(2016, "wu2016 outlier");
    let t = truth(&mut rng);
    let mut s = noisy(&mut rng, &t, n, sigma_rot, sigma_pos);
    let options = Options {
        length_scale: sigma_pos / sigma_rot,
        sigma_rotation: sigma_rot,
        ..Options::default()
    };
    let clean = wu2016::solve(&s.a, &s.b, &s.c, &options)
        .unwrap()
        .estimate();
    let bad = 7;
    s.b[bad] *= se3::exp(&Vector6::new(0.04, -0.03, 0.02, 0.02, -0.02, 0.01));
    let plain = wu2016::solve(&s.a, &s.b, &s.c, &options).unwrap();
    let cauchy = Options {
        loss: Loss::Cauchy { scale: 3.0 },
        ..options
    };
    let robust = wu2016::solve(&s.a, &s.b, &s.c, &cauchy).unwrap();
    assert_eq!(robust.status, Status::Converged);
    let (off_plain, off_robust) = (
        in_sigmas(&plain.estimate(), &clean, sigma_rot, sigma_pos),
        in_sigmas(&robust.estimate(), &clean, sigma_rot, sigma_pos),
    );
    assert!(
        off_plain > 0.5 && off_robust < 0.2 * off_plain,
        "plain {off_plain:.3}σ, robust {off_robust:.3}σ from the clean estimate"
    );
    let residuals = AxbyczResiduals::new(&s.a, &s.b, &s.c, &cauchy).unwrap();
    let (rows, _) = linearise(&residuals, &robust.estimate());
    let weight = |i: usize| {
        let r = &rows[ROWS_PER_STOP * i..ROWS_PER_STOP * (i + 1)];
        cauchy.loss.evaluate(r.iter().map(|v| v * v).sum()).1
    };
    // (An inlier's 12 rows sum to about χ²(6): Cauchy at 3 gives it a weight near 0.6.)
    let lowest_inlier = (0..n)
        .filter(|i| *i != bad)
        .map(weight)
        .fold(f64::INFINITY, f64::min);
    assert!(
        weight(bad) < 0.01 && weight(bad) < 0.1 * lowest_inlier,
        "outlier {:.2e}, lowest inlier {lowest_inlier:.2e}",
        weight(bad)
    );
}

/// The engine's covariance of X, Y, Z is the spread of the estimate: over 200 noisy data
/// sets on the same stops, each coordinate's RMS error is its predicted σ within 20% (the
/// rotation rows' √2 matters: without it the rotations' σ would be 1/√2 of their spread).
#[test]
fn the_engines_covariance_predicts_the_spread_of_the_estimate() {
    let (sigma_rot, sigma_pos, n, trials) = (1e-3, 3e-4, 30, 200);
    let mut rng = stream(2016, "wu2016 covariance");
    let t = truth(&mut rng);
    let exact = generic(&mut rng, &t, n);
    let options = Options {
        length_scale: sigma_pos / sigma_rot,
        sigma_rotation: sigma_rot,
        ..Options::default()
    };
    let mut squares = [0.0; 18];
    let mut predicted = [0.0; 18];
    for _ in 0..trials {
        let b: Vec<Iso3> = exact
            .b
            .iter()
            .map(|b| noisy_pose(&mut rng, b, sigma_rot, sigma_pos))
            .collect();
        let solution = wu2016::solve(&exact.a, &b, &exact.c, &options).unwrap();
        let covariance = solution.covariance.as_ref().unwrap();
        assert_eq!(covariance.names[0], "X.rot_x");
        assert_eq!(covariance.names[17], "Z.pos_z");
        let e = solution.estimate();
        for (k, (est, tru)) in [(e.x, t.x), (e.y, t.y), (e.z, t.z)].iter().enumerate() {
            let d = se3::log(&(tru.inverse() * est));
            for i in 0..6 {
                squares[6 * k + i] += d[i] * d[i] / trials as f64;
            }
        }
        for (p, s) in predicted.iter_mut().zip(covariance.sigma()) {
            *p += s / trials as f64;
        }
    }
    for i in 0..18 {
        let ratio = squares[i].sqrt() / predicted[i];
        assert!(
            (0.8..1.2).contains(&ratio),
            "coordinate {i}: RMS error {:.3e} against σ {:.3e}",
            squares[i].sqrt(),
            predicted[i]
        );
    }
}
