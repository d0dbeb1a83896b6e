//! The two commands' work as library calls: the observability of a scenario's poses, and a
//! design with the random choice it is compared with.

use armcal_problem::Dataset;
use armcal_scenario::Scenario;
use serde::Serialize;

use crate::{Design, DesignError, DesignSpec, Observability, Pool, PoolSpec};

/// The observability of `data` (or, without data, of the scenario's simulated measurements)
/// at the scenario's nominal values: what is known before calibration.
///
/// # Errors
/// No data and no `[simulation]`, a simulation that fails, or an analysis that fails.
pub fn observe(scenario: &Scenario, data: Option<&Dataset>) -> Result<Observability, DesignError> {
    let simulated;
    let data = match data {
        Some(d) => d,
        None => {
            if scenario.simulation.is_none() {
                return Err(DesignError::NoSimulation(
                    scenario.path.display().to_string(),
                ));
            }
            simulated = armcal_pipeline::simulate(scenario)
                .map_err(|e| DesignError::Candidates(e.to_string()))?;
            &simulated.measurements.dataset
        }
    };
    Observability::of(&scenario.problem, data, &scenario.problem.system.nominal)
}

/// A design beside a random choice of the same size from the same candidates.
#[derive(Debug, Clone, Serialize)]
pub struct Planned {
    /// Candidate lines generated.
    pub candidates: usize,
    /// Candidates rejected, by reason.
    pub rejections: std::collections::BTreeMap<String, usize>,
    /// The design.
    pub design: Design,
    /// Its rows, on the nominal system (what `armcal design --out` writes).
    #[serde(skip)]
    pub chosen: Dataset,
    /// Their observability at the nominal values.
    pub chosen_observability: Observability,
    /// The random choice's rows.
    #[serde(skip)]
    pub random: Dataset,
    /// Its observability.
    pub random_observability: Observability,
}

/// Generates the candidates of `scenario`, designs, and analyses the design and a random
/// choice of the same size.
///
/// # Errors
/// As [`Pool::generate`], [`crate::design`] and [`Observability::of`].
pub fn plan(
    scenario: &Scenario,
    pool: &PoolSpec,
    spec: &DesignSpec,
) -> Result<Planned, DesignError> {
    let pool = Pool::generate(scenario, pool)?;
    let design = crate::design(&pool, spec)?;
    let chosen = pool.dataset(&design.choice);
    let random = pool.dataset(&design.baseline);
    let nominal = &scenario.problem.system.nominal;
    let chosen_observability = Observability::of(&scenario.problem, &chosen, nominal)?;
    let random_observability = Observability::of(&scenario.problem, &random, nominal)?;
    Ok(Planned {
        candidates: pool.lines.len(),
        rejections: pool.rejections.clone(),
        design,
        chosen,
        chosen_observability,
        random,
        random_observability,
    })
}

/// The text `armcal observe` prints: the indices, the criteria, the predicted standard
/// deviations and the unobservable directions.
pub fn observability_text(o: &Observability) -> String {
    let mut s = String::new();
    let f = |v: Option<f64>| v.map_or("singular".to_string(), |v| format!("{v:.6e}"));
    s += &format!(
        "{} residual rows, {} free coordinates (angles scaled by ℓ = {:.3} m)\n",
        o.rows,
        o.names.len(),
        o.length_scale_m
    );
    let i = &o.indices;
    s += &format!(
        "indices  O1 {:.6e}  O2 {:.6e}  O3 {:.6e}  O4 {:.6e}  O5 {:.6e}\n",
        i.o1, i.o2, i.o3, i.o4, i.o5
    );
    s += &format!(
        "criteria D (log det M) {}  A (trace M⁻¹, m²) {}  E (λ_min M, 1/m²) {}\n",
        f(o.criteria.log_det),
        f(o.criteria.trace_inverse),
        f(o.criteria.min_eigenvalue)
    );
    s += "predicted standard deviation (Cramér–Rao bound at the stated noise):\n";
    for p in o.quantities.iter().chain(&o.sigmas) {
        match p.sigma {
            Some(v) => s += &format!("  {:<32} {v:>12.6} {}\n", p.name, p.unit),
            None => s += &format!("  {:<32} {:>12} (unobservable)\n", p.name, "—"),
        }
    }
    if o.unobservable.is_empty() {
        s += "unobservable directions: none\n";
    } else {
        s += "unobservable directions:\n";
        for d in &o.unobservable {
            let coords: Vec<String> = d
                .coordinates
                .iter()
                .map(|(n, w)| format!("{w:+.3}·{n}"))
                .collect();
            s += &format!(
                "  {} (relative singular value {:.1e})\n",
                coords.join(" "),
                d.relative_singular_value
            );
        }
    }
    s
}

/// The text `armcal design` prints: the design's indices and predicted standard deviations
/// beside the random choice's.
pub fn comparison_text(planned: &Planned, criterion: &str) -> String {
    let (d, r) = (&planned.chosen_observability, &planned.random_observability);
    let mut s = String::new();
    let rejected: usize = planned.rejections.values().sum();
    s += &format!(
        "{} candidates ({} rejected{}); design by {criterion}, best start: {}\n",
        planned.candidates,
        rejected,
        if planned.rejections.is_empty() {
            String::new()
        } else {
            format!(
                ": {}",
                planned
                    .rejections
                    .iter()
                    .map(|(k, v)| format!("{v} {k}"))
                    .collect::<Vec<_>>()
                    .join("; ")
            )
        },
        planned.design.start
    );
    if let Some(x) = &planned.design.relaxation {
        s += &format!(
            "relaxation (eq. 15 depths): bound {:.6e}, rounded {:.6e}, exact {:.6e} ({} iterations); design {:.6e}\n",
            x.bound, x.rounded, x.exact, x.iterations, planned.design.loss
        );
    }
    if let Some(note) = &planned.design.relaxation_note {
        s += &format!("relaxation: none ({note}); exchange from greedy and random starts\n");
    }
    s += &format!(
        "{:<32} {:>14} {:>14} {:>7}\n",
        "", "designed", "random", "ratio"
    );
    let row = |name: &str, a: f64, b: f64| {
        let ratio = if b != 0.0 {
            format!("{:.3}", a / b)
        } else {
            "—".to_string()
        };
        format!("{name:<32} {a:>14.6e} {b:>14.6e} {ratio:>7}\n")
    };
    for (name, a, b) in [
        ("O1", d.indices.o1, r.indices.o1),
        ("O2", d.indices.o2, r.indices.o2),
        ("O3", d.indices.o3, r.indices.o3),
        ("O4", d.indices.o4, r.indices.o4),
        ("O5", d.indices.o5, r.indices.o5),
    ] {
        s += &row(name, a, b);
    }
    for p in d.quantities.iter().chain(&d.sigmas) {
        let other = r.sigma(&p.name);
        match (p.sigma, other) {
            (Some(a), Some(b)) => s += &row(&format!("σ {} ({})", p.name, p.unit), a, b),
            _ => {
                s += &format!(
                    "{:<32} {:>14} {:>14}\n",
                    format!("σ {} ({})", p.name, p.unit),
                    p.sigma
                        .map_or("unobservable".into(), |v| format!("{v:.6e}")),
                    other.map_or("unobservable".into(), |v| format!("{v:.6e}"))
                )
            }
        }
    }
    s
}
