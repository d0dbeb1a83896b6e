//! The estimation algorithm of section 5.

use std::time::Instant;

use armcal_geometry::{Iso3, Matrix3, Unit, Vector3, s2, skew, so3};
use armcal_graph::{Sample, Values};
use armcal_optical_axis::{OpticalAxis, fit_line};
use armcal_problem::{
    Dataset, DirectionKind, Iteration, Problem, ResidualStatistics, SolveError, SolveReport,
    Solver, SpecError, Status, Termination, Unobservable, Unsupported, check,
    estimated_coordinates,
};
use nalgebra::{Rotation3, Translation3, UnitQuaternion};
use serde::Deserialize;

use crate::{Layout, NAME};

/// Settings of the `zhu2019` solver (`[[solvers]] name = "zhu2019"`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    /// ε_R of section 5.1, step 6: stop when `‖R̄_P^A(t+1) − R̄_P^A(t)‖_F ≤ ε_R`.
    pub epsilon_r: f64,
    /// Iteration limit of the rotation estimation.
    pub max_iterations: usize,
    /// Singular values below `rank_tolerance · σ_max` count as zero (degenerate data).
    pub rank_tolerance: f64,
    /// Use eq. (25) as printed (a sum over the lines instead of their average). Only for
    /// demonstrating ERRATA 2: the iteration does not converge.
    pub printed_eq25: bool,
    /// Use eq. (29) as printed (`J_R = +[^P z_E×]`). Only for demonstrating ERRATA 3: the
    /// iteration diverges.
    pub printed_eq29: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            epsilon_r: 1e-12,
            max_iterations: 100,
            rank_tolerance: 1e-6,
            printed_eq25: false,
            printed_eq29: false,
        }
    }
}

/// The paper's two-stage solver.
///
/// ```
/// use armcal_zhu2019::{Settings, Zhu2019};
/// let solver = Zhu2019::new(Settings { epsilon_r: 1e-10, ..Settings::default() }).unwrap();
/// assert_eq!(solver.settings().max_iterations, 100);
/// assert!(Zhu2019::new(Settings { epsilon_r: -1.0, ..Settings::default() }).is_err());
/// ```
#[derive(Debug, Clone)]
pub struct Zhu2019 {
    settings: Settings,
}

impl Zhu2019 {
    /// A solver with checked settings.
    pub fn new(settings: Settings) -> Result<Self, SpecError> {
        check::positive("epsilon_r", settings.epsilon_r, "number")?;
        check::at_least_one("max_iterations", settings.max_iterations)?;
        check::fraction("rank_tolerance", settings.rank_tolerance)?;
        Ok(Zhu2019 { settings })
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }
}

/// A virtual line's points must spread along it (the standard deviation of their depths) by
/// at least this many times the block's stated alignment σ: below, they lie at one depth and
/// the fitted direction is the noise's. Real lines spread over tens of millimetres against a σ
/// of hundredths; an outlier across the line does not shrink the spread.
pub const MIN_DEPTH_SPREAD: f64 = 10.0;

/// One virtual line k: its fitted axis and the active flange orientation.
struct LineData {
    /// `μ_k` = `^P z_E^(k)`: the fitted axis in the passive base.
    mu: Vector3<f64>,
    /// `R_H^A(k)`: the active flange orientation (mean over the line's rows).
    r_a_h: Matrix3<f64>,
}

/// One row (i, k): a feature-point position and the active flange pose.
struct PointData {
    line: usize,
    /// `^P p_T^P` = `R_F^P·p_T^F + ^P p_F^P`.
    point: Vector3<f64>,
    /// `R_H^A`.
    r_a_h: Matrix3<f64>,
    /// `^A p_H^A`.
    p_a_h: Vector3<f64>,
}

impl Solver for Zhu2019 {
    fn name(&self) -> &str {
        NAME
    }

    fn supports(&self, problem: &Problem) -> Result<(), Unsupported> {
        Layout::find(problem, NAME).map(|_| ())
    }

    fn solve(
        &self,
        problem: &Problem,
        data: &Dataset,
        init: &Values,
    ) -> Result<SolveReport, SolveError> {
        let started = Instant::now();
        let layout = Layout::find(problem, NAME)?;
        let constraint = &problem.constraints[layout.constraint];
        problem.check(data)?;
        let data: &Dataset = &data.of_block(layout.constraint);
        let axis = constraint
            .as_any()
            .downcast_ref::<OpticalAxis>()
            .ok_or_else(|| Unsupported {
                solver: NAME.to_string(),
                reason: "the block is not an optical-axis constraint".into(),
            })?;
        let system = &problem.system;

        // Nominal T_A^P and T_E^H, oriented as the paper writes them.
        let y_init = init.unknowns[layout.y.0];
        let p_from_a_init = if layout.y_reversed {
            y_init.inverse()
        } else {
            y_init
        };
        let x_init = init.unknowns[layout.x.0];

        // The known parts of each row: the point in P, the flange in A.
        let mut points = Vec::with_capacity(data.rows.len());
        let mut lines = Vec::new();
        for (k, rows) in data.groups().values().enumerate() {
            let mut in_p = Vec::with_capacity(rows.len());
            let mut r_sum = Matrix3::zeros();
            let mut first_a_from_h = Iso3::identity();
            for (n, &i) in rows.iter().enumerate() {
                let sample: &Sample = &data.rows[i].sample;
                let p_from_point = system.graph.transform(layout.p, axis.point, init, sample)?;
                let a_from_h = system.graph.transform(layout.a, layout.h, init, sample)?;
                let finite = |t: &Iso3| t.to_homogeneous().iter().all(|x| x.is_finite());
                if !finite(&p_from_point) || !finite(&a_from_h) {
                    return Err(SolveError::Data(armcal_problem::DataError::BadRow {
                        location: data.locate(i),
                        message: "the joint values of this row give a non-finite pose".into(),
                    }));
                }
                if n == 0 {
                    first_a_from_h = a_from_h;
                }
                let r_a_h = a_from_h.rotation.to_rotation_matrix().into_inner();
                r_sum += r_a_h;
                in_p.push(p_from_point.translation.vector);
                points.push(PointData {
                    line: k,
                    point: p_from_point.translation.vector,
                    r_a_h,
                    p_a_h: a_from_h.translation.vector,
                });
            }
            // The camera as the nominal values place it orients the fitted line (away from it).
            let first = &points[points.len() - rows.len()];
            let camera_in_p = (p_from_a_init * first_a_from_h * x_init).translation.vector;
            let line = fit_line(&in_p, &camera_in_p).ok_or_else(|| {
                SolveError::Data(armcal_problem::DataError::BadRow {
                    location: data.locate(rows[0]),
                    message: "the feature points of this virtual constraint coincide: no line can be fitted".into(),
                })
            })?;
            // Points at one depth scatter by their noise alone: the fitted direction would be
            // the noise's. Their spread along the line must stand well above it.
            if line.spread < MIN_DEPTH_SPREAD * constraint.weighting().sigma {
                return Err(SolveError::Data(armcal_problem::DataError::BadRow {
                    location: data.locate(rows[0]),
                    message: format!(
                        "the feature points of virtual constraint {} lie at one depth (spread {:.4} mm along the fitted line, {:.4} mm across it, against a stated σ of {:.4} mm): \
                         its direction, ^P z_E of eq. (20), is not determined and with it the rotations {} and {}; \
                         place the point at distinct depths along the optical axis",
                        data.rows[rows[0]].line,
                        line.spread * 1e3,
                        line.rms * 1e3,
                        constraint.weighting().sigma * 1e3,
                        problem.system.unknowns[layout.y.0].name,
                        problem.system.unknowns[layout.x.0].name,
                    ),
                }));
            }
            let r_a_h = so3::project_to_rotation(&(r_sum / rows.len() as f64))
                .map(|r| r.into_inner())
                .unwrap_or(first.r_a_h);
            lines.push(LineData {
                mu: line.direction,
                r_a_h,
            });
        }

        let rotation =
            self.estimate_rotations(&lines, &p_from_a_init, &x_init, &layout, problem)?;
        let translation = self.estimate_translations(
            &points,
            &lines,
            &rotation,
            &p_from_a_init,
            &x_init,
            &layout,
            problem,
        )?;

        // Assemble the estimate, leaving unobservable directions at their nominal values.
        let r_p_a = Rotation3::from_matrix_unchecked(rotation.r_p_a);
        let p_from_a = Iso3::from_parts(
            Translation3::from(p_from_a_init.translation.vector + translation.delta_p_a),
            UnitQuaternion::from_rotation_matrix(&r_p_a.inverse()),
        );
        let z_nominal = x_init.rotation * Vector3::z_axis();
        let x_rotation =
            s2::minimal_rotation(&z_nominal, &Unit::new_normalize(rotation.z)) * x_init.rotation;
        let x = Iso3::from_parts(
            Translation3::from(x_init.translation.vector + translation.delta_p_e),
            x_rotation,
        );
        let mut values = init.clone();
        values.unknowns[layout.y.0] = if layout.y_reversed {
            p_from_a.inverse()
        } else {
            p_from_a
        };
        values.unknowns[layout.x.0] = x;

        // The whitened point-to-axis residuals at the estimate, for the consistency test.
        let residuals =
            ResidualStatistics::of_constraint(constraint.as_ref(), system, data, init, &values)?;
        let unobservable = constraint.unobservable(system);
        let parameters = estimated_coordinates(system, &[layout.x, layout.y], &unobservable);
        let report = SolveReport {
            solver: NAME.into(),
            status: rotation.status,
            termination: rotation.termination,
            iterations: rotation.history.len(),
            history: rotation.history,
            values,
            unobservable,
            residuals: Some(residuals),
            standard_deviations: Vec::new(),
            elapsed_secs: started.elapsed().as_secs_f64(),
            consistency: None,
            provenance: Vec::new(),
        };
        Ok(report.assessed_with(parameters))
    }
}

struct RotationEstimate {
    /// `R̄_P^A` at the end.
    r_p_a: Matrix3<f64>,
    /// `^H z̄_E` at the end.
    z: Vector3<f64>,
    status: Status,
    termination: Termination,
    history: Vec<Iteration>,
}

struct TranslationEstimate {
    /// `Δ^P p_A^P`.
    delta_p_a: Vector3<f64>,
    /// `Δ^H p_E^H`.
    delta_p_e: Vector3<f64>,
}

impl Zhu2019 {
    /// Section 5.1: the iterative estimation of `ΔR_P^A` and `Δ^H z_E`.
    fn estimate_rotations(
        &self,
        lines: &[LineData],
        p_from_a: &Iso3,
        x: &Iso3,
        layout: &Layout,
        problem: &Problem,
    ) -> Result<RotationEstimate, SolveError> {
        let s = &self.settings;
        let n = lines.len() as f64;
        // Step 1: t = 0, ΔR = 0; start from the nominal R̄_P^A = (R̄_A^P)ᵀ and ^H z̄_E.
        let mut r_p_a = p_from_a
            .rotation
            .inverse()
            .to_rotation_matrix()
            .into_inner();
        let mut z = x.rotation * Vector3::z();

        // J_R is constant (eq. 29, corrected sign: S(w)·z = −[z×]·w).
        let sign = if s.printed_eq29 { 1.0 } else { -1.0 };
        let j_r = faer::Mat::<f64>::from_fn(3 * lines.len(), 3, |r, c| {
            sign * skew(&lines[r / 3].mu)[(r % 3, c)]
        });
        let svd = j_r
            .thin_svd()
            .map_err(|_| degenerate("the SVD of J_R did not converge", vec![]))?;
        let sv = svd.S().column_vector();
        if sv[2] <= s.rank_tolerance * sv[0] {
            let w = Vector3::new(svd.V()[(0, 2)], svd.V()[(1, 2)], svd.V()[(2, 2)]);
            return Err(parallel_axes(w, &r_p_a, layout, problem));
        }
        // (J_RᵀJ_R)⁻¹J_Rᵀ of eq. (31), through the SVD.
        let solve_w = |rho: &[f64]| -> Vector3<f64> {
            let (u, v) = (svd.U(), svd.V());
            let mut w = Vector3::zeros();
            for j in 0..3 {
                let coeff: f64 = (0..rho.len()).map(|r| u[(r, j)] * rho[r]).sum::<f64>() / sv[j];
                w += Vector3::new(v[(0, j)], v[(1, j)], v[(2, j)]) * coeff;
            }
            w
        };
        let cost = |r_p_a: &Matrix3<f64>, z: &Vector3<f64>| -> f64 {
            lines
                .iter()
                .map(|l| (r_p_a.transpose() * l.r_a_h * z - l.mu).norm_squared())
                .sum()
        };
        let initial_cost = cost(&r_p_a, &z);

        let mut history = Vec::new();
        let mut rho = vec![0.0; 3 * lines.len()];
        for t in 1..=s.max_iterations {
            // Step 2, eq. (24): Δ^H z_E^(k) = (R_H^A)ᵀ·(R̄_P^A·^P z_E^(k) − R_H^A·^H z̄_E).
            let dz_sum: Vector3<f64> = lines
                .iter()
                .map(|l| l.r_a_h.transpose() * (r_p_a * l.mu - l.r_a_h * z))
                .sum();
            // Step 3, eq. (25) corrected: the average, not the sum (ERRATA 2).
            let dz = if s.printed_eq25 { dz_sum } else { dz_sum / n };
            z = (z + dz).normalize();
            // Step 4, eqs. (27)–(31): ρ_R^(k) = (R̄_P^A)ᵀ·R_H^A·^H z̄_E(t+1) − ^P z_E^(k); w = J_R⁺·ρ_R.
            for (k, l) in lines.iter().enumerate() {
                let rho_k = r_p_a.transpose() * l.r_a_h * z - l.mu;
                rho[3 * k..3 * k + 3].copy_from_slice(rho_k.as_slice());
            }
            let w = solve_w(&rho);
            // Step 5, eqs. (32)–(33): δR with sin θ = ‖w‖, R̄(t+1) = R̄(t)·δR (orthonormal).
            let delta_r = small_rotation(&w);
            let next = r_p_a * delta_r;
            let step = (next - r_p_a).norm();
            r_p_a = next;
            history.push(Iteration {
                iteration: t,
                step,
                cost: Some(cost(&r_p_a, &z)),
                quantities: [
                    ("w".to_string(), w.as_slice().to_vec()),
                    ("delta_z".to_string(), dz.as_slice().to_vec()),
                    ("z".to_string(), z.as_slice().to_vec()),
                ]
                .into_iter()
                .collect(),
            });
            // Step 6.
            if !step.is_finite() {
                return Ok(finish(
                    r_p_a,
                    z,
                    Status::Diverged,
                    "rotation_step",
                    step,
                    s.epsilon_r,
                    history,
                ));
            }
            if step <= s.epsilon_r {
                // A fixed point that fits the axes worse than the nominal values did is a
                // spurious one (e.g. the printed eq. 29 settles near a half-turn): not a solution.
                let status = if cost(&r_p_a, &z) > initial_cost {
                    Status::Diverged
                } else {
                    Status::Converged
                };
                return Ok(finish(
                    r_p_a,
                    z,
                    status,
                    "rotation_step",
                    step,
                    s.epsilon_r,
                    history,
                ));
            }
        }
        let last = history.last().map_or(f64::NAN, |h| h.step);
        let final_cost = cost(&r_p_a, &z);
        // A run that ends with a larger misfit than it started from has moved away from the
        // solution; say so rather than hand back a silently wrong answer.
        let status = if final_cost > initial_cost {
            Status::Diverged
        } else {
            Status::MaxIterations
        };
        Ok(finish(
            r_p_a,
            z,
            status,
            "max_iterations",
            last,
            s.epsilon_r,
            history,
        ))
    }

    /// Section 5.2: the SVD estimation of `Δ^P p_A^P` and `Δ^H p_E^H` (eqs. 9–12, 34–36).
    #[allow(clippy::too_many_arguments)]
    fn estimate_translations(
        &self,
        points: &[PointData],
        lines: &[LineData],
        rotation: &RotationEstimate,
        p_from_a: &Iso3,
        x: &Iso3,
        layout: &Layout,
        problem: &Problem,
    ) -> Result<TranslationEstimate, SolveError> {
        let r_a_p = rotation.r_p_a.transpose();
        let p_a = p_from_a.translation.vector;
        let p_e = x.translation.vector;
        // J_T^(i,k) = [μ_k×]·row(I, R_A^P·R_H^A) (eq. 10 without its stray p̄, ERRATA 4) and
        // ρ_T^(i,k) = [μ_k×]·(^P p_T^P − R_A^P·R_H^A·p̄_E^H − R_A^P·^A p_H^A − p̄_A^P) (eq. 11, ERRATA 5).
        let rows = 3 * points.len();
        let mut j = faer::Mat::<f64>::zeros(rows, 6);
        let mut rho = vec![0.0; rows];
        for (i, pt) in points.iter().enumerate() {
            let mu_x = skew(&lines[pt.line].mu);
            let m = r_a_p * pt.r_a_h;
            let block = [mu_x, mu_x * m];
            let r = mu_x * (pt.point - m * p_e - r_a_p * pt.p_a_h - p_a);
            for a in 0..3 {
                for b in 0..3 {
                    j[(3 * i + a, b)] = block[0][(a, b)];
                    j[(3 * i + a, 3 + b)] = block[1][(a, b)];
                }
                rho[3 * i + a] = r[a];
            }
        }
        let svd = j
            .thin_svd()
            .map_err(|_| degenerate("the SVD of J_T did not converge", vec![]))?;
        let sv = svd.S().column_vector();
        // J_T has rank 5 at most: its null space is (0, ^H z_E), the camera position along its
        // own axis. Eq. (36) inverts the nonzero singular values only, λ_i with i ≤ 5.
        let numerical_rank = (0..6)
            .filter(|&i| sv[i] > self.settings.rank_tolerance * sv[0])
            .count();
        if numerical_rank < 5 {
            let nulls = (numerical_rank..5)
                .map(|c| (0..6).map(|r| svd.V()[(r, c)]).collect::<Vec<_>>())
                .collect::<Vec<_>>();
            return Err(translation_degenerate(&nulls, rotation, x, layout, problem));
        }
        let (u, v) = (svd.U(), svd.V());
        let mut delta = [0.0; 6];
        for c in 0..5 {
            let coeff: f64 = (0..rows).map(|r| u[(r, c)] * rho[r]).sum::<f64>() / sv[c];
            for (r, d) in delta.iter_mut().enumerate() {
                *d += v[(r, c)] * coeff;
            }
        }
        Ok(TranslationEstimate {
            delta_p_a: Vector3::new(delta[0], delta[1], delta[2]),
            delta_p_e: Vector3::new(delta[3], delta[4], delta[5]),
        })
    }
}

/// `δR = I + sin θ·S(v) + (1 − cos θ)·S(v)²` with `sin θ = ‖w‖`, `v = w/‖w‖` (eq. 32).
fn small_rotation(w: &Vector3<f64>) -> Matrix3<f64> {
    let sin = w.norm();
    if sin < 1e-300 {
        return Matrix3::identity();
    }
    // sin θ > 1 has no angle; a quarter turn is the largest step eq. (32) can express.
    let sin = sin.min(1.0);
    let cos = (1.0 - sin * sin).sqrt();
    so3::rodrigues(&Unit::new_normalize(*w), sin, cos)
}

fn finish(
    r_p_a: Matrix3<f64>,
    z: Vector3<f64>,
    status: Status,
    reason: &str,
    value: f64,
    threshold: f64,
    history: Vec<Iteration>,
) -> RotationEstimate {
    RotationEstimate {
        r_p_a,
        z,
        status,
        termination: Termination::new(reason, value, threshold),
        history,
    }
}

fn degenerate(reason: &str, unobservable: Vec<Unobservable>) -> SolveError {
    SolveError::Degenerate {
        reason: reason.into(),
        unobservable,
    }
}

/// A unit axis as an array.
fn axis_of(v: &Vector3<f64>) -> [f64; 3] {
    let a = v.normalize();
    [a.x, a.y, a.z]
}

/// A direction `d` given in P (a rotation axis of `R_P^A`'s right perturbation, or a change of
/// `^P p_A^P`) as a unit axis in the child frame of the stored robot-robot unknown.
fn y_direction(d: &Vector3<f64>, r_p_a: &Matrix3<f64>, layout: &Layout) -> [f64; 3] {
    // Stored as P_from_A (child A): R_A^P·Exp(δ) = (R_P^A·Exp(w))ᵀ gives δ = −R_P^A·w, and a
    // translation change Δp (in P) is R_P^A·Δp in A. Stored as A_from_P (child P): the axis
    // is d itself, up to sign. Axes are reported up to sign.
    axis_of(&if layout.y_reversed { *d } else { r_p_a * d })
}

fn parallel_axes(
    w: Vector3<f64>,
    r_p_a: &Matrix3<f64>,
    layout: &Layout,
    problem: &Problem,
) -> SolveError {
    let y = &problem.system.unknowns[layout.y.0];
    let x = &problem.system.unknowns[layout.x.0];
    degenerate(
        "all optical axes are parallel: the rotation about their common direction is not determined",
        vec![
            Unobservable::along(
                &y.name,
                &y.parent_name,
                DirectionKind::Rotation,
                y_direction(&w, r_p_a, layout),
                "base-base rotation about the common direction of the optical axes",
            ),
            Unobservable::along(
                &y.name,
                &y.parent_name,
                DirectionKind::Translation,
                y_direction(&w, r_p_a, layout),
                "base-base translation along the common direction of the optical axes",
            ),
            Unobservable::along(
                &x.name,
                &x.parent_name,
                DirectionKind::Translation,
                [0.0, 0.0, 1.0],
                "camera position along its own optical axis",
            ),
        ],
    )
}

fn translation_degenerate(
    nulls: &[Vec<f64>],
    rotation: &RotationEstimate,
    x: &Iso3,
    layout: &Layout,
    problem: &Problem,
) -> SolveError {
    let y = &problem.system.unknowns[layout.y.0];
    let xu = &problem.system.unknowns[layout.x.0];
    let mut out = Vec::new();
    for null in nulls {
        let d_a = Vector3::new(null[0], null[1], null[2]);
        let d_e = Vector3::new(null[3], null[4], null[5]);
        let parts = [
            (
                y,
                y_direction(&d_a, &rotation.r_p_a, layout),
                d_a.norm(),
                "base-base translation",
            ),
            (
                xu,
                axis_of(&(x.rotation.inverse() * d_e)),
                d_e.norm(),
                "hand-eye translation",
            ),
        ];
        for (unknown, axis, weight, what) in parts {
            if weight > 0.1 {
                out.push(Unobservable::along(
                    &unknown.name,
                    &unknown.parent_name,
                    DirectionKind::Translation,
                    axis,
                    format!("{what} (a combination the virtual lines do not constrain)"),
                ));
            }
        }
    }
    degenerate("the translation equations (eq. 12) have rank below 5", out)
}
