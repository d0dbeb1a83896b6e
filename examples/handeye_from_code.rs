//! Hand-eye calibration from poses a program already has: no scenario file, no CSV.
//!
//! A robot (the paper's first arm, from `armcal::kinematics::testing`) carries a camera that
//! looks at a checkerboard held still. At each stop the program knows the flange pose
//! (`T_base_gripper`, from the controller) and the board's pose in the camera
//! (`T_camera_target`, from PnP); here both come from a known truth with a little noise.
//! `armcal::handeye::judgement::calibrate` solves A·X = Y·B, judges the answer against every
//! other method on the same data, and says whether it can be trusted.
//!
//! Run with `cargo run --example handeye_from_code`.

use armcal::geometry::{Iso3, se3};
use armcal::handeye::judgement::{self, Method, Problem, Settings};
use nalgebra::{Translation3, UnitQuaternion, Vector6};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let robot = armcal::kinematics::testing::reinovo_table1();
    // The truth this program pretends not to know: the camera on the flange (X) and the board
    // in the robot's base (Y).
    let x = Iso3::from_parts(
        Translation3::new(-0.06, 0.06, 0.026),
        UnitQuaternion::from_euler_angles(0.01, -0.02, 0.03),
    );
    let y = robot.forward(&[0.2, 0.3, 0.4, 0.1, 0.6, 0.0])?
        * Iso3::from_parts(
            Translation3::new(0.0, 0.0, 0.45),
            UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
        )
        * x;
    // 25 stops around one configuration; a deterministic wobble of every joint.
    let (mut flange, mut board) = (Vec::new(), Vec::new());
    for i in 0..25 {
        let t = f64::from(i);
        let q: Vec<f64> = (0..6)
            .map(|j| [0.2, 0.3, 0.4, 0.1, 0.6, 0.0][j] + 0.25 * (0.7 * t + j as f64).sin())
            .collect();
        let a = robot.forward(&q)?;
        // PnP noise of about 0.05° and 0.3 mm per axis.
        let noise = Vector6::new(
            8e-4 * (1.3 * t).sin(),
            8e-4 * (2.1 * t).cos(),
            8e-4 * (0.9 * t).sin(),
            3e-4 * (1.7 * t).cos(),
            3e-4 * (2.9 * t).sin(),
            3e-4 * (0.5 * t).cos(),
        );
        // A·X·B = Y: the board in the camera is B = (A·X)⁻¹·Y.
        board.push((a * x).inverse() * y * se3::exp(&noise));
        flange.push(a);
    }
    let settings = Settings {
        method: Some(Method::Lm),
        ..Settings::new(Problem::Axyb)
    };
    let result = judgement::calibrate(&flange, &board, &settings)?;
    println!("status: {:?}", result.status());
    for (child, parent, t) in &result.transforms {
        let p = t.translation.vector * 1e3;
        println!(
            "{parent}_from_{child}: xyz = [{:.2}, {:.2}, {:.2}] mm",
            p.x, p.y, p.z
        );
    }
    let camera = result
        .transforms
        .iter()
        .find(|(child, _, _)| *child == "camera")
        .map(|(_, _, t)| *t)
        .ok_or("no camera transform")?;
    let error = se3::minus(&camera, &x);
    println!(
        "camera error against the truth: {:.3} mm, {:.4}°",
        error.fixed_rows::<3>(3).norm() * 1e3,
        error.fixed_rows::<3>(0).norm().to_degrees()
    );
    // The noise is 0.3 mm and 0.05° per stop, the motions small (±0.25 rad per joint): the
    // estimate is within a few times that (this run: 0.30 mm, 0.036°).
    let (error_mm, error_deg) = (
        error.fixed_rows::<3>(3).norm() * 1e3,
        error.fixed_rows::<3>(0).norm().to_degrees(),
    );
    if result.status() != armcal::problem::Status::Converged || error_mm > 1.0 || error_deg > 0.1 {
        return Err(format!("unexpected answer: {:?}", result.status()).into());
    }
    Ok(())
}

#[test]
fn runs_and_checks_its_answer() {
    main().unwrap();
}
