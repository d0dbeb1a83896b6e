//! `report.md` and a self-contained `report.html` (the same text, the figures inlined).

use std::fmt::Write;
use std::path::Path;

use base64::Engine;
use serde_json::Value;

use crate::figures::Drawn;
use crate::summary::is_error;
use crate::{StudyError, StudyRun};

fn number(v: &Value) -> String {
    v.as_f64().map_or("—".into(), |x| format!("{x:.4}"))
}

/// The report's Markdown; figures referenced as `<stem>.svg`.
fn markdown(study: &StudyRun, summary: &Value, figures: &[Drawn]) -> String {
    let spec = &study.spec;
    let mut md = String::new();
    let _ = writeln!(md, "# Study of `{}`\n", study.scenario_name);
    let _ = writeln!(
        md,
        "{} trials per noise level × noise factors {} × solvers {}; trial *t* simulates from \
         seed {} + *t* (new poses, new noise, new true errors where the scenario draws them), \
         every solver on the same data. Made by armcal {} with\n\n```sh\n{}\n```\n",
        spec.trials,
        spec.noise
            .iter()
            .map(|f| f.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        spec.solvers
            .iter()
            .map(|s| format!("`{s}`"))
            .collect::<Vec<_>>()
            .join(", "),
        spec.seed,
        env!("CARGO_PKG_VERSION"),
        study.command
    );
    if let Some(d) = &spec.design {
        let select = d
            .select
            .map_or("the scenario's number of".to_string(), |k| k.to_string());
        let depths = if d.choose_stops {
            "the design choosing the depths"
        } else {
            "at eq. 15's depths"
        };
        let _ = match d.poses.as_str() {
            "random" => writeln!(
                md,
                "**Poses:** in each trial a random choice of {select} lines per block from {}                  candidates generated on the true system from the scenario's seed, at eq. 15's                  depths (the baseline of a designed study).
",
                d.candidates
            ),
            poses if poses.parse::<armcal_design::Criterion>().is_ok() => writeln!(
                md,
                "**Poses:** {select} lines per block designed by {poses} from {} candidates                  generated on the true system from the scenario's seed, {depths}, replayed in                  every trial (only the noise changes).
",
                d.candidates
            ),
            path => writeln!(
                md,
                "**Poses:** the design `{path}` (made for the nominal system), re-aligned on                  the true system in every trial.
"
            ),
        };
    }
    let levels = summary["levels"].as_array().cloned().unwrap_or_default();
    for level in &levels {
        let noise = level["noise"]
            .as_f64()
            .map_or("—".into(), |f| f.to_string());
        let _ = writeln!(md, "## Noise factor {noise}\n");
        let quantities: Vec<String> = level["bound"]
            .as_object()
            .map(|b| b.keys().filter(|q| is_error(q)).cloned().collect())
            .unwrap_or_default();
        let mut all: Vec<String> = quantities.clone();
        for s in &spec.solvers {
            if let Some(q) = level["solvers"][s]["quantities"].as_object() {
                for k in q.keys().filter(|k| is_error(k)) {
                    if !all.contains(k) {
                        all.push(k.clone());
                    }
                }
            }
        }
        let _ = write!(md, "| error (RMS) | Cramér–Rao bound |");
        for s in &spec.solvers {
            let _ = write!(md, " `{s}` | efficiency |");
        }
        let _ = write!(md, "\n|---|---:|");
        for _ in &spec.solvers {
            let _ = write!(md, "---:|---:|");
        }
        md.push('\n');
        for q in &all {
            let _ = write!(
                md,
                "| `{q}` | {} |",
                number(&level["bound"][q]["rms_sigma"])
            );
            for s in &spec.solvers {
                let solver = &level["solvers"][s];
                let _ = write!(
                    md,
                    " {} | {} |",
                    number(&solver["quantities"][q]["rms"]),
                    number(&solver["efficiency"][q])
                );
            }
            md.push('\n');
        }
        let _ = writeln!(
            md,
            "\nEfficiency: the bound's mean square over the solver's (1 is the best any \
             unbiased estimator can do). A bound of — : the data do not determine that quantity \
             on its own (it moves along a direction the analysis finds unobservable, e.g. with \
             the kinematics free), so it has no bound and no efficiency. Status and verdict over the trials:\n"
        );
        let counts = |v: &Value| {
            v.as_object()
                .map(|m| {
                    m.iter()
                        .map(|(k, v)| format!("{k} {v}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                })
                .unwrap_or_default()
        };
        for s in &spec.solvers {
            let solver = &level["solvers"][s];
            let _ = writeln!(
                md,
                "- `{s}`: {}; verdicts: {}",
                counts(&solver["status"]),
                counts(&solver["verdict"])
            );
        }
        if let Some(check) = level["bound_check"].as_object() {
            let _ = writeln!(
                md,
                "\nThe bound's own check: the Monte Carlo standard deviation of `{}`'s \
                 signed errors against the predicted σ (largest relative deviation {}).\n",
                check["solver"].as_str().unwrap_or_default(),
                number(&check["largest_relative_deviation"])
            );
            let _ = writeln!(
                md,
                "| coordinate | predicted σ | observed std | ratio |\n|---|---:|---:|---:|"
            );
            if let Some(c) = check["coordinates"].as_object() {
                for (q, v) in c {
                    let _ = writeln!(
                        md,
                        "| `{q}` | {} | {} | {} |",
                        number(&v["predicted_sigma"]),
                        number(&v["observed_std"]),
                        number(&v["ratio"])
                    );
                }
            }
        }
        md.push('\n');
    }
    let _ = writeln!(md, "## Figures\n");
    for f in figures {
        let _ = writeln!(md, "![{}]({}.svg)\n\n*{}*\n", f.stem, f.stem, f.caption);
    }
    let _ = writeln!(
        md,
        "## The scenario\n\n`{}`:\n\n```toml\n{}\n```",
        study.scenario_path,
        study.scenario_text.trim_end()
    );
    md
}

/// The HTML page: the Markdown rendered by pulldown-cmark, each figure's SVG inlined as a
/// data URI so the page needs no other file.
fn html(study: &StudyRun, md: &str, figures: &[Drawn]) -> String {
    use pulldown_cmark::{Event, Options, Parser, Tag};
    let engine = base64::engine::general_purpose::STANDARD;
    let events = Parser::new_ext(md, Options::ENABLE_TABLES).map(|event| match event {
        Event::Start(Tag::Image {
            link_type,
            dest_url,
            title,
            id,
        }) => {
            let stem = dest_url.trim_end_matches(".svg");
            let dest = figures
                .iter()
                .find(|f| f.stem == stem)
                .map(|f| format!("data:image/svg+xml;base64,{}", engine.encode(&f.figure.svg)))
                .unwrap_or_else(|| dest_url.to_string());
            Event::Start(Tag::Image {
                link_type,
                dest_url: dest.into(),
                title,
                id,
            })
        }
        other => other,
    });
    let mut body = String::new();
    pulldown_cmark::html::push_html(&mut body, events);
    let title = format!("Study of {}", study.scenario_name)
        .replace('&', "&amp;")
        .replace('<', "&lt;");
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{title}</title>\n\
         <style>\nbody {{ font-family: sans-serif; max-width: 60em; margin: 2em auto; padding: 0 1em; color: #222; }}\n\
         table {{ border-collapse: collapse; margin: 1em 0; }}\nth, td {{ border: 1px solid #ccc; padding: 0.2em 0.6em; }}\n\
         td {{ text-align: right; }} td:first-child {{ text-align: left; }}\nimg {{ max-width: 100%; }}\n\
         pre {{ background: #f6f6f6; padding: 0.8em; overflow-x: auto; }}\n</style>\n</head>\n<body>\n{body}</body>\n</html>\n"
    )
}

/// Writes `report.md` and `report.html` into `dir`.
pub(crate) fn write(
    dir: &Path,
    study: &StudyRun,
    summary: &Value,
    figures: &[Drawn],
) -> Result<(), StudyError> {
    let md = markdown(study, summary, figures);
    let path = dir.join("report.md");
    std::fs::write(&path, &md).map_err(|e| StudyError::io(&path, e))?;
    let path = dir.join("report.html");
    std::fs::write(&path, html(study, &md, figures)).map_err(|e| StudyError::io(&path, e))
}
