//! `armcal handeye`: hand-eye calibration from plain pose pairs, by a closed form or by
//! maximum likelihood over both pose streams (`--method lm`).

use std::path::Path;

use anyhow::{Result, bail};
use armcal_geometry::{Iso3, pose};
use armcal_handeye::{axxb, axyb, ml};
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

/// The method.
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
    /// Li, Wang & Wu 2010, Kronecker product with the translations (axyb).
    Li,
    /// Maximum likelihood over both noisy pose streams, noise levels estimated (axxb, axyb).
    Lm,
}

impl Method {
    fn name(self) -> &'static str {
        match self {
            Method::Tsai => "tsai",
            Method::Park => "park",
            Method::Daniilidis => "daniilidis",
            Method::Shah => "shah",
            Method::Li => "li",
            Method::Lm => "lm",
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
    /// The maximum-likelihood report (`--method lm`).
    pub ml: Option<ml::MlReport>,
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
    let motion_misfit = |x: &Iso3| -> Vec<(Iso3, Iso3)> {
        axxb::motions(&robot, &camera)
            .into_iter()
            .map(|(a, b)| (a * x, x * b))
            .collect()
    };
    let mut report = None;
    let (transforms, misfit) = match (problem, method) {
        (Problem::Axxb, Method::Tsai | Method::Park | Method::Daniilidis) => {
            let solve = match method {
                Method::Tsai => axxb::tsai,
                Method::Park => axxb::park,
                _ => axxb::daniilidis,
            };
            let x = solve(&robot, &camera).map_err(context)?;
            (vec![("camera", camera_parent, x)], motion_misfit(&x))
        }
        (_, Method::Lm) => {
            // Eye-to-hand inverts the robot poses, which moves their noise to the left.
            let options = ml::Options {
                robot_side: if eye_to_hand {
                    ml::Side::Left
                } else {
                    ml::Side::Right
                },
                ..ml::Options::default()
            };
            let r = match problem {
                Problem::Axxb => ml::axxb(&robot, &camera, &options),
                Problem::Axyb => ml::axyb(&robot, &camera, &options),
            }
            .map_err(context)?;
            let (x, y) = (r.x, r.y);
            report = Some(r);
            match problem {
                // Y is a nuisance unknown of AX = XB: reported in the lm block only.
                Problem::Axxb => (vec![("camera", camera_parent, x)], motion_misfit(&x)),
                Problem::Axyb => (
                    vec![("camera", camera_parent, x), (other, other_parent, y)],
                    robot
                        .iter()
                        .zip(&camera)
                        .map(|(a, b)| (a * x, y * b.inverse()))
                        .collect(),
                ),
            }
        }
        (Problem::Axyb, Method::Shah | Method::Li) => {
            // A·X·B = Y, i.e. A·X = Y·B⁻¹.
            let b_inv: Vec<Iso3> = camera.iter().map(|b| b.inverse()).collect();
            let solve = if method == Method::Shah {
                axyb::shah
            } else {
                axyb::li
            };
            let (x, y) = solve(&robot, &b_inv).map_err(context)?;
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
            "method `{}` does not solve {p:?}; use tsai, park, daniilidis or lm for axxb, shah, li or lm for axyb",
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
        ml: report,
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
    if let Some(m) = &r.ml {
        println!(
            "  maximum likelihood from {}: {:?} after {} iterations ({})",
            m.start, m.status, m.iterations, m.termination
        );
        println!(
            "  noise ({}): robot {:.4} deg, camera {:.4} deg, position {:.3} mm per axis",
            if m.noise.estimated {
                "estimated"
            } else {
                "given"
            },
            m.noise.robot_rot.to_degrees(),
            m.noise.camera_rot.to_degrees(),
            m.noise.pos * 1e3
        );
        for (child, _, _) in &r.transforms {
            let s = sigma(m, child);
            println!(
                "  {child} standard deviations (own frame): rot [{:.4}, {:.4}, {:.4}] deg, pos [{:.3}, {:.3}, {:.3}] mm",
                s[0].to_degrees(),
                s[1].to_degrees(),
                s[2].to_degrees(),
                s[3] * 1e3,
                s[4] * 1e3,
                s[5] * 1e3
            );
        }
    }
}

/// The standard deviations of `X` (the camera) or `Y` (the other frame), `[θ (rad); ρ (m)]`.
fn sigma(m: &ml::MlReport, child: &str) -> armcal_geometry::Vector6<f64> {
    if child == "camera" {
        m.sigma_x()
    } else {
        m.sigma_y()
    }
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
    let mut out = json!({
        "solver": r.method.name(),
        "problem": format!("{:?}", r.problem).to_lowercase(),
        "converged": r.ml.as_ref().is_none_or(|m| m.status.is_usable()),
        "poses": r.poses,
        "units": { "length": "mm" },
        "transforms": transforms,
        "misfit": { "rot_deg_rms": r.rms_rot_deg, "pos_mm_rms": r.rms_pos_mm },
    });
    if let Some(m) = &r.ml {
        let deviations: serde_json::Map<String, Value> = r
            .transforms
            .iter()
            .map(|(child, _, _)| {
                let s = sigma(m, child);
                (
                    child.to_string(),
                    json!({
                        "rot_deg": [s[0].to_degrees(), s[1].to_degrees(), s[2].to_degrees()],
                        "pos_mm": [s[3] * 1e3, s[4] * 1e3, s[5] * 1e3],
                    }),
                )
            })
            .collect();
        out["lm"] = json!({
            "start": m.start,
            "status": m.status,
            "termination": m.termination,
            "iterations": m.iterations,
            "cost_history": m.cost_history,
            "noise": {
                "estimated": m.noise.estimated,
                "robot_rot_deg": m.noise.robot_rot.to_degrees(),
                "camera_rot_deg": m.noise.camera_rot.to_degrees(),
                "pos_mm": m.noise.pos * 1e3,
            },
            "rms_whitened": m.rms_whitened,
            "standard_deviations": deviations,
        });
    }
    out
}
