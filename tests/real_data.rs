//! The real-data regression suite: calibrations of data recorded on real robots, vendored under
//! `tests/data/real/<name>/` with their `SOURCE.txt` (repository, commit, licence, format) and
//! checked against the source's own result or against figures recorded here
//! (`docs/real-data.md` lists the data sets and the figures).
//!
//! - `camodocal-arm-marker`: AX = XB, an arm carrying an AR marker seen by a fixed camera,
//!   against CamOdoCal's solved transform ([`camodocal_arm_marker_agrees_with_camodocal`]).
//! - `raghavvs-dualarm-abb`: AXB = YCZ, two ABB arms and a ChArUco board
//!   ([`abb_dual_arm_axbycz_misfit_and_transforms`], [`abb_dual_arm_frame_convention`]).
//! - `moveit-pose-samples` (AX = XB eye-to-hand) is vendored once, as
//!   `scenarios/data/moveit_eye_to_hand.csv` (its `.SOURCE.txt` beside it), and checked by
//!   `crates/cli/tests/handeye.rs::moveit_real_data_eye_to_hand_matches_its_reference`: every
//!   method against the camera pose of MoveIt's own test, within its 1%.
//!
//! The files are read from the repository, never from outside it.

use std::path::PathBuf;

use armcal::axbycz::triples::{self, Method as TripleMethod, Settings as TripleSettings};
use armcal::geometry::{Iso3, Matrix4, Vector6, se3};
use armcal::handeye::judgement::{self, MISFIT_FACTOR, Method, Problem, Settings};
use armcal::handeye::pose_from_matrix;

fn data(name: &str, file: &str) -> PathBuf {
    super::common::root()
        .join("tests/data/real")
        .join(name)
        .join(file)
}

/// The matrices of an OpenCV FileStorage YAML file, by name: each `NAME: !!opencv-matrix`
/// node's `data: [ … ]` (row-major). The file starts with `%YAML:1.0`, which is not a valid
/// YAML directive (YAML wants `%YAML 1.1`), and tags nodes `!!opencv-matrix`; this reads the
/// subset OpenCV writes instead of rewriting the file for a YAML crate.
fn opencv_matrices(text: &str) -> Vec<(String, Matrix4<f64>)> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(tag) = rest.find("!!opencv-matrix") {
        let name = rest[..tag]
            .rsplit('\n')
            .next()
            .unwrap()
            .trim()
            .trim_end_matches(':')
            .to_string();
        let body = &rest[tag..];
        let rows: usize = field(body, "rows:").parse().unwrap();
        let cols: usize = field(body, "cols:").parse().unwrap();
        assert_eq!((rows, cols), (4, 4), "{name}: a 4×4 transform");
        let open = body.find("data:").unwrap();
        let open = open + body[open..].find('[').unwrap() + 1;
        let close = open + body[open..].find(']').unwrap();
        let values: Vec<f64> = body[open..close]
            .split(',')
            .map(|v| v.trim().parse().unwrap())
            .collect();
        assert_eq!(values.len(), 16, "{name}");
        out.push((name, Matrix4::from_row_slice(&values)));
        rest = &body[close..];
    }
    out
}

fn field<'a>(body: &'a str, key: &str) -> &'a str {
    let at = body.find(key).unwrap() + key.len();
    body[at..].lines().next().unwrap().trim()
}

fn matrix_named(all: &[(String, Matrix4<f64>)], name: &str) -> Matrix4<f64> {
    all.iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no matrix {name}"))
        .1
}

/// A file of consecutive 4×4 matrices, whitespace separated, one per four rows (metres).
fn stacked_matrices(path: &PathBuf) -> Vec<Iso3> {
    let values: Vec<f64> = std::fs::read_to_string(path)
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(values.len() % 16, 0, "{}", path.display());
    values
        .chunks(16)
        .enumerate()
        .map(|(i, m)| pose_from_matrix(&Matrix4::from_row_slice(m), i).unwrap())
        .collect()
}

/// `Log(reference⁻¹·estimate)`: the right-perturbation difference `[θ; ρ]` in the
/// reference's own frame, the frame of the covariance's coordinates.
fn difference(reference: &Iso3, estimate: &Iso3) -> Vector6<f64> {
    se3::log(&(reference.inverse() * estimate))
}

/// CamOdoCal's 42 pairs: `T1_i = base_link → ee_link` (robot), `T2_i = camera → ar_marker_0`
/// (the marker on the arm tip, the camera fixed). In armcal's eye-in-hand form
/// `A_i·X·B_i = Y` with `A_i = T1_i`, `B_i = T2_i⁻¹` (marker → camera) the hand-eye
/// transform is `X = ee_from_marker`, CamOdoCal's `ArmTipToMarkerTagTransform`, and
/// `Y = base_from_camera`.
fn camodocal() -> (Vec<Iso3>, Vec<Iso3>, Iso3) {
    let dir = "camodocal-arm-marker";
    let text = std::fs::read_to_string(data(dir, "TransformPairsInput.yml")).unwrap();
    let count: usize = field(&text, "frameCount:").parse().unwrap();
    let all = opencv_matrices(&text);
    assert_eq!(all.len(), 2 * count);
    let pose = |name: String, i: usize| pose_from_matrix(&matrix_named(&all, &name), i).unwrap();
    let robot = (0..count).map(|i| pose(format!("T1_{i}"), i)).collect();
    let camera = (0..count)
        .map(|i| pose(format!("T2_{i}"), i).inverse())
        .collect();
    let reference =
        opencv_matrices(&std::fs::read_to_string(data(dir, "CalibratedTransform.yml")).unwrap());
    let x = pose_from_matrix(&matrix_named(&reference, "ArmTipToMarkerTagTransform"), 0).unwrap();
    (robot, camera, x)
}

/// The loop misfit of `A_i·X` against `Y·B_i⁻¹` (RMS angle in degrees, RMS distance of the
/// marker's origin in mm, as `armcal handeye` reports it for AX = YB) with `Y` the chordal
/// mean of the loops `A_i·X·B_i`, the best `Y` for `X` to first order.
fn axyb_misfit(robot: &[Iso3], camera: &[Iso3], x: &Iso3) -> (f64, f64) {
    let y = armcal::handeye::ml::target_from(robot, camera, x).unwrap();
    let (mut rot, mut pos) = (0.0, 0.0);
    for (a, b) in robot.iter().zip(camera) {
        let (left, right) = (a * x, y * b.inverse());
        rot += left.rotation.angle_to(&right.rotation).powi(2);
        pos += (left.translation.vector - right.translation.vector).norm_squared();
    }
    let n = robot.len() as f64;
    ((rot / n).sqrt().to_degrees(), (pos / n).sqrt() * 1e3)
}

/// CamOdoCal's solution of its own example (Daniilidis' dual quaternions refined by Ceres)
/// against ours, by every AX = XB method and the maximum likelihood (`lm`).
///
/// The reference is another estimator on the same 42 pairs, not the truth. Two estimators
/// whose errors are each within their standard deviation σ differ by at most about `√2·σ`
/// per coordinate (less, as both see the same noise); the test allows `3√2·σ_k` on each
/// coordinate `k` of `Log(X_lm⁻¹·X)` (rotation rad, translation m, in the marker's frame),
/// with σ `lm`'s standard deviation of X at the noise levels it estimates from these data's
/// misfit (about 4° per stop: an AR marker). That holds between our methods. CamOdoCal's
/// transform does not meet it: it is 8.5° and 21.7 mm from ours, about 11σ, and it fits the
/// data worse. With its best `Y` its loop misfit is 5.46° / 21.2 mm against our 4.0° / 6.3 mm,
/// above the 2× by which `armcal handeye` judges an estimate `inconsistent` in translation
/// (`MISFIT_FACTOR`); on CamOdoCal's own motions (each stop against the first) it is 5.78° /
/// 20.6 mm against 4.73° / 6.8 mm. So the test asserts what the data show: our methods agree
/// within 3√2σ, each fits better than CamOdoCal's transform in rotation and by more than 2× in
/// translation, and CamOdoCal's transform stays where it was recorded relative to ours (within
/// 3√2σ of the recorded 8.5° / 21.7 mm). A wrong reading of the pairs fails: inverting one
/// of the two streams fits no better than 28.7° / 170 mm
/// (`tests/data/real/camodocal-arm-marker/README.md`).
#[test]
fn camodocal_arm_marker_against_camodocal() {
    let (robot, camera, reference) = camodocal();
    assert_eq!(robot.len(), 42);
    let settings = |method| Settings {
        method: Some(method),
        ..Settings::new(Problem::Axxb)
    };
    let lm = judgement::calibrate(&robot, &camera, &settings(Method::Lm)).unwrap();
    let x_lm = lm.transforms[0].2;
    let sigma = lm.ml.as_ref().unwrap().sigma_x();
    let bound = sigma * 3.0 * std::f64::consts::SQRT_2;
    let theirs = axyb_misfit(&robot, &camera, &reference);
    for method in [Method::Lm, Method::Park, Method::Daniilidis, Method::Tsai] {
        let r = judgement::calibrate(&robot, &camera, &settings(method)).unwrap();
        assert_eq!(
            r.status(),
            armcal::problem::Status::Converged,
            "{}: {}",
            method.name(),
            r.summary().1
        );
        let (child, parent, x) = r.transforms[0];
        assert_eq!((child, parent), ("camera", "gripper"));
        let d = difference(&x_lm, &x);
        for k in 0..6 {
            assert!(
                d[k].abs() <= bound[k],
                "{}: coordinate {k} of Log(X_lm⁻¹·X) is {:.5}, beyond 3√2σ = {:.5}",
                method.name(),
                d[k],
                bound[k]
            );
        }
        let ours = axyb_misfit(&robot, &camera, &x);
        assert!(
            ours.0 < theirs.0 && MISFIT_FACTOR * ours.1 < theirs.1,
            "{}: loop misfit {ours:?} (deg, mm) against CamOdoCal's {theirs:?}",
            method.name()
        );
    }
    let d = difference(&x_lm, &reference);
    let (rot, pos) = (d.fixed_rows::<3>(0).norm(), d.fixed_rows::<3>(3).norm());
    let (rot_bound, pos_bound) = (
        bound.fixed_rows::<3>(0).norm(),
        bound.fixed_rows::<3>(3).norm(),
    );
    assert!(
        (rot - 8.5f64.to_radians()).abs() <= rot_bound && (pos - 0.0217).abs() <= pos_bound,
        "CamOdoCal's transform is {:.2}° and {:.2} mm from ours (recorded 8.5°, 21.7 mm; bounds {:.2}°, {:.2} mm)",
        rot.to_degrees(),
        pos * 1e3,
        rot_bound.to_degrees(),
        pos_bound * 1e3
    );
}

/// The ABB cell's 131 stops `(A, B, C)` in the source's assignment `A = r1_tf`,
/// `B = c2b_tf`, `C = r2_tf` (`scripts/mainRealData.cpp`), which the library's convention
/// takes as they are (`A = active.base_from_active.flange`, `B = camera_from_target`,
/// `C = passive.base_from_passive.flange`); why this one: the README of the folder and
/// [`abb_dual_arm_frame_convention`].
fn abb() -> (Vec<Iso3>, Vec<Iso3>, Vec<Iso3>) {
    let dir = "raghavvs-dualarm-abb";
    (
        stacked_matrices(&data(dir, "r1_tf.txt")),
        stacked_matrices(&data(dir, "c2b_tf.txt")),
        stacked_matrices(&data(dir, "r2_tf.txt")),
    )
}

/// The first 65 stops hold `r2` still while `r1` moves; the last 65 hold `r1` still while
/// `r2` moves (stop 65 moves neither arm).
const ABB_R2_STILL: std::ops::Range<usize> = 0..65;
const ABB_R1_STILL: std::ops::Range<usize> = 66..131;

/// No measurement noise of an industrial arm and a ChArUco board comes near 5° per stop (the
/// MoveIt and CamOdoCal sets fit to 0.05–4°): a loop misfit above it is a model that does
/// not hold, below it one that may.
const PLAUSIBLE_DEG: f64 = 5.0;

fn inverted(v: &[Iso3]) -> Vec<Iso3> {
    v.iter().map(|t| t.inverse()).collect()
}

/// Which file is `A`, `B`, `C`, and inverted or not. Every one of the 16 assignments (each of
/// the three files as given or inverted, `r1` or `r2` as the camera's arm) leaves a loop
/// misfit far beyond measurement noise after `lm` (recorded: 31.9–45.5° RMS, 127–224 mm), so
/// the data as published do not satisfy AXB = YCZ in any reading. The arranged halves say
/// why: with `r2` still, `r1` and the camera satisfy `A·X·B = const` (hand-eye AX = YB, the
/// first stream `r1` as given and the camera as given; inverting one of them breaks it)
/// within a plausible misfit; with `r1` still, `r2` and the camera satisfy it in no reading
/// (the rotation of `r2` between two stops is larger than the camera's in 84% of the pairs:
/// something between `r2`'s flange and the board or camera moves, or `r2_tf` is another
/// frame). The source's assignment gives the lowest translation misfit of the 16.
#[test]
fn abb_dual_arm_frame_convention() {
    let (r1, c2b, r2) = abb();
    let settings = TripleSettings {
        method: TripleMethod::Lm,
        ..TripleSettings::default()
    };
    let (mut source, mut mirror) = (None, None);
    let mut lowest_other_pos = f64::INFINITY;
    for swap in [false, true] {
        for mask in 0..8 {
            let (p, q) = if swap { (&r2, &r1) } else { (&r1, &r2) };
            let pick = |v: &[Iso3], bit: usize| {
                if mask & bit != 0 {
                    inverted(v)
                } else {
                    v.to_vec()
                }
            };
            let (a, b, c) = (pick(p, 1), pick(&c2b, 2), pick(q, 4));
            let r = triples::calibrate(&a, &b, &c, &settings).unwrap();
            assert!(
                r.misfit.rot_deg_rms > PLAUSIBLE_DEG,
                "swap {swap}, inverted {mask:03b}: {:?}",
                r.misfit
            );
            match (swap, mask) {
                (false, 0) => source = Some(r.misfit),
                (true, 0b101) => mirror = Some(r.misfit),
                _ => lowest_other_pos = lowest_other_pos.min(r.misfit.pos_mm_rms),
            }
        }
    }
    let (source, mirror) = (source.unwrap(), mirror.unwrap());
    // The camera on r2 with both arms' poses inverted fits as well (within 0.1%): the data
    // cannot tell which arm carries the camera, so the source's reading is kept.
    assert!(
        (mirror.rot_deg_rms / source.rot_deg_rms - 1.0).abs() < 1e-3
            && (mirror.pos_mm_rms / source.pos_mm_rms - 1.0).abs() < 1e-3,
        "{source:?} against {mirror:?}"
    );
    assert!(
        source.pos_mm_rms < 0.9 * lowest_other_pos,
        "{source:?} against {lowest_other_pos} mm"
    );

    let half = |v: &[Iso3], range: std::ops::Range<usize>| v[range].to_vec();
    let axyb = |robot: Vec<Iso3>, camera: Vec<Iso3>| {
        let s = Settings {
            method: Some(Method::Lm),
            ..Settings::new(Problem::Axyb)
        };
        let r = judgement::calibrate(&robot, &camera, &s).unwrap();
        (r.rms_rot_deg, r.rms_pos_mm)
    };
    // r2 still: r1·X·c2b = const (the camera on r1, or, inverting both, the board on r1).
    let moving = half(&r1, ABB_R2_STILL);
    let camera = half(&c2b, ABB_R2_STILL);
    let fit = axyb(moving.clone(), camera.clone());
    assert!(fit.0 < PLAUSIBLE_DEG, "r1 as given, c2b as given: {fit:?}");
    let fit = axyb(inverted(&moving), inverted(&camera));
    assert!(fit.0 < PLAUSIBLE_DEG, "both inverted: {fit:?}");
    // The poses as given, or inverted.
    let read = |poses: &[Iso3], invert: bool| {
        if invert {
            inverted(poses)
        } else {
            poses.to_vec()
        }
    };
    for (ia, ib) in [(false, true), (true, false)] {
        let fit = axyb(read(&moving, ia), read(&camera, ib));
        assert!(fit.0 > PLAUSIBLE_DEG, "one inverted ({ia}, {ib}): {fit:?}");
    }
    // r1 still: r2 and the camera agree in no reading.
    let moving = half(&r2, ABB_R1_STILL);
    let camera = half(&c2b, ABB_R1_STILL);
    for (ia, ib) in [(false, false), (false, true), (true, false), (true, true)] {
        let fit = axyb(read(&moving, ia), read(&camera, ib));
        assert!(fit.0 > PLAUSIBLE_DEG, "r2 half ({ia}, {ib}): {fit:?}");
    }
    // The rotation between two stops, r2's against the camera's.
    let (mut larger, mut pairs) = (0, 0);
    for i in ABB_R1_STILL {
        for j in (i + 1)..ABB_R1_STILL.end {
            let arm = r2[i].rotation.angle_to(&r2[j].rotation);
            let cam = c2b[i].rotation.angle_to(&c2b[j].rotation);
            if arm > 5f64.to_radians() {
                pairs += 1;
                larger += usize::from(arm > cam);
            }
        }
    }
    // Rigidly mounted, both turn by the same angle up to noise: larger in about half the
    // pairs. Recorded: 1594 of 1908 (84%).
    assert!(larger * 4 > pairs * 3, "{larger} of {pairs}");
}

/// The calibration of the ABB cell in the source's assignment, by `lm` (noise levels
/// estimated) and by `wu2016` (the stated default noise, 0.05° and 0.3 mm).
///
/// The data do not satisfy AXB = YCZ ([`abb_dual_arm_frame_convention`]), so this is a
/// regression of what the solvers do with them, not a calibration to use:
/// - the loop misfit from the closed-form start, 60.22° / 221.8 mm RMS, and after `lm`,
///   36.91° / 126.75 mm (recorded). Within 1%: moving the estimate by one of its standard
///   deviations changes an RMS over 131 stops by far less (second order), so a change of 1%
///   is a different minimum. After must be below before in both.
/// - `lm`'s engine converges at the noise it estimates, 21.6° and 74 mm per axis (χ² by
///   construction), a noise beyond any cell (`triples::PLAUSIBLE_NOISE`, 2° and 20 mm), so
///   its status is `inconsistent` and the verdict says why; `wu2016` at the stated noise is not
///   `converged` (χ² ≈ 8·10⁷ over 768 degrees of freedom; the engine ends at its 100
///   iterations).
/// - `lm`'s X, Y, Z against recorded values (`Log` of each, `[θ; ρ]`), each coordinate within
///   3 of `lm`'s own standard deviations (1.2–3.0° and 12–51 mm at that noise): a different
///   minimum or a broken solver moves them by more.
#[test]
fn abb_dual_arm_axbycz_misfit_and_transforms() {
    let (a, b, c) = abb();
    let run = |method| {
        let settings = TripleSettings {
            method,
            ..TripleSettings::default()
        };
        triples::calibrate(&a, &b, &c, &settings).unwrap()
    };
    let lm = run(TripleMethod::Lm);
    let close = |v: f64, recorded: f64| (v / recorded - 1.0).abs() < 0.01;
    let (start, end) = (lm.misfit_start, lm.misfit);
    assert!(
        close(start.rot_deg_rms, 60.22) && close(start.pos_mm_rms, 221.8),
        "{start:?}"
    );
    assert!(
        close(end.rot_deg_rms, 36.91) && close(end.pos_mm_rms, 126.75),
        "{end:?}"
    );
    assert!(end.rot_deg_rms < start.rot_deg_rms && end.pos_mm_rms < start.pos_mm_rms);
    // The engine converges, but only at a noise no cell has: inconsistent, and said.
    assert_eq!(
        lm.run().unwrap().solution.status,
        armcal::problem::Status::Converged
    );
    assert_eq!(
        lm.status(),
        armcal::problem::Status::Inconsistent,
        "{}",
        lm.summary().1
    );
    let noise = lm.run().unwrap().noise;
    assert!(noise.estimated && noise.rotation.to_degrees() > PLAUSIBLE_DEG);
    assert!(lm.implausible_noise().is_some());
    let (kind, summary) = lm.summary();
    assert_eq!(kind, "inconsistent_data", "{summary}");
    assert!(
        summary.contains("beyond what a robot cell produces"),
        "{summary}"
    );

    let wu = run(TripleMethod::Wu2016);
    assert_ne!(
        wu.status(),
        armcal::problem::Status::Converged,
        "{}",
        wu.summary().1
    );
    assert!(!wu.run().unwrap().consistency.consistent);

    let recorded = [
        (
            "X",
            lm.estimate.x,
            [2.17925, -2.16451, -0.03290, -0.02003, -0.06039, -0.17052],
        ),
        (
            "Y",
            lm.estimate.y,
            [-0.03654, -0.15598, -0.18867, 1.00429, 0.01579, 0.11668],
        ),
        (
            "Z",
            lm.estimate.z,
            [-1.87714, -0.23128, 2.40879, 0.29832, -0.18354, 0.07590],
        ),
    ];
    let sd = lm.run().unwrap().standard_deviations().unwrap();
    for ((name, estimate, log), sigma) in recorded.iter().zip(sd) {
        let d = difference(&se3::exp(&Vector6::from_column_slice(log)), estimate);
        for k in 0..6 {
            assert!(
                d[k].abs() <= 3.0 * sigma[k],
                "{name} coordinate {k}: {:.5} from the recorded value, 3σ = {:.5}",
                d[k],
                3.0 * sigma[k]
            );
        }
    }
}

/// The committed `abb_triples.csv` (the CLI's input) is the three published files in the
/// source's assignment, to the rounding of its digits (1 nm, 1e-12 per quaternion component).
#[test]
fn abb_triples_csv_is_the_published_files() {
    let (a, b, c) = abb();
    let stops =
        armcal::scenario::read_pose_triples(&data("raghavvs-dualarm-abb", "abb_triples.csv"))
            .unwrap();
    assert_eq!(stops.len(), a.len());
    for (i, s) in stops.iter().enumerate() {
        for (read, published) in [(s.active, a[i]), (s.camera, b[i]), (s.passive, c[i])] {
            let d = difference(&published, &read);
            assert!(d.norm() < 1e-8, "stop {i}: {d:?}");
        }
    }
}
