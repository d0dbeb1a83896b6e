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
    /// A·X·B = Y·C·Z from pose triples of two arms and a camera: the camera in the first arm's
    /// flange, the second arm's base in the first's, the target in the second arm's flange.
    Axbycz,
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
    /// Wu et al. 2016 least squares from the closed form, weighted by the stated noise (axbycz).
    Wu2016,
    /// Maximum likelihood: over both noisy pose streams (axxb, axyb); for axbycz, Wu's least
    /// squares with the noise levels estimated from the misfit.
    Lm,
}

/// The hand-eye library's method, or an error naming the problem that has no such method.
fn handeye_method(m: Method, problem: judgement::Problem) -> Result<judgement::Method> {
    Ok(match m {
        Method::Tsai => judgement::Method::Tsai,
        Method::Park => judgement::Method::Park,
        Method::Daniilidis => judgement::Method::Daniilidis,
        Method::Shah => judgement::Method::Shah,
        Method::Li => judgement::Method::Li,
        Method::Lm => judgement::Method::Lm,
        Method::Wu2016 => bail!(
            "--method wu2016 is a method of --problem axbycz, not of {}",
            problem.name()
        ),
    })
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
    let problem = match problem {
        Problem::Axxb => judgement::Problem::Axxb,
        Problem::Axyb => judgement::Problem::Axyb,
        Problem::Axbycz => bail!("--problem axbycz reads pose triples: use `run_axbycz`"),
    };
    let method = method.map(|m| handeye_method(m, problem)).transpose()?;
    let pairs = armcal_scenario::read_pose_pairs(file)?;
    check_range(file, &pairs)?;
    let robot: Vec<Iso3> = pairs.iter().map(|p| p.robot).collect();
    let camera: Vec<Iso3> = pairs.iter().map(|p| p.camera).collect();
    let settings = judgement::Settings {
        problem,
        method,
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
            print_sigma(child, &armcal_handeye::report::sigma(m, child));
        }
    }
}

/// One transform's standard deviations in its own frame, `[θx, θy, θz, ρx, ρy, ρz]` (rad, m),
/// in degrees and millimetres.
fn print_sigma(child: &str, s: &armcal_geometry::Vector6<f64>) {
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

/// The same shape as `armcal calibrate`'s JSON: `transforms.<frame> = { parent, matrix }`
/// (the library's report, with the file's line of each stop).
pub fn to_json(run: &Run) -> Value {
    let units = Units {
        length: LengthUnit::Mm,
        ..Units::default()
    };
    armcal_handeye::report::json(&run.result, &units, &run.lines)
}

/// The three transforms of AXB = YCZ as `(child, parent)`, in the order X, Y, Z: the frame
/// names of the `axbycz` constraint (`docs/constraints/axbycz.md`).
pub const AXBYCZ_FRAMES: [(&str, &str); 3] = [
    ("camera", "active.flange"),
    ("passive.base", "active.base"),
    ("target", "passive.flange"),
];

/// What `armcal handeye --problem axbycz` prints: the library's result.
pub struct TripleRun {
    pub result: armcal_axbycz::triples::Calibration,
}

/// `--problem axbycz`: reads the pose-triple CSV and calibrates by `armcal_axbycz::triples`.
pub fn run_axbycz(
    file: &Path,
    method: Option<Method>,
    sigma_rot_deg: Option<f64>,
    sigma_pos_mm: Option<f64>,
) -> Result<TripleRun> {
    use armcal_axbycz::triples::{self, Settings};
    use armcal_axbycz::wu2016::AxbyczError;
    let method = match method {
        None | Some(Method::Wu2016) => triples::Method::Wu2016,
        Some(Method::Lm) => triples::Method::Lm,
        Some(other) => {
            let name = clap::ValueEnum::to_possible_value(&other)
                .map_or_else(String::new, |v| v.get_name().to_string());
            bail!("--method {name} is not a method of --problem axbycz (wu2016, lm)")
        }
    };
    let stops = armcal_scenario::read_pose_triples(file)?;
    for s in &stops {
        for (stream, t) in [
            ("active", &s.active),
            ("camera", &s.camera),
            ("passive", &s.passive),
        ] {
            for (axis, v) in ["x", "y", "z"].iter().zip(t.translation.vector.iter()) {
                if v.abs() > MAX_TRANSLATION {
                    bail!(
                        "{}:{}: column `{stream}.{axis}` = {:e} mm is beyond ±{:e} mm (no robot cell is \
                         that large: a wrong unit or a corrupt value)",
                        file.display(),
                        s.line,
                        v * 1e3,
                        MAX_TRANSLATION * 1e3
                    );
                }
            }
        }
    }
    let a: Vec<Iso3> = stops.iter().map(|s| s.active).collect();
    let b: Vec<Iso3> = stops.iter().map(|s| s.camera).collect();
    let c: Vec<Iso3> = stops.iter().map(|s| s.passive).collect();
    let defaults = Settings::default();
    let settings = Settings {
        method,
        sigma_rotation: sigma_rot_deg.map_or(defaults.sigma_rotation, f64::to_radians),
        sigma_position: sigma_pos_mm.map_or(defaults.sigma_position, |v| v * 1e-3),
    };
    let context = |e: AxbyczError| match e {
        AxbyczError::NonFinite { index, .. } | AxbyczError::NotOrthonormal { index, .. } => {
            let line = stops.get(index).map_or(0, |s| s.line);
            anyhow::anyhow!("{}:{line}: {e}", file.display())
        }
        e => anyhow::anyhow!("{}: {e}", file.display()),
    };
    let result = triples::calibrate(&a, &b, &c, &settings).map_err(context)?;
    Ok(TripleRun { result })
}

/// What to do when the estimate is not `converged`: the methods that pass the misfit test, or
/// for a misfit far above the stated noise, how to state or estimate it.
fn axbycz_hint(r: &armcal_axbycz::triples::Calibration) -> Option<String> {
    if !r.consistent {
        let passing: Vec<String> = r
            .passing()
            .iter()
            .map(|m| format!("--method {}", m.name()))
            .collect();
        return Some(format!("use {}", passing.join(" or ")));
    }
    match r.run() {
        Some(m) if !m.consistency.consistent => Some(
            "use --method lm (estimates the noise) or state it with --sigma-rot-deg / --sigma-pos-mm"
                .into(),
        ),
        _ => None,
    }
}

fn triple_transforms(
    e: &armcal_axbycz::wu2016::Estimate,
) -> [(&'static str, &'static str, Iso3); 3] {
    let [x, y, z] = AXBYCZ_FRAMES;
    [(x.0, x.1, e.x), (y.0, y.1, e.y), (z.0, z.1, e.z)]
}

pub fn print_axbycz(run: &TripleRun) {
    let r = &run.result;
    let (_, summary) = r.summary();
    outln!("verdict ({}): {summary}", r.method.name());
    outln!(
        "Axbycz by {} from {} stops (start: closed form, lifted around {:?})",
        r.method.name(),
        r.stops,
        r.lifting
    );
    for (child, parent, t) in triple_transforms(&r.estimate) {
        let p = t.translation.vector * 1e3;
        let [roll, pitch, yaw] = pose::rpy(&t);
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
        "  loop misfit ‖A·X·B − Y·C·Z‖ (RMS): {:.4} deg, {:.3} mm (at the closed-form start {:.4} deg, {:.3} mm)",
        r.misfit.rot_deg_rms,
        r.misfit.pos_mm_rms,
        r.misfit_start.rot_deg_rms,
        r.misfit_start.pos_mm_rms
    );
    let lowest = format!(
        "the lowest either method reaches on these data ({:.4} deg by {}, {:.3} mm by {})",
        r.lowest_rot.1,
        r.lowest_rot.0.name(),
        r.lowest_pos.1,
        r.lowest_pos.0.name()
    );
    if r.consistent {
        outln!("  misfit test: consistent, within {MISFIT_FACTOR}× {lowest}");
    } else {
        outln!(
            "  status: INCONSISTENT: the loop misfit is {:.1}× (rotation) and {:.1}× (translation) {lowest}",
            r.ratio.0,
            r.ratio.1
        );
        eprintln!(
            "warning: `{}` does not fit the data (loop misfit {:.1}× / {:.1}× the lowest); the estimate is not usable",
            r.method.name(),
            r.ratio.0,
            r.ratio.1
        );
    }
    if let Some(hint) = axbycz_hint(r) {
        outln!("  hint: {hint}");
        eprintln!("hint: {hint}");
    }
    if let Some(m) = r.run() {
        outln!(
            "  least squares: {:?} after {} iterations ({})",
            m.solution.status,
            m.solution.iterations,
            m.solution.termination
        );
        outln!(
            "  noise ({}, {} solve(s)): rotation {:.4} deg, position {:.3} mm per axis",
            if m.noise.estimated {
                "estimated"
            } else {
                "stated"
            },
            m.noise.solves,
            m.noise.rotation.to_degrees(),
            m.noise.position * 1e3
        );
        let c = &m.consistency;
        outln!(
            "  χ² test at that noise: {:.1} over {} degrees of freedom (bound {:.1}): {}",
            c.statistic,
            c.dof,
            c.threshold,
            if c.consistent {
                "consistent"
            } else {
                "INCONSISTENT (the misfit is far above the stated noise)"
            }
        );
        if let Some(sd) = m.standard_deviations() {
            for ((child, _), s) in AXBYCZ_FRAMES.iter().zip(sd) {
                print_sigma(child, &s);
            }
        }
    }
}

/// `armcal handeye --problem axbycz --json`: the other problems' keys (`transforms.<frame> =
/// { parent, matrix }`, `misfit`, `status`, …) for X, Y and Z, with the closed-form start.
pub fn axbycz_json(run: &TripleRun) -> Value {
    let r = &run.result;
    let units = Units {
        length: LengthUnit::Mm,
        ..Units::default()
    };
    let transforms = |e: &armcal_axbycz::wu2016::Estimate| -> serde_json::Map<String, Value> {
        triple_transforms(e)
            .iter()
            .map(|(child, parent, t)| {
                (
                    child.to_string(),
                    armcal_scenario::transform_json(t, parent, &units),
                )
            })
            .collect()
    };
    let misfit = |m: &armcal_axbycz::triples::Misfit| json!({ "rot_deg_rms": m.rot_deg_rms, "pos_mm_rms": m.pos_mm_rms });
    let methods: serde_json::Map<String, Value> = r
        .runs
        .iter()
        .map(|m| (m.method.name().to_string(), misfit(&m.misfit)))
        .collect();
    let status = r.status();
    let (kind, summary) = r.summary();
    let hint = axbycz_hint(r);
    let mut out = json!({
        "verdict": { "kind": kind, "summary": summary },
        "solver": r.method.name(),
        "problem": "axbycz",
        "converged": status == armcal_problem::Status::Converged,
        "status": serde_json::to_value(status).unwrap_or(Value::Null),
        "poses": r.stops,
        "units": { "length": "mm" },
        "transforms": transforms(&r.estimate),
        "start": {
            "method": "closed_form",
            "lifting": format!("{:?}", r.lifting),
            "transforms": transforms(&r.start),
        },
        "misfit": {
            "rot_deg_rms": r.misfit.rot_deg_rms,
            "pos_mm_rms": r.misfit.pos_mm_rms,
            "start": misfit(&r.misfit_start),
            "lowest": {
                "rot_deg_rms": r.lowest_rot.1,
                "rot_method": r.lowest_rot.0.name(),
                "pos_mm_rms": r.lowest_pos.1,
                "pos_method": r.lowest_pos.0.name(),
            },
            "ratio": { "rot": r.ratio.0, "pos": r.ratio.1 },
            "factor": MISFIT_FACTOR,
            "slack": { "rot_deg": MISFIT_SLACK_DEG, "pos_mm": MISFIT_SLACK_MM },
            "consistent": r.consistent,
            "methods": methods,
        },
        "hint": hint,
    });
    if let Some(m) = r.run() {
        let deviations: Option<serde_json::Map<String, Value>> =
            m.standard_deviations().map(|sd| {
                AXBYCZ_FRAMES
                .iter()
                .zip(sd)
                .map(|((child, _), s)| {
                    (
                        child.to_string(),
                        json!({
                            "rot_deg": [s[0].to_degrees(), s[1].to_degrees(), s[2].to_degrees()],
                            "pos_mm": [s[3] * 1e3, s[4] * 1e3, s[5] * 1e3],
                        }),
                    )
                })
                .collect()
            });
        out["least_squares"] = json!({
            "status": m.solution.status,
            "termination": m.solution.termination,
            "iterations": m.solution.iterations,
            "initial_cost": m.solution.initial_cost,
            "final_cost": m.solution.final_cost,
            "noise": {
                "estimated": m.noise.estimated,
                "rot_deg": m.noise.rotation.to_degrees(),
                "pos_mm": m.noise.position * 1e3,
                "solves": m.noise.solves,
            },
            "consistency": m.consistency,
            "standard_deviations": deviations,
        });
    }
    out
}
