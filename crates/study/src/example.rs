//! What one trial shows in detail: the figures of a single run (the paper's Figs. 7 and 8).

use armcal_problem::{Dataset, Problem, SolveReport};
use serde::{Deserialize, Serialize};

/// The convergence of each solver and the validation mismatch per point, of the study's
/// first trial at the noise factor nearest 1 (`example.json`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Example {
    /// The noise factor and trial it comes from.
    pub noise: f64,
    /// Its seed.
    pub seed: u64,
    /// Per solver: `(iteration, step)`, the step each solver's termination test looks at
    /// (`‖R(t+1) − R(t)‖` for `zhu2019`, the scaled step for `lm`).
    pub convergence: Vec<(String, Vec<(f64, f64)>)>,
    /// Per solver: the validation mismatch of each point (mm), before and after calibration.
    pub validation: Vec<(String, Vec<f64>, Vec<f64>)>,
}

impl Example {
    pub(crate) fn record(
        &mut self,
        solver: &str,
        report: &SolveReport,
        problem: &Problem,
        validation: Option<&Dataset>,
    ) {
        let steps = report
            .history
            .iter()
            .map(|h| (h.iteration as f64, h.step))
            .collect();
        self.convergence.push((solver.to_string(), steps));
        if let Some(v) = validation {
            let per_point = |values| {
                armcal_metrics::mismatches(problem, values, v)
                    .map(|m| m.iter().map(|x| x * 1e3).collect::<Vec<f64>>())
            };
            if let (Ok(before), Ok(after)) = (
                per_point(&problem.system.nominal),
                per_point(&report.values),
            ) {
                self.validation.push((solver.to_string(), before, after));
            }
        }
    }
}

impl Example {
    /// The example of a single run (`armcal run --out DIR`): each solver's report on the same
    /// data, with the validation set if there is one.
    pub fn of_run(
        seed: u64,
        problem: &Problem,
        validation: Option<&Dataset>,
        reports: &[(&str, &SolveReport)],
    ) -> Example {
        let mut example = Example {
            noise: 1.0,
            seed,
            ..Default::default()
        };
        for (name, report) in reports {
            example.record(name, report, problem, validation);
        }
        example
    }
}
