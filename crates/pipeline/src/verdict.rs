//! The quality verdict of a calibration: can its answer be trusted, and if not, why not.
//!
//! Three questions, the same for every solver:
//! 1. **Did the solve end?** A status other than `converged`/`inconsistent` (iteration limit,
//!    divergence, a singular system) is a failed solve: its estimate is not usable.
//! 2. **Do the residuals fit the stated noise?** The χ² test of [`Consistency`] (the solver's
//!    own, or, for a solver that does not assess its misfit, the same test on the whitened
//!    residuals of its estimate). A misfit above the bound is *inconsistent data*, with the
//!    rows that contribute most named.
//! 3. **Do the data determine every estimated parameter?** At the estimate, the whitened
//!    identification Jacobian (the one `lm` and the Cramér–Rao bound use) is equilibrated
//!    (each column scaled to unit norm, priors as rows) and its condition number `κ` taken over
//!    the directions the solver estimates. A direction whose singular value is below
//!    `1/`[`WEAK_CONDITION`] of the largest is weakly determined: its parameters are named with
//!    their σ. So are the directions only a prior fixes, and the directions the solver held
//!    because these data could not fix them (not those a constraint can never see, such as an
//!    optical axis's roll: those are "not estimated by design" and do not demote a verdict).
//!
//! The verdict is the first that applies: failed, inconsistent, weakly determined, trustworthy.

use armcal_graph::Values;
use armcal_problem::{Consistency, Dataset, Problem, SolveReport, Status};
use nalgebra::{DMatrix, SVD};
use serde::Serialize;

/// Condition numbers of the equilibrated identification Jacobian above this are weak: a
/// direction `10⁴` times less determined than the best one, i.e. its σ is at least `10⁴`
/// times the σ the data would give it if it were as well seen as the best.
pub const WEAK_CONDITION: f64 = 1e4;

/// How many of the worst rows an inconsistent verdict names.
pub const WORST_ROWS: usize = 5;

/// The verdict's kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum VerdictKind {
    /// Converged, consistent with the stated noise, every estimated parameter determined.
    Trustworthy,
    /// Consistent, but some parameters are determined weakly, only by a prior, or not at all.
    WeaklyDetermined,
    /// The misfit is far above the stated noise: the model, the data or the stated σ is wrong.
    InconsistentData,
    /// The data fit the stated noise, but this estimate is not at their optimum (a closed
    /// form's or an algebraic estimator's misfit above the bound that one Gauss–Newton step
    /// would bring within it): refine it with `lm`.
    Suboptimal,
    /// The solve did not end at a solution.
    Failed,
}

impl VerdictKind {
    /// The words the text report starts with.
    pub fn words(self) -> &'static str {
        match self {
            VerdictKind::Trustworthy => "trustworthy",
            VerdictKind::WeaklyDetermined => "weakly determined",
            VerdictKind::InconsistentData => "inconsistent data",
            VerdictKind::Suboptimal => "suboptimal estimate",
            VerdictKind::Failed => "failed",
        }
    }
}

/// A parameter the data determine weakly.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WeakParameter {
    /// The coordinate (`camera.pos_z`, `passive.link2.beta`) or direction name.
    pub parameter: String,
    /// Its standard deviation in `unit`, when estimated.
    pub sigma: Option<f64>,
    /// `deg` or `mm`, or empty without a σ.
    pub unit: String,
    /// Why: `ill-conditioned`, `prior only`, `not determined by these data (held)`.
    pub reason: String,
}

/// A data row's contribution to the misfit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorstRow {
    /// The block's name.
    pub block: String,
    /// The virtual constraint (`constraint` column).
    pub constraint: u32,
    /// The 1-based line of the data file (0 when simulated).
    pub source_line: usize,
    /// The row's 0-based index in the dataset.
    pub row: usize,
    /// The whitened residual norm `‖r/σ‖` (in standard deviations).
    pub sigmas: f64,
}

/// See the module documentation (its source file).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// The kind.
    pub kind: VerdictKind,
    /// One line for a person.
    pub summary: String,
    /// The χ² test of the misfit against the stated noise.
    pub chi_square: Option<Consistency>,
    /// The condition number of the equilibrated identification Jacobian over the estimated
    /// directions (`None` when it could not be computed).
    pub condition_number: Option<f64>,
    /// The weakly determined parameters.
    pub weak: Vec<WeakParameter>,
    /// The rows with the largest whitened residuals (always listed; named in the summary of
    /// an inconsistent verdict).
    pub worst_rows: Vec<WorstRow>,
    /// The rows a robust loss down-weights to less than half (`ρ'(‖r/σ‖²) < ½`), in data
    /// order: the rows the solve treated as outliers (listed for solvers that apply the loss:
    /// those whose χ² test left outliers out).
    pub downweighted: Vec<WorstRow>,
    /// The χ² statistic one Gauss–Newton step from the estimate would reach (the data's
    /// optimum, to first order; robust losses and priors left out): when it is within the
    /// bound and the estimate's is not, the estimator, not the data, falls short.
    pub optimum_statistic: Option<f64>,
    /// Why the estimate cannot be the measured system though it may fit the residuals (a
    /// reversed camera axis), per block: such a solve is `inconsistent`.
    pub implausible: Vec<String>,
}

/// The verdict on `report`, a solve of `problem` on `data` (see the module documentation,
/// its source file, and `docs/robustness.md`). Standard deviations are in degrees and millimetres (radians and
/// metres for kinematic parameters' own units are converted alike), whatever the scenario's
/// units, as `armcal observe` gives them.
pub fn verdict(problem: &Problem, data: &Dataset, report: &SolveReport) -> Verdict {
    let rows = row_misfits(problem, data, &report.values);
    // Only a solver whose own test left outliers out applied the loss (zhu2019 and the closed
    // forms ignore it).
    let robust_fit = report.consistency.is_some_and(|c| c.outliers > 0);
    let downweighted: Vec<WorstRow> = data
        .rows
        .iter()
        .zip(&rows)
        .filter(|(row, (w, _))| {
            robust_fit
                && problem.constraints.get(row.block).is_some_and(|c| {
                    c.weighting().loss.evaluate(w.sigmas * w.sigmas).1 < DOWNWEIGHTED
                })
        })
        .map(|(_, (w, _))| w.clone())
        .collect();
    let mut worst: Vec<WorstRow> = rows.iter().map(|(w, _)| w.clone()).collect();
    worst.sort_by(|a, b| b.sigmas.total_cmp(&a.sigmas));
    worst.truncate(WORST_ROWS);
    let kinematics = estimates_kinematics(problem, &report.values);
    // The whitened residuals in the order of the identification Jacobian's rows: block by
    // block, each block's rows in data order.
    let residuals: Vec<f64> = (0..problem.constraints.len())
        .flat_map(|c| {
            data.rows
                .iter()
                .zip(&rows)
                .filter(move |(row, _)| row.block == c)
                .flat_map(|(_, (_, r))| r.iter().copied())
        })
        .collect();
    let conditioning = conditioning(problem, data, &report.values, kinematics, &residuals);
    let chi_square = report.consistency.or_else(|| {
        // The same test on the estimate's residuals, for solvers that do not assess them.
        let statistic: f64 = residuals.iter().map(|r| r * r).sum();
        let parameters = conditioning.as_ref().map_or(0, |c| c.estimated);
        (!residuals.is_empty())
            .then(|| Consistency::chi_square(statistic, residuals.len(), parameters))
    });
    let optimum_statistic = conditioning.as_ref().and_then(|c| c.optimum_statistic);
    let mut weak = conditioning
        .as_ref()
        .map(|c| c.weak(&problem.system))
        .unwrap_or_default();
    weak.extend(held_by_data(problem, report));

    let above = report.status == Status::Inconsistent || chi_square.is_some_and(|c| !c.consistent);
    let reachable = match (chi_square, optimum_statistic) {
        (Some(c), Some(opt)) => !c.consistent && opt <= c.threshold,
        _ => false,
    };
    let test = |c: &Consistency| {
        format!(
            "χ² = {} over {} degrees of freedom, above the {:.1}% bound {} of the stated noise",
            significant(c.statistic, 4),
            c.dof,
            100.0 * (1.0 - c.level),
            significant(c.threshold, 4)
        )
    };
    let implausible = problem.implausible(data, &report.values);
    let (kind, summary) = if !matches!(report.status, Status::Converged | Status::Inconsistent) {
        (
            VerdictKind::Failed,
            format!(
                "failed: the solve ended {} ({}); its estimate is not usable",
                status_words(report.status),
                report.termination
            ),
        )
    } else if !implausible.is_empty() {
        (
            VerdictKind::InconsistentData,
            format!(
                "inconsistent data: the estimate cannot be the system that measured them: {}",
                implausible.join("; ")
            ),
        )
    } else if above && reachable {
        let c = chi_square.as_ref().map(test).unwrap_or_default();
        (
            VerdictKind::Suboptimal,
            format!(
                "suboptimal estimate: {c}, but the data fit it at their optimum (χ² ≈ {} one Gauss–Newton step away): refine with `lm`",
                significant(optimum_statistic.unwrap_or(f64::NAN), 4)
            ),
        )
    } else if above {
        let c = chi_square.as_ref().map(test).unwrap_or_default();
        let named: Vec<String> = worst.iter().map(describe_row).collect();
        (
            VerdictKind::InconsistentData,
            format!(
                "inconsistent data: {c}; the worst rows: {}",
                named.join(", ")
            ),
        )
    } else if conditioning.is_none() {
        // Without the identification analysis nothing says the parameters are determined.
        (
            VerdictKind::WeaklyDetermined,
            "weakly determined: the identification Jacobian could not be analysed at the estimate, so no parameter is known to be determined".to_string(),
        )
    } else if !weak.is_empty() {
        let mut named: Vec<String> = weak.iter().take(NAMED).map(describe_weak).collect();
        if weak.len() > NAMED {
            named.push(format!("and {} more", weak.len() - NAMED));
        }
        (
            VerdictKind::WeaklyDetermined,
            format!("weakly determined: {}", named.join("; ")),
        )
    } else {
        let fit = match chi_square {
            Some(c) if c.dof > 0 => format!(
                "misfit consistent with the stated noise (χ² = {} ≤ {} over {} degrees of freedom)",
                significant(c.statistic, 4),
                significant(c.threshold, 4),
                c.dof
            ),
            _ => "no redundancy to test the misfit".to_string(),
        };
        let condition = conditioning.as_ref().map_or(String::new(), |c| {
            format!(
                ", every estimated parameter determined (condition number {})",
                significant(c.kappa, 3)
            )
        });
        (
            VerdictKind::Trustworthy,
            format!("trustworthy: {fit}{condition}"),
        )
    };
    let summary = if downweighted.is_empty() {
        summary
    } else {
        let named: Vec<String> = downweighted.iter().take(NAMED).map(describe_row).collect();
        let more = if downweighted.len() > NAMED {
            format!(" and {} more", downweighted.len() - NAMED)
        } else {
            String::new()
        };
        format!(
            "{summary}; {} of {} rows down-weighted by the robust loss as outliers: {}{more}",
            downweighted.len(),
            data.rows.len(),
            named.join(", ")
        )
    };
    Verdict {
        kind,
        summary,
        downweighted,
        chi_square,
        condition_number: conditioning.map(|c| c.kappa),
        weak,
        worst_rows: worst,
        optimum_statistic,
        implausible,
    }
}

/// A row whose robust weight `ρ'` falls below this is reported down-weighted (the χ² test's
/// outliers, [`armcal_problem::OUTLIER_WEIGHT`]).
pub const DOWNWEIGHTED: f64 = armcal_problem::OUTLIER_WEIGHT;

/// How many weak parameters (or down-weighted rows) the summary names (all are in the
/// verdict's lists).
const NAMED: usize = 6;

fn status_words(status: Status) -> &'static str {
    match status {
        Status::Converged => "converged",
        Status::MaxIterations => "at its iteration limit",
        Status::Diverged => "diverging",
        Status::NumericallySingular => "on a numerically singular system",
        Status::Inconsistent => "inconsistent",
    }
}

fn describe_row(w: &WorstRow) -> String {
    let line = if w.source_line > 0 {
        format!(" (file line {})", w.source_line)
    } else {
        format!(" (row {})", w.row)
    };
    format!(
        "block {} constraint {}{line}: {:.1}σ",
        w.block, w.constraint, w.sigmas
    )
}

fn describe_weak(w: &WeakParameter) -> String {
    match w.sigma {
        Some(s) => format!(
            "{} (σ {} {}, {})",
            w.parameter,
            significant(s, 3),
            w.unit,
            w.reason
        ),
        None => format!("{} ({})", w.parameter, w.reason),
    }
}

/// Each row's whitened residual norm and whitened residuals, at `values` (data order).
fn row_misfits(problem: &Problem, data: &Dataset, values: &Values) -> Vec<(WorstRow, Vec<f64>)> {
    let names = problem.block_names();
    data.rows
        .iter()
        .zip(armcal_problem::row_fits(problem, data, values))
        .enumerate()
        .map(|(index, (row, fit))| {
            let worst = WorstRow {
                block: names
                    .get(row.block)
                    .map_or_else(|| row.block.to_string(), |n| n.to_string()),
                constraint: row.line,
                source_line: row.source_line,
                row: index,
                sigmas: fit.squared.sqrt(),
            };
            // A row that could not be evaluated keeps its place in the Jacobian's order (its
            // misfit is infinite above).
            let whitened = if fit.whitened.is_empty() {
                vec![0.0; fit.dim]
            } else {
                fit.whitened
            };
            (worst, whitened)
        })
        .collect()
}

/// Whether the estimate moved the robots' kinematics (a solver that calibrates them).
fn estimates_kinematics(problem: &Problem, values: &Values) -> bool {
    !problem.system.kinematic_unknowns.is_empty() && values.chains != problem.system.nominal.chains
}

/// The equilibrated identification Jacobian's spectrum at the estimate.
struct Conditioning {
    kappa: f64,
    /// Estimated (not held) coordinates.
    estimated: usize,
    /// Weak directions: their coordinates (weight ≥ 0.3) with σ (SI) and the reason.
    weak: Vec<(String, Option<f64>, &'static str)>,
    /// `‖r‖² − ‖P_J·r‖²`: the misfit after one Gauss–Newton step (`P_J` the projection on the
    /// Jacobian's determined columns).
    optimum_statistic: Option<f64>,
}

impl Conditioning {
    /// The weak directions' coordinates, each σ in degrees or millimetres as its kind
    /// ([`System::coordinate_kind`](armcal_problem::System::coordinate_kind)) says.
    fn weak(&self, system: &armcal_problem::System) -> Vec<WeakParameter> {
        self.weak
            .iter()
            .map(|(name, sigma, reason)| {
                let angle =
                    system.coordinate_kind(name) == Some(armcal_kinematics::ParamKind::Angle);
                WeakParameter {
                    parameter: name.clone(),
                    sigma: sigma.map(|s| if angle { s.to_degrees() } else { s * 1e3 }),
                    unit: if angle { "deg" } else { "mm" }.to_string(),
                    reason: reason.to_string(),
                }
            })
            .collect()
    }
}

fn conditioning(
    problem: &Problem,
    data: &Dataset,
    values: &Values,
    kinematics: bool,
    residuals: &[f64],
) -> Option<Conditioning> {
    let info = armcal_lm::identification_unchecked(problem, data, values, kinematics).ok()?;
    let n = info.names.len();
    if n == 0 {
        return None;
    }
    let optimum_statistic = (residuals.len() == info.jacobian.nrows() && residuals.len() > n)
        .then(|| {
            let svd = SVD::new(info.jacobian.clone(), true, false);
            let u = svd.u.as_ref()?;
            let smax = svd.singular_values.max();
            let r = nalgebra::DVector::from_column_slice(residuals);
            let explained: f64 = (0..svd.singular_values.len())
                .filter(|k| svd.singular_values[*k] > 1e-9 * smax)
                .map(|k| u.column(k).dot(&r).powi(2))
                .sum();
            Some((r.norm_squared() - explained).max(0.0))
        })
        .flatten();
    let mut j = DMatrix::zeros(info.jacobian.nrows() + n, n);
    j.rows_mut(0, info.jacobian.nrows())
        .copy_from(&info.jacobian);
    for (c, p) in info.prior_precision.iter().enumerate() {
        j[(info.jacobian.nrows() + c, c)] = p.sqrt();
    }
    for mut col in j.column_iter_mut() {
        let norm = col.norm();
        if norm > 0.0 {
            col /= norm;
        }
    }
    let svd = SVD::new(j, false, true);
    let v_t = svd.v_t.as_ref()?;
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|a, b| svd.singular_values[*b].total_cmp(&svd.singular_values[*a]));
    let held = info.null_space.len();
    let estimated = n.saturating_sub(held);
    if estimated == 0 {
        return None;
    }
    let s = |k: usize| svd.singular_values[order[k]];
    let smax = s(0);
    let kappa = smax / s(estimated - 1);
    let mut weak = Vec::new();
    let named = |name: &String, reason: &'static str, weak: &mut Vec<_>| {
        if !weak
            .iter()
            .any(|(n, _, _): &(String, Option<f64>, &str)| n == name)
        {
            weak.push((name.clone(), info.sigma(name), reason));
        }
    };
    for &k in order.iter().take(estimated) {
        if svd.singular_values[k] * WEAK_CONDITION >= smax {
            continue;
        }
        let row = v_t.row(k);
        for (c, w) in row.iter().enumerate() {
            if w.abs() >= 0.3 {
                named(&info.names[c], "ill-conditioned", &mut weak);
            }
        }
    }
    // Directions only a prior fixes.
    for d in &info.data_null_space {
        for (name, w) in &d.weights {
            if w.abs() >= 0.3 && !info.in_null_space(name) {
                named(name, "fixed by its prior alone", &mut weak);
            }
        }
    }
    Some(Conditioning {
        kappa: if kappa.is_finite() {
            kappa
        } else {
            f64::INFINITY
        },
        estimated,
        weak,
        optimum_statistic,
    })
}

/// The directions the solver held because these data could not fix them: its unobservable
/// directions less those the constraints declare (never visible) and the gauges.
fn held_by_data(problem: &Problem, report: &SolveReport) -> Vec<WeakParameter> {
    let structural: Vec<String> = armcal_lm::structural_unobservables(problem)
        .into_iter()
        .map(|u| u.parameter)
        .collect();
    let gauges: Vec<String> = armcal_problem::Coverage::of(problem)
        .map(|c| {
            c.gauges
                .iter()
                .map(|g| armcal_lm::gauge_unobservable(problem, g).parameter)
                .collect()
        })
        .unwrap_or_default();
    report
        .unobservable
        .iter()
        .filter(|u| !structural.contains(&u.parameter) && !gauges.contains(&u.parameter))
        .map(|u| WeakParameter {
            parameter: u.parameter.clone(),
            sigma: None,
            unit: String::new(),
            reason: "not determined by these data (held at nominal)".into(),
        })
        .collect()
}

/// `v` to `digits` significant digits, in scientific notation when very large or small.
fn significant(v: f64, digits: usize) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    // The magnitude after rounding (0.09999 to three digits is 0.100, not 0.1000).
    let rounded: f64 = format!("{:.*e}", digits.saturating_sub(1), v)
        .parse()
        .unwrap_or(v);
    let magnitude = rounded.abs().log10().floor() as i32;
    if !(-4..6).contains(&magnitude) {
        return format!("{:.*e}", digits.saturating_sub(1), v);
    }
    let decimals = (digits as i32 - 1 - magnitude).max(0) as usize;
    format!("{rounded:.decimals$}")
}
