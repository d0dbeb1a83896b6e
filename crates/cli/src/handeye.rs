//! `armcal handeye`: closed-form hand-eye calibration from plain pose pairs.

use std::path::Path;

use anyhow::{Result, bail};
use armcal_geometry::{Iso3, pose};
use armcal_handeye::{axxb, axyb};
use armcal_problem::{LengthUnit, Units};
use serde_json::{Value, json};

/// The problem the pose pairs pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Problem {
    /// A·X = X·B: the camera in the gripper (or in the base, with --eye-to-hand).
    Axxb,
    /// A·X = Y·B: the camera in the gripper and the target in the base (or swapped).
    Axyb,
}

/// The closed-form method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Tsai & Lenz 1989 (axxb).
    Tsai,
    /// Park & Martin 1994 (axxb).
    Park,
    /// Daniilidis 1999, dual quaternions (axxb).
    Daniilidis,
    /// Shah 2013, Kronecker product (axyb).
    Shah,
}

impl Method {
    fn name(self) -> &'static str {
        match self {
            Method::Tsai => "tsai",
            Method::Park => "park",
            Method::Daniilidis => "daniilidis",
            Method::Shah => "shah",
        }
    }
}

/// The outcome: each estimated transform with its parent, and how well the loop closes.
pub struct HandEye {
    pub problem: Problem,
    pub method: Method,
    pub poses: usize,
    /// `(child, parent, parent_from_child)`.
    pub transforms: Vec<(&'static str, &'static str, Iso3)>,
    /// RMS over the stops (or motions) of the loop's rotation (deg) and translation (mm) misfit.
    pub rms_rot_deg: f64,
    pub rms_pos_mm: f64,
}

pub fn run(
    file: &Path,
    problem: Problem,
    method: Option<Method>,
    eye_to_hand: bool,
) -> Result<HandEye> {
    let pairs = armcal_scenario::read_pose_pairs(file)?;
    let method = method.unwrap_or(match problem {
        Problem::Axxb => Method::Park,
        Problem::Axyb => Method::Shah,
    });
    // Eye-to-hand: the same equations with the robot poses inverted (T_gripper_base).
    let robot: Vec<Iso3> = pairs
        .iter()
        .map(|p| {
            if eye_to_hand {
                p.robot.inverse()
            } else {
                p.robot
            }
        })
        .collect();
    let camera: Vec<Iso3> = pairs.iter().map(|p| p.camera).collect();
    let (camera_parent, other, other_parent) = if eye_to_hand {
        ("base", "target", "gripper")
    } else {
        ("gripper", "target", "base")
    };
    let context = |e: armcal_handeye::HandEyeError| anyhow::anyhow!("{}: {e}", file.display());
    let (transforms, misfit) = match (problem, method) {
        (Problem::Axxb, Method::Tsai | Method::Park | Method::Daniilidis) => {
            let solve = match method {
                Method::Tsai => axxb::tsai,
                Method::Park => axxb::park,
                _ => axxb::daniilidis,
            };
            let x = solve(&robot, &camera).map_err(context)?;
            let misfit: Vec<(Iso3, Iso3)> = axxb::motions(&robot, &camera)
                .into_iter()
                .map(|(a, b)| (a * x, x * b))
                .collect();
            (vec![("camera", camera_parent, x)], misfit)
        }
        (Problem::Axyb, Method::Shah) => {
            // A·X·B = Y, i.e. A·X = Y·B⁻¹.
            let b_inv: Vec<Iso3> = camera.iter().map(|b| b.inverse()).collect();
            let (x, y) = axyb::shah(&robot, &b_inv).map_err(context)?;
            let misfit = robot
                .iter()
                .zip(&b_inv)
                .map(|(a, b)| (a * x, y * b))
                .collect();
            (
                vec![("camera", camera_parent, x), (other, other_parent, y)],
                misfit,
            )
        }
        (p, m) => bail!(
            "method `{}` does not solve {p:?}; use tsai, park or daniilidis for axxb, shah for axyb",
            m.name()
        ),
    };
    let n = misfit.len().max(1) as f64;
    let rms_rot_deg = (misfit
        .iter()
        .map(|(l, r)| (l.rotation.inverse() * r.rotation).angle().powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
        .to_degrees();
    let rms_pos_mm = (misfit
        .iter()
        .map(|(l, r)| (l.translation.vector - r.translation.vector).norm_squared())
        .sum::<f64>()
        / n)
        .sqrt()
        * 1e3;
    Ok(HandEye {
        problem,
        method,
        poses: pairs.len(),
        transforms,
        rms_rot_deg,
        rms_pos_mm,
    })
}

pub fn print(r: &HandEye) {
    println!(
        "{:?} by {} from {} poses",
        r.problem,
        r.method.name(),
        r.poses
    );
    for (child, parent, t) in &r.transforms {
        let p = t.translation.vector * 1e3;
        let [roll, pitch, yaw] = pose::rpy(t);
        println!(
            "  {parent}_from_{child}: xyz = [{:.3}, {:.3}, {:.3}] mm, rpy = [{:.4}, {:.4}, {:.4}] deg",
            p.x,
            p.y,
            p.z,
            roll.to_degrees(),
            pitch.to_degrees(),
            yaw.to_degrees()
        );
    }
    println!(
        "  loop misfit (RMS): {:.4} deg, {:.3} mm",
        r.rms_rot_deg, r.rms_pos_mm
    );
}

/// The same shape as `armcal calibrate`'s JSON: `transforms.<frame> = { parent, matrix }`.
pub fn to_json(r: &HandEye) -> Value {
    let units = Units {
        length: LengthUnit::Mm,
        ..Units::default()
    };
    let transforms: serde_json::Map<String, Value> = r
        .transforms
        .iter()
        .map(|(child, parent, t)| {
            (
                child.to_string(),
                armcal_scenario::transform_json(t, parent, &units),
            )
        })
        .collect();
    json!({
        "solver": r.method.name(),
        "problem": format!("{:?}", r.problem).to_lowercase(),
        "converged": true,
        "poses": r.poses,
        "units": { "length": "mm" },
        "transforms": transforms,
        "misfit": { "rot_deg_rms": r.rms_rot_deg, "pos_mm_rms": r.rms_pos_mm },
    })
}
