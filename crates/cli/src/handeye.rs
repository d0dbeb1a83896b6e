//! `armcal handeye`: hand-eye calibration from plain pose pairs, by a closed form or by
//! maximum likelihood over both pose streams (`--method lm`). The estimate, the misfit
//! judgement, the status and the hint are `armcal_handeye::judgement`'s; this file parses the
//! flags and the file and prints.

use std::path::Path;

use anyhow::{Result, bail};
use armcal_geometry::{Iso3, pose};
use armcal_handeye::judgement::{self, HandEye, MISFIT_FACTOR, MISFIT_SLACK_DEG, MISFIT_SLACK_MM};
use armcal_handeye::{HandEyeError, MAX_TRANSLATION, ml};
use armcal_problem::{LengthUnit, Units};
use armcal_scenario::PosePair;
use serde_json::{Value, json};

/// The problem the pose pairs pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Problem {
    /// A·X = X·B: the camera in the gripper (or in the base, with --eye-to-hand).
    Axxb,
    /// A·X = Y·B: the camera in the gripper and the target in the base (or swapped).
    Axyb,
}

impl From<Problem> for judgement::Problem {
    fn from(p: Problem) -> Self {
        match p {
            Problem::Axxb => judgement::Problem::Axxb,
            Problem::Axyb => judgement::Problem::Axyb,
        }
    }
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

impl From<Method> for judgement::Method {
    fn from(m: Method) -> Self {
        match m {
            Method::Tsai => judgement::Method::Tsai,
            Method::Park => judgement::Method::Park,
            Method::Daniilidis => judgement::Method::Daniilidis,
            Method::Shah => judgement::Method::Shah,
            Method::Li => judgement::Method::Li,
            Method::Lm => judgement::Method::Lm,
        }
    }
}

/// The robust loss of the maximum likelihood (`--loss`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LossKind {
    /// Least squares.
    Trivial,
    /// Huber: quadratic to the scale, linear beyond.
    Huber,
    /// Cauchy: `c²·ln(1 + s/c²)`.
    Cauchy,
}

/// `--loss` with `--loss-scale` (in standard deviations of a stop's whitened 6-vector).
pub fn loss(kind: LossKind, scale: f64) -> Result<ml::Loss> {
    if kind != LossKind::Trivial && !(scale.is_finite() && scale > 0.0) {
        bail!("--loss-scale must be positive and finite, got {scale}");
    }
    Ok(match kind {
        LossKind::Trivial => ml::Loss::Trivial,
        LossKind::Huber => ml::Loss::Huber { scale },
        LossKind::Cauchy => ml::Loss::Cauchy { scale },
    })
}

/// A pose-pair file's translations within the solvers' range, checked on the values as
/// written (mm), before eye-to-hand inverts the robot poses.
fn check_range(file: &Path, pairs: &[PosePair]) -> Result<()> {
    for p in pairs {
        for (stream, t) in [("robot", &p.robot), ("camera", &p.camera)] {
            for (axis, v) in ["x", "y", "z"].iter().zip(t.translation.vector.iter()) {
                if v.abs() > MAX_TRANSLATION {
                    bail!(
                        "{}:{}: column `{stream}.{axis}` = {:e} mm is beyond ±{:e} mm (no robot cell is \
                         that large: a wrong unit or a corrupt value); it would swamp or overflow the \
                         hand-eye translation (the camera's, and the target's for axyb)",
                        file.display(),
                        p.line,
                        v * 1e3,
                        MAX_TRANSLATION * 1e3
                    );
                }
            }
        }
    }
    Ok(())
}

/// What `armcal handeye` prints: the library's result and the file's line of each stop.
pub struct Run {
    pub result: HandEye,
    /// The file line of each stop (0-based stop → line).
    pub lines: Vec<usize>,
}

pub fn run(
    file: &Path,
    problem: Problem,
    method: Option<Method>,
    eye_to_hand: bool,
    loss: ml::Loss,
) -> Result<Run> {
    let pairs = armcal_scenario::read_pose_pairs(file)?;
    check_range(file, &pairs)?;
    let robot: Vec<Iso3> = pairs.iter().map(|p| p.robot).collect();
    let camera: Vec<Iso3> = pairs.iter().map(|p| p.camera).collect();
    let settings = judgement::Settings {
        problem: problem.into(),
        method: method.map(Into::into),
        eye_to_hand,
        ml: ml::Options {
            loss,
            ..ml::Options::default()
        },
    };
    // Errors naming a pose name its line too.
    let context = |e: HandEyeError| match e {
        HandEyeError::NonFinite { index }
        | HandEyeError::NotARotation { index, .. }
        | HandEyeError::TranslationOutOfRange { index, .. } => {
            let line = pairs.get(index).map_or(0, |p| p.line);
            anyhow::anyhow!("{}:{line}: {e}", file.display())
        }
        e => anyhow::anyhow!("{}: {e}", file.display()),
    };
    let result = judgement::calibrate(&robot, &camera, &settings).map_err(context)?;
    Ok(Run {
        result,
        lines: pairs.iter().map(|p| p.line).collect(),
    })
}

/// `stop 3 (line 5, 412.3σ)`, …
fn stops(list: &[usize], lines: &[usize], sigmas: Option<&[f64]>) -> String {
    list.iter()
        .map(|&i| {
            let line = lines.get(i).copied().unwrap_or(0);
            match sigmas.and_then(|s| s.get(i)) {
                Some(s) => format!("{i} (line {line}, {s:.1}σ)"),
                None => format!("{i} (line {line})"),
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

pub fn print(run: &Run) {
    let r = &run.result;
    outln!("verdict ({}): {}", r.method.name(), r.summary().1);
    outln!(
        "{:?} by {} from {} poses",
        r.problem,
        r.method.name(),
        r.poses
    );
    for (child, parent, t) in &r.transforms {
        let p = t.translation.vector * 1e3;
        let [roll, pitch, yaw] = pose::rpy(t);
        outln!(
            "  {parent}_from_{child}: xyz = [{:.3}, {:.3}, {:.3}] mm, rpy = [{:.4}, {:.4}, {:.4}] deg",
            p.x,
            p.y,
            p.z,
            roll.to_degrees(),
            pitch.to_degrees(),
            yaw.to_degrees()
        );
    }
    outln!(
        "  loop misfit (RMS): {:.4} deg, {:.3} mm",
        r.rms_rot_deg,
        r.rms_pos_mm
    );
    let v = &r.verdict;
    let lowest = format!(
        "the lowest any method reaches on these data ({:.4} deg by {}, {:.3} mm by {})",
        v.lowest_rot.rot_deg,
        v.lowest_rot.method.name(),
        v.lowest_pos.pos_mm,
        v.lowest_pos.method.name()
    );
    let ratios_pass = v.ratios_consistent;
    if let Some(o) = &v.outliers {
        outln!(
            "  outliers: the robust maximum likelihood down-weights stop(s) {}",
            stops(&o.downweighted, &run.lines, None)
        );
        if let Some(t) = o.of(r.method) {
            outln!(
                "  outlier test: on the other stops, under its noise levels, this estimate's χ² is \
                 {:.1} over {} degrees of freedom (bound {:.1}): {}",
                t.statistic,
                t.dof,
                t.threshold,
                if t.consistent {
                    "consistent"
                } else {
                    "INCONSISTENT (dragged by the outliers)"
                }
            );
        }
    }
    if v.consistent {
        outln!("  misfit test: consistent, within {MISFIT_FACTOR}× {lowest}");
    } else {
        if ratios_pass {
            outln!(
                "  status: INCONSISTENT: the estimate does not fit the stops the robust maximum \
                 likelihood keeps (its loop misfit is {:.1}× / {:.1}× {lowest})",
                v.ratio_rot,
                v.ratio_pos
            );
        } else {
            outln!(
                "  status: INCONSISTENT: the loop misfit is {:.1}× (rotation) and {:.1}× (translation) \
                 {lowest}; more than {MISFIT_FACTOR}× means that this estimate does not fit the data as \
                 well as their noise allows",
                v.ratio_rot,
                v.ratio_pos
            );
        }
        eprintln!(
            "warning: `{}` does not fit the data (loop misfit {:.1}× / {:.1}× the lowest{}); the \
             estimate is not usable",
            r.method.name(),
            v.ratio_rot,
            v.ratio_pos,
            if ratios_pass {
                ", but outliers drag it"
            } else {
                ""
            }
        );
        if let Some(hint) = r.hint() {
            outln!("  hint: {hint}");
            eprintln!("hint: {hint}");
        }
    }
    if let Some(m) = &r.ml {
        outln!(
            "  maximum likelihood from {}: {:?} after {} iterations in {} solves ({}; {})",
            m.start,
            m.status,
            m.iterations,
            m.solves,
            m.termination,
            m.reweighting
        );
        outln!(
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
        if let ml::Loss::Huber { scale } | ml::Loss::Cauchy { scale } = m.loss {
            let name = if matches!(m.loss, ml::Loss::Huber { .. }) {
                "huber"
            } else {
                "cauchy"
            };
            let listed = if m.downweighted.is_empty() {
                "no stop down-weighted below ½".to_string()
            } else {
                format!(
                    "down-weighted below ½: stop(s) {}",
                    stops(&m.downweighted, &run.lines, Some(&m.stop_sigmas))
                )
            };
            let refit = if m.excluded.is_empty() {
                String::new()
            } else {
                format!(
                    "; refitted without stop(s) {} (beyond 4.7σ)",
                    stops(&m.excluded, &run.lines, None)
                )
            };
            outln!("  robust loss {name} (scale {scale}): {listed}{refit}");
        }
        for (child, _, _) in &r.transforms {
            let s = sigma(m, child);
            outln!(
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
pub fn to_json(run: &Run) -> Value {
    let r = &run.result;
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
    let status = r.status();
    let (kind, summary) = r.summary();
    let mut out = json!({
        "verdict": { "kind": kind, "summary": summary },
        "solver": r.method.name(),
        "problem": r.problem.name(),
        "converged": status == armcal_problem::Status::Converged,
        "status": serde_json::to_value(status).unwrap_or(Value::Null),
        "poses": r.poses,
        "units": { "length": "mm" },
        "transforms": transforms,
        "misfit": misfit_json(run),
        "hint": r.hint(),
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
            "reweighting": m.reweighting,
            "iterations": m.iterations,
            "solves": m.solves,
            "cost_history": m.cost_history,
            "noise": {
                "estimated": m.noise.estimated,
                "robot_rot_deg": m.noise.robot_rot.to_degrees(),
                "camera_rot_deg": m.noise.camera_rot.to_degrees(),
                "pos_mm": m.noise.pos * 1e3,
            },
            "loss": m.loss,
            "downweighted": m.downweighted,
            "downweighted_lines": m.downweighted.iter().map(|i| run.lines.get(*i)).collect::<Vec<_>>(),
            "excluded": m.excluded,
            "consistency": m.consistency,
            "rms_whitened": m.rms_whitened,
            "standard_deviations": deviations,
        });
    }
    out
}

/// `misfit`: the estimate's RMS loop misfit, every method's on the same data, the lowest, the
/// ratios, the outlier test and the verdict.
fn misfit_json(run: &Run) -> Value {
    let r = &run.result;
    let v = &r.verdict;
    let methods: serde_json::Map<String, Value> = v
        .methods
        .iter()
        .map(|m| {
            (
                m.method.name().to_string(),
                json!({ "rot_deg_rms": m.rot_deg, "pos_mm_rms": m.pos_mm }),
            )
        })
        .collect();
    let outliers = v.outliers.as_ref().map(|o| {
        let tests: serde_json::Map<String, Value> = o
            .tests
            .iter()
            .map(|(m, t)| (m.name().to_string(), json!(t)))
            .collect();
        json!({
            "downweighted": o.downweighted,
            "downweighted_lines": o.downweighted.iter().map(|i| run.lines.get(*i)).collect::<Vec<_>>(),
            "tests": tests,
        })
    });
    json!({
        "rot_deg_rms": r.rms_rot_deg,
        "pos_mm_rms": r.rms_pos_mm,
        "lowest": {
            "rot_deg_rms": v.lowest_rot.rot_deg,
            "rot_method": v.lowest_rot.method.name(),
            "pos_mm_rms": v.lowest_pos.pos_mm,
            "pos_method": v.lowest_pos.method.name(),
        },
        "ratio": { "rot": v.ratio_rot, "pos": v.ratio_pos },
        "factor": MISFIT_FACTOR,
        "slack": { "rot_deg": MISFIT_SLACK_DEG, "pos_mm": MISFIT_SLACK_MM },
        "consistent": v.consistent,
        "methods": methods,
        "outliers": outliers,
    })
}
