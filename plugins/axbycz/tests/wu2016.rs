//! The AXB = YCZ maths on synthetic stops: exact recovery, noise, degenerate data.

use armcal_axbycz::wu2016::{
    self, AxbyczError, Data, Degeneracy, Estimate, Lifting, NullDirection, Options, Start,
};
use armcal_geometry::{Iso3, Vector3, Vector6, se3};
use armcal_problem::Status;
use armcal_sim::{SimRng, noisy_pose, normal3, stream, uniform};
use nalgebra::{Quaternion, Translation3, UnitQuaternion};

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
        assert!(solution.final_cost < 1e-20, "{}", solution.final_cost);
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
