//! `armcal handeye`: hand-eye calibration from plain pose pairs, by a closed form or by
//! maximum likelihood over both pose streams (`--method lm`).

use std::path::Path;

use anyhow::{Result, bail};
use armcal_geometry::{Iso3, pose};
use armcal_handeye::{HandEyeError, MAX_TRANSLATION, axxb, axyb, ml};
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

/// A misfit judged against the lowest any method reaches on the same data: `inconsistent`
/// when the RMS rotation or translation misfit exceeds [`MISFIT_FACTOR`] times it (plus
/// [`MISFIT_SLACK_DEG`] / [`MISFIT_SLACK_MM`], so that exact data stay consistent).
///
/// Why: the misfit of the best estimate is what the data's noise leaves; an estimate whose
/// misfit is `k` times it adds `(k² − 1)` times the noise's mean square through its own error.
/// At 2× its own error explains 3/4 of the mean square: the data support an estimate that fits
/// twice as well. On 120 ordinary noisy sets (N = 28, 1°/1 mm, `docs/cli.md`) no method's
/// ratio exceeded 1.17 except LI's translations (2.4–10×, a known bias); Tsai with X near 180°
/// before the all-pairs rewrite: 30× (105° against Park's 3.5°).
pub const MISFIT_FACTOR: f64 = 2.0;
/// Absolute slack of the rotation test (degrees), far below any real noise.
pub const MISFIT_SLACK_DEG: f64 = 1e-4;
/// Absolute slack of the translation test (mm).
pub const MISFIT_SLACK_MM: f64 = 1e-3;

/// One method's loop misfit on the data (RMS, degrees and mm).
#[derive(Debug, Clone, Copy)]
pub struct Misfit {
    pub method: Method,
    pub rot_deg: f64,
    pub pos_mm: f64,
}

/// The estimate's misfit against the lowest of every method of the problem on the same data.
#[derive(Debug, Clone)]
pub struct Verdict {
    /// Every method of the problem that gave an estimate, the chosen one included.
    pub methods: Vec<Misfit>,
    /// The lowest rotation and translation misfits (each with the method reaching it).
    pub lowest_rot: Misfit,
    pub lowest_pos: Misfit,
    /// The estimate's misfit over the lowest.
    pub ratio_rot: f64,
    pub ratio_pos: f64,
    pub consistent: bool,
    /// When inconsistent: the methods whose misfit passes the test, best first (`lm` first).
    pub better: Vec<Misfit>,
}

impl Verdict {
    fn passes(m: &Misfit, lowest_rot: f64, lowest_pos: f64) -> bool {
        m.rot_deg <= MISFIT_FACTOR * lowest_rot + MISFIT_SLACK_DEG
            && m.pos_mm <= MISFIT_FACTOR * lowest_pos + MISFIT_SLACK_MM
    }

    fn new(own: Misfit, mut methods: Vec<Misfit>) -> Verdict {
        if !methods.iter().any(|m| m.method == own.method) {
            methods.push(own);
        }
        let lowest = |key: fn(&Misfit) -> f64| {
            *methods
                .iter()
                .min_by(|a, b| key(a).total_cmp(&key(b)))
                .expect("the own method is among them")
        };
        let lowest_rot = lowest(|m| m.rot_deg);
        let lowest_pos = lowest(|m| m.pos_mm);
        let consistent = Verdict::passes(&own, lowest_rot.rot_deg, lowest_pos.pos_mm);
        let score = |m: &Misfit| {
            (m.rot_deg / lowest_rot.rot_deg.max(1e-300))
                .max(m.pos_mm / lowest_pos.pos_mm.max(1e-300))
        };
        let mut better: Vec<Misfit> = if consistent {
            vec![]
        } else {
            methods
                .iter()
                .filter(|m| {
                    m.method != own.method
                        && Verdict::passes(m, lowest_rot.rot_deg, lowest_pos.pos_mm)
                })
                .copied()
                .collect()
        };
        better.sort_by(|a, b| {
            (b.method == Method::Lm)
                .cmp(&(a.method == Method::Lm))
                .then(score(a).total_cmp(&score(b)))
        });
        Verdict {
            ratio_rot: own.rot_deg / lowest_rot.rot_deg.max(1e-300),
            ratio_pos: own.pos_mm / lowest_pos.pos_mm.max(1e-300),
            methods,
            lowest_rot,
            lowest_pos,
            consistent,
            better,
        }
    }

    /// `use --method lm (…) or --method park (…)`, when inconsistent and another method fits.
    pub fn hint(&self) -> Option<String> {
        if self.consistent || self.better.is_empty() {
            return None;
        }
        let list: Vec<String> = self
            .better
            .iter()
            .map(|m| {
                format!(
                    "--method {} (loop misfit {:.4} deg, {:.3} mm)",
                    m.method.name(),
                    m.rot_deg,
                    m.pos_mm
                )
            })
            .collect();
        Some(format!("use {}", list.join(" or ")))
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
    /// The misfit against what the data allow.
    pub verdict: Verdict,
    /// The maximum-likelihood report (`--method lm`).
    pub ml: Option<ml::MlReport>,
}

/// The methods of a problem, in the order they are tried as references.
fn methods_of(problem: Problem) -> &'static [Method] {
    match problem {
        Problem::Axxb => &[Method::Lm, Method::Park, Method::Daniilidis, Method::Tsai],
        Problem::Axyb => &[Method::Lm, Method::Shah, Method::Li],
    }
}

/// One method's estimate: the transforms, the loop pairs whose misfit is reported
/// (`(left, right)` equal without noise) and the ML report.
type Estimate = (
    Vec<(&'static str, &'static str, Iso3)>,
    Vec<(Iso3, Iso3)>,
    Option<ml::MlReport>,
);

/// The frames' names and parents: `(camera parent, other frame, its parent)`.
fn frames(eye_to_hand: bool) -> (&'static str, &'static str, &'static str) {
    if eye_to_hand {
        ("base", "target", "gripper")
    } else {
        ("gripper", "target", "base")
    }
}

fn estimate(
    problem: Problem,
    method: Method,
    robot: &[Iso3],
    camera: &[Iso3],
    eye_to_hand: bool,
) -> Result<Result<Estimate, HandEyeError>> {
    let (camera_parent, other, other_parent) = frames(eye_to_hand);
    let motion_misfit = |x: &Iso3| -> Vec<(Iso3, Iso3)> {
        axxb::motions(robot, camera)
            .into_iter()
            .map(|(a, b)| (a * x, x * b))
            .collect()
    };
    Ok(match (problem, method) {
        (Problem::Axxb, Method::Tsai | Method::Park | Method::Daniilidis) => {
            let solve = match method {
                Method::Tsai => axxb::tsai,
                Method::Park => axxb::park,
                _ => axxb::daniilidis,
            };
            solve(robot, camera)
                .map(|x| (vec![("camera", camera_parent, x)], motion_misfit(&x), None))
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
            match problem {
                Problem::Axxb => ml::axxb(robot, camera, &options),
                Problem::Axyb => ml::axyb(robot, camera, &options),
            }
            .map(|r| {
                let (x, y) = (r.x, r.y);
                match problem {
                    // Y is a nuisance unknown of AX = XB: reported in the lm block only.
                    Problem::Axxb => (
                        vec![("camera", camera_parent, x)],
                        motion_misfit(&x),
                        Some(r),
                    ),
                    Problem::Axyb => (
                        vec![("camera", camera_parent, x), (other, other_parent, y)],
                        robot
                            .iter()
                            .zip(camera)
                            .map(|(a, b)| (a * x, y * b.inverse()))
                            .collect(),
                        Some(r),
                    ),
                }
            })
        }
        (Problem::Axyb, Method::Shah | Method::Li) => {
            // A·X·B = Y, i.e. A·X = Y·B⁻¹.
            let b_inv: Vec<Iso3> = camera.iter().map(|b| b.inverse()).collect();
            let solve = if method == Method::Shah {
                axyb::shah
            } else {
                axyb::li
            };
            solve(robot, &b_inv).map(|(x, y)| {
                let misfit = robot
                    .iter()
                    .zip(&b_inv)
                    .map(|(a, b)| (a * x, y * b))
                    .collect();
                (
                    vec![("camera", camera_parent, x), (other, other_parent, y)],
                    misfit,
                    None,
                )
            })
        }
        (p, m) => bail!(
            "method `{}` does not solve {p:?}; use tsai, park, daniilidis or lm for axxb, shah, li or lm for axyb",
            m.name()
        ),
    })
}

/// RMS rotation (deg) and translation (mm) misfit of loop pairs.
fn rms(misfit: &[(Iso3, Iso3)]) -> (f64, f64) {
    let n = misfit.len().max(1) as f64;
    let rot = (misfit
        .iter()
        .map(|(l, r)| (l.rotation.inverse() * r.rotation).angle().powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
        .to_degrees();
    let pos = (misfit
        .iter()
        .map(|(l, r)| (l.translation.vector - r.translation.vector).norm_squared())
        .sum::<f64>()
        / n)
        .sqrt()
        * 1e3;
    (rot, pos)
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

pub fn run(
    file: &Path,
    problem: Problem,
    method: Option<Method>,
    eye_to_hand: bool,
) -> Result<HandEye> {
    let pairs = armcal_scenario::read_pose_pairs(file)?;
    check_range(file, &pairs)?;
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
    // Errors naming a pose name its line too.
    let context = |e: HandEyeError| match e {
        HandEyeError::NonFinite { index }
        | HandEyeError::NotARotation { index, .. }
        | HandEyeError::TranslationOutOfRange { index, .. } => {
            anyhow::anyhow!("{}:{}: {e}", file.display(), pairs[index].line)
        }
        e => anyhow::anyhow!("{}: {e}", file.display()),
    };
    let (transforms, misfit, report) =
        estimate(problem, method, &robot, &camera, eye_to_hand)?.map_err(context)?;
    let (rms_rot_deg, rms_pos_mm) = rms(&misfit);
    if !(rms_rot_deg.is_finite() && rms_pos_mm.is_finite()) {
        bail!(
            "{}: the loop misfit of `{}` is not finite ({rms_rot_deg} deg, {rms_pos_mm} mm): the \
             estimate is unusable (poses of extreme size or inconsistent rows)",
            file.display(),
            method.name()
        );
    }
    let own = Misfit {
        method,
        rot_deg: rms_rot_deg,
        pos_mm: rms_pos_mm,
    };
    let mut others = Vec::new();
    for &m in methods_of(problem) {
        if m == method {
            continue;
        }
        if let Ok(Ok((_, pairs, _))) = estimate(problem, m, &robot, &camera, eye_to_hand) {
            let (rot_deg, pos_mm) = rms(&pairs);
            if rot_deg.is_finite() && pos_mm.is_finite() {
                others.push(Misfit {
                    method: m,
                    rot_deg,
                    pos_mm,
                });
            }
        }
    }
    Ok(HandEye {
        problem,
        method,
        poses: pairs.len(),
        transforms,
        rms_rot_deg,
        rms_pos_mm,
        verdict: Verdict::new(own, others),
        ml: report,
    })
}

impl HandEye {
    /// `converged`, `inconsistent` (the misfit test), or the ML's status when it did not
    /// converge.
    pub fn status(&self) -> Value {
        if let Some(m) = &self.ml
            && !m.status.is_usable()
        {
            return serde_json::to_value(m.status).unwrap_or(Value::Null);
        }
        if self.verdict.consistent {
            json!("converged")
        } else {
            json!("inconsistent")
        }
    }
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
    let v = &r.verdict;
    let lowest = format!(
        "the lowest any method reaches on these data ({:.4} deg by {}, {:.3} mm by {})",
        v.lowest_rot.rot_deg,
        v.lowest_rot.method.name(),
        v.lowest_pos.pos_mm,
        v.lowest_pos.method.name()
    );
    if v.consistent {
        println!("  misfit test: consistent, within {MISFIT_FACTOR}× {lowest}");
    } else {
        println!(
            "  status: INCONSISTENT: the loop misfit is {:.1}× (rotation) and {:.1}× (translation) \
             {lowest}; more than {MISFIT_FACTOR}× means that this estimate does not fit the data as \
             well as their noise allows",
            v.ratio_rot, v.ratio_pos
        );
        eprintln!(
            "warning: `{}` does not fit the data (loop misfit {:.1}× / {:.1}× the lowest); the \
             estimate is not usable",
            r.method.name(),
            v.ratio_rot,
            v.ratio_pos
        );
        if let Some(hint) = v.hint() {
            println!("  hint: {hint}");
            eprintln!("hint: {hint}");
        }
    }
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
        "converged": r.ml.as_ref().is_none_or(|m| m.status.is_usable()) && r.verdict.consistent,
        "status": r.status(),
        "poses": r.poses,
        "units": { "length": "mm" },
        "transforms": transforms,
        "misfit": misfit_json(r),
        "hint": r.verdict.hint(),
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

/// `misfit`: the estimate's RMS loop misfit, every method's on the same data, the lowest, the
/// ratios and the test.
fn misfit_json(r: &HandEye) -> Value {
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
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn misfit(method: Method, rot_deg: f64, pos_mm: f64) -> Misfit {
        Misfit {
            method,
            rot_deg,
            pos_mm,
        }
    }

    /// The failure of issue 11 (the peers' set `--seed 0 --max-roll-deg 180`): Tsai's loop
    /// misfit 104.9° / 433 mm where the other methods reach 3.54–3.58° / 25.9–27.4 mm.
    #[test]
    fn a_misfit_far_above_the_lowest_is_inconsistent_with_a_hint() {
        let own = misfit(Method::Tsai, 104.9, 433.0);
        let v = Verdict::new(
            own,
            vec![
                misfit(Method::Park, 3.538, 27.4),
                misfit(Method::Lm, 3.580, 26.7),
                misfit(Method::Daniilidis, 3.541, 25.9),
            ],
        );
        assert!(!v.consistent);
        assert!((v.ratio_rot - 104.9 / 3.538).abs() < 1e-12);
        assert_eq!(v.lowest_pos.method, Method::Daniilidis);
        let hint = v.hint().unwrap();
        assert!(
            hint.starts_with("use --method lm (loop misfit 3.5800 deg, 26.700 mm) or --method "),
            "{hint}"
        );
        assert!(
            hint.contains("park") && hint.contains("daniilidis"),
            "{hint}"
        );
    }

    #[test]
    fn ordinary_and_exact_misfits_are_consistent() {
        let v = Verdict::new(
            misfit(Method::Tsai, 2.50, 12.6),
            vec![
                misfit(Method::Park, 2.47, 12.5),
                misfit(Method::Lm, 2.45, 12.1),
            ],
        );
        assert!(v.consistent && v.hint().is_none());
        // Exact data: rounding-level misfits, any ratio.
        let v = Verdict::new(
            misfit(Method::Li, 3e-9, 2e-7),
            vec![misfit(Method::Shah, 1e-12, 1e-10)],
        );
        assert!(v.consistent, "{} {}", v.ratio_rot, v.ratio_pos);
        // Just above twice the lowest translation misfit: inconsistent, and nothing else fits
        // better than the test asks of it except the lowest.
        let v = Verdict::new(
            misfit(Method::Li, 2.45, 24.3),
            vec![misfit(Method::Shah, 2.45, 12.1)],
        );
        assert!(!v.consistent);
        assert!(v.hint().unwrap().starts_with("use --method shah"));
    }
}
