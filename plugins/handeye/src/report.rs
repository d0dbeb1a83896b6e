//! The JSON report of a hand-eye calibration: what `armcal handeye --json` writes and the
//! Python binding returns, from one function.

use armcal_geometry::pose;
use armcal_problem::{Status, Units};
use serde_json::{Map, Value, json};

use crate::judgement::{HandEye, MISFIT_FACTOR, MISFIT_SLACK_DEG, MISFIT_SLACK_MM};
use crate::ml;

/// `{ "verdict", "solver", "problem", "converged", "status", "poses", "units", "transforms",
/// "misfit", "hint", "lm" }` of `result` (`docs/cli.md`, `armcal handeye`): the transforms
/// `{ "parent", "matrix" }` with translations in `units.length`; `lines` maps stop `i` to its
/// file line for the `*_lines` keys (`null` past its end, e.g. for poses that came from code).
///
/// ```
/// use armcal_handeye::judgement::{self, Problem, Settings};
/// use armcal_handeye::testing::scene;
///
/// let (robot, camera, _, _) = scene(12);
/// let result = judgement::calibrate(&robot, &camera, &Settings::new(Problem::Axyb))?;
/// let report = armcal_handeye::report::json(&result, &armcal_problem::Units::default(), &[]);
/// assert_eq!(report["problem"], "axyb");
/// assert_eq!(report["transforms"]["camera"]["parent"], "gripper");
/// # Ok::<(), armcal_handeye::HandEyeError>(())
/// ```
pub fn json(result: &HandEye, units: &Units, lines: &[usize]) -> Value {
    let r = result;
    let transforms: Map<String, Value> = r
        .transforms
        .iter()
        .map(|(child, parent, t)| {
            let mut rows = pose::to_rows(t);
            for row in rows.iter_mut().take(3) {
                row[3] = units.length_from_si(row[3]);
            }
            (
                child.to_string(),
                json!({ "parent": parent, "matrix": rows }),
            )
        })
        .collect();
    let status = r.status();
    let (kind, summary) = r.summary();
    let line_of = |stops: &[usize]| -> Vec<Option<usize>> {
        stops.iter().map(|i| lines.get(*i).copied()).collect()
    };
    let mut out = json!({
        "verdict": { "kind": kind, "summary": summary },
        "solver": r.method.name(),
        "problem": r.problem.name(),
        "converged": status == Status::Converged,
        "status": serde_json::to_value(status).unwrap_or(Value::Null),
        "poses": r.poses,
        "units": { "length": units.length_name() },
        "transforms": transforms,
        "misfit": misfit(r, &line_of),
        "hint": r.hint(),
    });
    if let Some(m) = &r.ml {
        let deviations: Map<String, Value> = r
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
            "downweighted_lines": line_of(&m.downweighted),
            "excluded": m.excluded,
            "rms_whitened": m.rms_whitened,
            "consistency": m.consistency,
            "standard_deviations": deviations,
        });
    }
    out
}

/// The standard deviations of `X` (child `camera`) or `Y` (the other frame),
/// `[θ (rad); ρ (m)]`.
pub fn sigma(m: &ml::MlReport, child: &str) -> armcal_geometry::Vector6<f64> {
    if child == "camera" {
        m.sigma_x()
    } else {
        m.sigma_y()
    }
}

/// `misfit`: the estimate's RMS loop misfit, every method's on the same data, the lowest, the
/// ratios, the outlier test and the verdict.
fn misfit(r: &HandEye, line_of: &dyn Fn(&[usize]) -> Vec<Option<usize>>) -> Value {
    let v = &r.verdict;
    let methods: Map<String, Value> = v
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
        let tests: Map<String, Value> = o
            .tests
            .iter()
            .map(|(m, t)| (m.name().to_string(), json!(t)))
            .collect();
        json!({
            "downweighted": o.downweighted,
            "downweighted_lines": line_of(&o.downweighted),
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
