//! How well a pose set determines each parameter: the observability indices of kinematic
//! calibration, the design criteria, the predicted standard deviations (the Cramér–Rao bound
//! of the pose set for the scenario's stated noise) and the directions the data cannot fix.
//!
//! With `σ₁ ≥ … ≥ σ_L` the singular values of the whitened, scaled identification Jacobian
//! ([`crate::Scaling`]; `L` free coordinates, `m` residual rows), the indices compared by
//! Joubair & Bonev (2013) are
//!
//! | index | formula | after |
//! |---|---|---|
//! | O1 | `(σ₁σ₂…σ_L)^(1/L) / √m` | Borm & Menq (1991) |
//! | O2 | `σ_L / σ₁` (inverse condition number) | Driels & Pathre (1990) |
//! | O3 | `σ_L` (minimum singular value) | Nahvi, Hollerbach & Hayward (1994) |
//! | O4 | `σ_L² / σ₁` (noise amplification index) | Nahvi & Hollerbach (1996) |
//! | O5 | `1 / (1/σ₁ + … + 1/σ_L)` | Sun & Hollerbach (2008) |
//!
//! all larger for a better pose set; O1 is the D criterion's geometric mean per row, O5 is
//! related to A, O3 to E. They describe the data alone (no priors); the criteria and the
//! predicted standard deviations include the priors.

use armcal_graph::Values;
use armcal_lsq::Information;
use armcal_problem::{Dataset, Problem};
use nalgebra::DMatrix;
use serde::Serialize;

use crate::DesignError;
use crate::criterion::{Criterion, Objective, Part, Quantity, log_det, smallest_eigenvalue};
use crate::scaling::{Scaling, is_angle};

/// The five observability indices (see the module documentation (its source file)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Indices {
    /// Borm & Menq.
    pub o1: f64,
    /// Inverse condition number.
    pub o2: f64,
    /// Minimum singular value.
    pub o3: f64,
    /// Noise amplification index.
    pub o4: f64,
    /// Sun & Hollerbach.
    pub o5: f64,
}

impl Indices {
    /// The indices of the singular values `sv` of an `rows`-row Jacobian.
    pub fn of(sv: &[f64], rows: usize) -> Self {
        let l = sv.len();
        let (max, min) = (
            sv.iter().copied().fold(0.0, f64::max),
            sv.iter().copied().fold(f64::INFINITY, f64::min),
        );
        // NaN counts as singular.
        if l == 0 || rows == 0 || min.is_nan() || min <= 1e-12 * max {
            return Indices {
                o1: 0.0,
                o2: 0.0,
                o3: 0.0,
                o4: 0.0,
                o5: 0.0,
            };
        }
        let geometric = (sv.iter().map(|s| s.ln()).sum::<f64>() / l as f64).exp();
        Indices {
            o1: geometric / (rows as f64).sqrt(),
            o2: min / max,
            o3: min,
            o4: min * min / max,
            o5: 1.0 / sv.iter().map(|s| 1.0 / s).sum::<f64>(),
        }
    }
}

/// The D, A and E criteria of a pose set, in scaled coordinates; `None` where the information
/// matrix is singular.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Criteria {
    /// `log det M` (larger is better).
    pub log_det: Option<f64>,
    /// `trace M⁻¹` (m², smaller is better).
    pub trace_inverse: Option<f64>,
    /// `λ_min(M)` (1/m², larger is better).
    pub min_eigenvalue: Option<f64>,
}

/// The predicted standard deviation of one coordinate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Predicted {
    /// The coordinate (`active.base.pos_x`) or quantity (`active.base.translation`).
    pub name: String,
    /// Its standard deviation in `unit`; `None` when the data leave it undetermined.
    pub sigma: Option<f64>,
    /// `deg` or `mm`.
    pub unit: &'static str,
}

/// A direction the data cannot fix, by the coordinates it moves.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Unobservable {
    /// Its singular value relative to the largest (scaled as the rank analysis scales).
    pub relative_singular_value: f64,
    /// The coordinates it moves, with weights, largest first.
    pub coordinates: Vec<(String, f64)>,
}

/// What a pose set tells about the parameters (see the module documentation (its source file)).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Observability {
    /// Residual rows.
    pub rows: usize,
    /// The free coordinates.
    pub names: Vec<String>,
    /// The characteristic length of the scaling (m).
    pub length_scale_m: f64,
    /// Singular values of the whitened, scaled Jacobian, largest first.
    pub singular_values: Vec<f64>,
    /// O1–O5.
    pub indices: Indices,
    /// D, A, E.
    pub criteria: Criteria,
    /// Per coordinate.
    pub sigmas: Vec<Predicted>,
    /// Per unknown: its rotation's and translation's root-sum-square standard deviation
    /// (the c criterion's value, as a standard deviation).
    pub quantities: Vec<Predicted>,
    /// Directions the data cannot fix.
    pub unobservable: Vec<Unobservable>,
}

impl Observability {
    /// The analysis of `data` at `values` (the nominal system before calibration, the truth
    /// of a simulation for its Cramér–Rao bound), kinematic parameters included when the
    /// scenario frees them. Pose sets too small to calibrate from are analysed too: the
    /// analysis names what they leave free.
    ///
    /// # Errors
    /// [`DesignError::Analysis`] when the residuals cannot be evaluated or analysed.
    pub fn of(problem: &Problem, data: &Dataset, values: &Values) -> Result<Self, DesignError> {
        let info = armcal_lm::identification_unchecked(problem, data, values, true)
            .map_err(|e| DesignError::Analysis(e.to_string()))?;
        Ok(Self::from_information(problem, &info))
    }

    /// The analysis of an identification already computed.
    pub fn from_information(problem: &Problem, info: &Information) -> Self {
        let scaling = Scaling::of(problem, &info.names);
        let n = info.names.len();
        let j = scaled_jacobian(&info.jacobian, &scaling.scale);
        let mut singular_values: Vec<f64> = j.clone().singular_values().iter().copied().collect();
        singular_values.sort_by(|a, b| b.total_cmp(a));
        let indices = Indices::of(&singular_values, j.nrows());
        let m = information_matrix(&j, &info.prior_precision, &scaling.scale);
        let trace = Objective::new(&Criterion::A, &info.names, &scaling.scale)
            .ok()
            .map(|a| a.loss(&m))
            .filter(|v| v.is_finite());
        // Directions the rank analysis finds free make the information singular, whatever
        // rounding leaves in its smallest eigenvalue, unless priors fix them (the Bayesian
        // information of a scenario with priors on every free direction stays regular).
        let priors = info.prior_precision.iter().any(|&p| p > 0.0);
        let determined = info.data_null_space.is_empty() || priors;
        let criteria = Criteria {
            log_det: log_det(&m).filter(|_| determined),
            trace_inverse: trace.filter(|_| determined),
            min_eigenvalue: smallest_eigenvalue(&m).filter(|_| determined),
        };
        let unit = |name: &str| if is_angle(problem, name) { "deg" } else { "mm" };
        let to_unit = |name: &str, v: f64| {
            if is_angle(problem, name) {
                v.to_degrees()
            } else {
                v * 1e3
            }
        };
        let sigma_of = |name: &str| {
            (!info.in_data_null_space(name))
                .then(|| info.sigma(name))
                .flatten()
        };
        let sigmas = info
            .names
            .iter()
            .map(|name| Predicted {
                name: name.clone(),
                sigma: sigma_of(name).map(|s| to_unit(name, s)),
                unit: unit(name),
            })
            .collect();
        let mut quantities = Vec::new();
        for u in &problem.system.unknowns {
            for part in [Part::Rotation, Part::Translation] {
                let q = Quantity {
                    frame: u.name.clone(),
                    part,
                };
                let coords: Vec<&String> = info.names.iter().filter(|c| q.covers(c)).collect();
                if coords.is_empty() {
                    continue;
                }
                let sigma: Option<f64> = coords
                    .iter()
                    .map(|c| sigma_of(c).map(|s| s * s))
                    .sum::<Option<f64>>()
                    .map(|v| to_unit(coords[0], v.sqrt()));
                quantities.push(Predicted {
                    name: q.to_string(),
                    sigma,
                    unit: unit(coords[0]),
                });
            }
        }
        let unobservable = info
            .data_null_space
            .iter()
            .map(|d| Unobservable {
                relative_singular_value: d.relative_singular_value,
                coordinates: d.weights.clone(),
            })
            .collect();
        debug_assert_eq!(n, scaling.scale.len());
        Observability {
            rows: info.jacobian.nrows(),
            names: info.names.clone(),
            length_scale_m: scaling.length_m,
            singular_values,
            indices,
            criteria,
            sigmas,
            quantities,
            unobservable,
        }
    }

    /// The predicted standard deviation of a coordinate or quantity by name.
    pub fn sigma(&self, name: &str) -> Option<f64> {
        self.sigmas
            .iter()
            .chain(&self.quantities)
            .find(|p| p.name == name)
            .and_then(|p| p.sigma)
    }
}

/// `J·S⁻¹`: the Jacobian in scaled coordinates.
pub(crate) fn scaled_jacobian(j: &DMatrix<f64>, scale: &[f64]) -> DMatrix<f64> {
    let mut j = j.clone();
    for (c, s) in scale.iter().enumerate() {
        j.column_mut(c).unscale_mut(*s);
    }
    j
}

/// `J_sᵀJ_s + S⁻¹PS⁻¹` in scaled coordinates.
pub(crate) fn information_matrix(
    j_scaled: &DMatrix<f64>,
    prior_precision: &[f64],
    scale: &[f64],
) -> DMatrix<f64> {
    let mut m = j_scaled.tr_mul(j_scaled);
    for (i, (p, s)) in prior_precision.iter().zip(scale).enumerate() {
        m[(i, i)] += p / (s * s);
    }
    m
}
