//! The study's figures: error against noise with the bound, the distribution of each error per
//! solver, and the example trial's convergence (Fig. 7) and validation (Fig. 8).

use armcal_plots::{Figure, Series};
use serde_json::Value;

use crate::summary::is_error;
use crate::{BOUND, StudyError, StudyRun};

/// A drawn figure with its file stem and caption.
pub(crate) struct Drawn {
    pub stem: String,
    pub caption: String,
    pub figure: Figure,
}

/// `active.base.pos_mm` → (`active.base position`, `mm`), for titles and axis labels.
fn describe(quantity: &str) -> (String, &'static str) {
    let (name, kind) = quantity.rsplit_once('.').unwrap_or((quantity, ""));
    let (what, unit) = match kind {
        "rot_deg" => ("rotation error", "°"),
        "pos_mm" => ("position error", "mm"),
        "axis_deg" => ("axis direction error", "°"),
        "perp_mm" => ("position error across the axis", "mm"),
        _ => ("", ""),
    };
    (format!("{name} {what}"), unit)
}

fn file_stem(prefix: &str, quantity: &str) -> String {
    format!("{prefix}_{}", quantity.replace(['.', '/', ' '], "_"))
}

fn failed(stem: &str, e: armcal_plots::PlotError) -> StudyError {
    StudyError::Figure {
        name: stem.to_string(),
        message: e.to_string(),
    }
}

/// Every figure of a study.
pub(crate) fn draw(study: &StudyRun, summary: &Value) -> Result<Vec<Drawn>, StudyError> {
    let levels = summary["levels"].as_array().cloned().unwrap_or_default();
    let spec = &study.spec;
    let mut quantities: Vec<String> = Vec::new();
    for r in &study.rows {
        if is_error(&r.quantity) && r.solver != BOUND && !quantities.contains(&r.quantity) {
            quantities.push(r.quantity.clone());
        }
    }
    let mut out = Vec::new();
    for q in &quantities {
        let (title, unit) = describe(q);
        // RMS error against the noise factor, per solver, and the bound.
        let solvers: Vec<Series> = spec
            .solvers
            .iter()
            .map(|s| {
                let points: Vec<(f64, f64)> = levels
                    .iter()
                    .filter_map(|l| {
                        let rms = l["solvers"][s]["quantities"][q]["rms"].as_f64()?;
                        Some((l["noise"].as_f64()?, rms))
                    })
                    .collect();
                Series::new(s.clone(), points)
            })
            .collect();
        let bound_points: Vec<(f64, f64)> = levels
            .iter()
            .filter_map(|l| Some((l["noise"].as_f64()?, l["bound"][q]["rms_sigma"].as_f64()?)))
            .collect();
        let bound = Series::new("Cramér–Rao bound", bound_points);
        let stem = file_stem("noise", q);
        let figure = armcal_plots::error_vs_noise(
            &format!("{title} against noise"),
            "noise factor (× the scenario's σ)",
            &format!("RMS error ({unit})"),
            &solvers,
            (!bound.points.is_empty()).then_some(&bound),
        )
        .map_err(|e| failed(&stem, e))?;
        out.push(Drawn {
            caption: format!(
                "RMS {title} over {} trials per noise level, per solver; dashed: the Cramér–Rao \
                 bound (the RMS of each trial's predicted standard deviation).",
                spec.trials
            ),
            stem,
            figure,
        });

        // The distribution at the example level.
        let level = crate::run::example_level(&spec.noise);
        let groups: Vec<(String, Vec<f64>)> = spec
            .solvers
            .iter()
            .map(|s| {
                let values = study
                    .rows
                    .iter()
                    .filter(|r| r.noise == level && r.solver == *s && r.quantity == *q)
                    .map(|r| r.value)
                    .collect();
                (s.clone(), values)
            })
            .collect();
        let reference = levels
            .iter()
            .find(|l| l["noise"].as_f64() == Some(level))
            .and_then(|l| l["bound"][q]["rms_sigma"].as_f64());
        let stem = file_stem("distribution", q);
        let figure = armcal_plots::distribution(
            &format!("{title} at noise factor {level}"),
            &format!("error ({unit})"),
            &groups,
            reference.map(|r| ("Cramér–Rao bound (RMS)", r)),
        )
        .map_err(|e| failed(&stem, e))?;
        out.push(Drawn {
            caption: format!(
                "Distribution of the {title} over the trials at noise factor {level}: median, \
                 quartiles, whiskers at 1.5 IQR, outliers; dashed: the bound's RMS."
            ),
            stem,
            figure,
        });
    }

    if let Some(example) = &study.example {
        out.extend(example_figures(example)?);
    }
    Ok(out)
}

/// The example trial's figures: each solver's convergence (Fig. 7) and, with a validation
/// set, the first solver's mismatch per validation point (Fig. 8).
fn example_figures(example: &crate::Example) -> Result<Vec<Drawn>, StudyError> {
    let mut out = Vec::new();
    let series: Vec<Series> = example
        .convergence
        .iter()
        .map(|(s, steps)| Series::new(s.clone(), steps.clone()))
        .collect();
    let figure = armcal_plots::convergence(
        "Convergence of the example trial (cf. the paper's Fig. 7)",
        "step (‖R(t+1) − R(t)‖ for zhu2019)",
        &series,
    )
    .map_err(|e| failed("convergence", e))?;
    out.push(Drawn {
        stem: "convergence".into(),
        caption: format!(
            "The step each solver's termination test looks at, per iteration, in trial 0 \
             (seed {}) at noise factor {}.",
            example.seed, example.noise
        ),
        figure,
    });
    if let Some((solver, before, after)) = example.validation.first() {
        let labels: Vec<String> = (1..=before.len()).map(|i| i.to_string()).collect();
        let figure = armcal_plots::before_after(
            &format!("Validation mismatch per point, {solver} (cf. the paper's Fig. 8)"),
            "mismatch (mm)",
            &labels,
            before,
            after,
        )
        .map_err(|e| failed("validation", e))?;
        out.push(Drawn {
            stem: "validation".into(),
            caption: format!(
                "Mismatch of each validation point before (nominal values) and after \
                 calibration by {solver}, trial 0 (seed {}) at noise factor {}.",
                example.seed, example.noise
            ),
            figure,
        });
    }
    Ok(out)
}

/// The figures of a single run (`armcal run --out DIR`): the convergence and validation of
/// each solver.
pub fn run_figures(example: &crate::Example) -> Result<Vec<(String, Figure)>, StudyError> {
    Ok(example_figures(example)?
        .into_iter()
        .map(|d| (d.stem, d.figure))
        .collect())
}
