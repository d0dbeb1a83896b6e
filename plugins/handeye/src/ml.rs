//! Maximum likelihood over both noisy pose streams (`--method lm`).
//!
//! The stops close the loop `A_i·X·B_i = Y` with `A_i = T_base_gripper` (robot), `B_i =
//! T_camera_target` (camera), `X = T_gripper_camera`, `Y = T_base_target` (eye-in-hand; with
//! the robot poses inverted, eye-to-hand). Both streams are measured with noise, as right
//! perturbations `A_i = Ā_i·Exp(a_i)`, `B_i = B̄_i·Exp(b_i)` (`a ~ N(0, diag(σ²_ar·I, σ²_at·I))`,
//! likewise `b`; tangent `[θ; ρ]`), or with the robot's on the left (`Exp(a_i)·Ā_i`, for
//! inverted robot poses).
//!
//! **Residual.** `e_i = Log(Y⁻¹·A_i·X·B_i)` (6-vector, target frame).
//!
//! **Likelihood.** With the true poses as nuisance unknowns eliminated to first order
//! (Gauss–Helmert), `e_i ≈ J_r⁻¹(e_i)·(Ad(T_i)·a_i + b_i)` with `T_i = (X·B_i)⁻¹` (robot noise
//! on the right) or `(A_i·X·B_i)⁻¹` (on the left), so the negative log-likelihood is
//! `Σ e_iᵀ·S_i⁻¹·e_i` with `S_i = Ad(T_i)·Σ_A·Ad(T_i)ᵀ + Σ_B` (the factor `J_r⁻¹(e)` cancels
//! because `J_r(e)·e = e`). For per-axis isotropic noise,
//! `S_i = σ²_ar·G(p_i) + σ²_br·D_r + σ²_t·D_t` with `p_i` the translation of `T_i`,
//! `G(p) = [[I, −[p]×], [[p]×, −[p]×²]]`, `D_r = diag(I, 0)`, `D_t = diag(0, I)` and
//! `σ²_t = σ²_at + σ²_bt` (the two translation noises are not separable from these data). The
//! lever arm `p_i` (the gripper seen from the target, 0.4–0.8 m) makes the robot's rotation noise
//! a translation residual of `|p|·σ_ar` correlated with the rotation residual: this weighting,
//! per stop, is what the closed forms and an unweighted least squares lack.
//!
//! **Robust loss** ([`Options::loss`], `armcal_lsq::Loss`): each stop's whitened 6-vector
//! `ẽ_i = L_i·e_i` enters as `ρ(‖ẽ_i‖²)`, so a stop whose camera pose belongs to another stop
//! (a swapped pair) is down-weighted instead of dragging the estimate.
//!
//! **Unknown noise.** When the levels are not given, the three variance components
//! `s = (σ²_ar, σ²_br, σ²_t)` and the poses minimise
//! `Φ = Σ [ρ(ẽ_iᵀ·ẽ_i)/κ + c·log det S_i]` (iterated feasible GLS; `ρ(q) = q` and `κ = 1`
//! without a robust loss), with `c = (6N − 12)/6N` for the 12 estimated parameters (so that
//! `Σ ẽ_iᵀ·ẽ_i = 6N − 12` at the solution, as REML would) and, with a robust loss,
//! `κ = E[ρ'(q)·q]/6` for `q ~ χ²₆` (which makes the variance estimate consistent for the
//! inliers: for an isotropic 6-vector `u`, `E[ρ'(|u|²)·uᵀMu] = κ·tr M`). They start from
//! moment estimates on the start's residuals.
//!
//! **Solver: the shared engine, re-weighted.** The poses are two `Se3` parameter blocks of the
//! least-squares engine (`armcal_lsq`), each stop one residual group of 6 rows, whitened by the
//! closed-form block-triangular factor of `S_i⁻¹` and given the loss. Within one engine solve
//! the weights are frozen (the variances and the lever arms at the solve's start), so the
//! engine minimises a fixed weighted least squares with its own damping, termination tests,
//! robust reweighting (Triggs), rank analysis and covariance. (Re-evaluated inside the
//! residuals, the weights would make the engine minimise another function, whose gradient at
//! the Gauss–Helmert estimate is 0.1–0.2σ.) Around the solves an outer loop re-evaluates the
//! weights at the new estimate (the Gauss–Helmert iteration) and, with unknown noise, takes a
//! Newton step on the log-variances of the profile likelihood — the coupling of poses and
//! variances through the Schur complement, the loss's curvature, active bounds for a variance
//! that goes to zero, a trust region of a factor 2 that widens to 16 while it limits — whose
//! pose part warm-starts the next solve (`step`). The loop ends when the pose step the
//! re-evaluated weights ask for is below [`Options::step_tolerance`] standard deviations and no
//! variance changes by more than [`Options::noise_tolerance`] (relative); that last step is
//! applied. With a robust loss and unknown noise, the stops beyond 4.7σ after the robust fit
//! are left out and the fit repeated (`solve`). One pass over the stops (`Model::pass`) per
//! outer iteration gives the normal equations and the noise statistics in O(N) time and O(1)
//! memory; the engine holds O(N) (its residual groups and Jacobians).
//! `docs/solvers/handeye.md` has the derivation.

use std::sync::Arc;

use armcal_geometry::{Iso3, Matrix3, Vector3, Vector6, se3, so3};
use armcal_lsq::{
    EvalError, GroupSpec, LevenbergMarquardt, LmReport, LmSettings, LmStatus, ParameterBlock,
    Residuals, Se3,
};
use armcal_problem::{Consistency, RowFit, Status, Termination};
use nalgebra::{DMatrix, SMatrix, SVector, Translation3, UnitQuaternion};

use crate::{HandEyeError, axyb, check, check_axes, relative_rotations};

/// The robust losses of [`Options::loss`] (the engine's).
pub use armcal_lsq::Loss;

type Matrix12 = SMatrix<f64, 12, 12>;
type Vector12 = SVector<f64, 12>;

/// Standard deviations of one pose stream's noise, per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sigma {
    /// Rotation, rad per axis.
    pub rot: f64,
    /// Position, m per axis.
    pub pos: f64,
}

/// The noise of both streams.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// The robot poses `A_i`.
    pub robot: Sigma,
    /// The camera poses `B_i`.
    pub camera: Sigma,
}

/// Which side of a measured pose its noise acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Side {
    /// `T·Exp(δ)`: in the pose's child frame (a robot's `T_base_gripper` error in the gripper
    /// frame; the peers' `R ← R·Exp(w)`, `t ← t + n` to first order).
    #[default]
    Right,
    /// `Exp(δ)·T`: in the parent frame (the same error after inverting the pose, as the
    /// eye-to-hand set-up does with `T_gripper_base`).
    Left,
}

/// Options of the maximum-likelihood solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// The noise levels, if known; `None` estimates them from the residuals.
    pub noise: Option<Noise>,
    /// Where the robot poses' noise acts (the camera's is on the right).
    pub robot_side: Side,
    /// Iteration limit: the engine's iterations (trial steps) over all its solves.
    pub max_iterations: usize,
    /// Converged when the pose step, in units of its own standard deviation (`√(δᵀ·H·δ)`), is
    /// below this (the engine's step test within a solve, and the outer loop's with the
    /// re-evaluated weights)…
    pub step_tolerance: f64,
    /// …and no variance component changed by more than this fraction.
    pub noise_tolerance: f64,
    /// The robust loss of each stop's whitened 6-vector residual, its scale in standard
    /// deviations of that vector's norm (√6 ≈ 2.4 on average for a clean stop; 4.1 is its 99%
    /// quantile). [`Loss::Trivial`] (the default) is least squares.
    pub loss: Loss,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            noise: None,
            robot_side: Side::Right,
            max_iterations: 50,
            step_tolerance: 1e-3,
            noise_tolerance: 1e-3,
            loss: Loss::Trivial,
        }
    }
}

/// The noise levels used at the solution: estimated (ML, dof-corrected) or as given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseLevels {
    /// The robot poses' rotation noise, rad per axis.
    pub robot_rot: f64,
    /// The camera poses' rotation noise, rad per axis.
    pub camera_rot: f64,
    /// `√(σ²_robot,pos + σ²_camera,pos)`, m per axis: the two translation noises enter the
    /// residual alike and only their sum is determined.
    pub pos: f64,
    /// Whether they were estimated from the data.
    pub estimated: bool,
}

/// The outcome of a maximum-likelihood solve. Non-convergence is a [`Status`].
#[derive(Debug, Clone, PartialEq)]
pub struct MlReport {
    /// `T_gripper_camera` (eye-in-hand).
    pub x: Iso3,
    /// `T_base_target` (eye-in-hand).
    pub y: Iso3,
    /// The closed form it started from.
    pub start: &'static str,
    /// How the solve ended: the engine's status (`converged`, `max_iterations`,
    /// `numerically_singular`, `diverged`), `inconsistent` when it converged but the χ² test
    /// ([`MlReport::consistency`]) rejects the misfit.
    pub status: Status,
    /// The termination test of the engine's last solve, its value and threshold
    /// (`step_in_standard_deviations`, `max_iterations`, …).
    pub termination: Termination,
    /// Why the outer loop ended: `weights_settled` (the pose step asked for by the weights
    /// re-evaluated at the estimate, in standard deviations, against
    /// [`Options::step_tolerance`]; the variances changed by less than
    /// [`Options::noise_tolerance`]), or the engine's failure.
    pub reweighting: Termination,
    /// The engine's iterations (trial steps) over all its solves.
    pub iterations: usize,
    /// The engine solves (one per re-weighting).
    pub solves: usize,
    /// The objective `Φ = Σ [ρ(ẽ_iᵀ·ẽ_i)/κ + c·log det S_i]` (known noise: `Σ ρ(ẽ_iᵀ·ẽ_i)`)
    /// at the start and after each accepted re-weighting.
    pub cost_history: Vec<f64>,
    /// The noise levels of the weights.
    pub noise: NoiseLevels,
    /// The robust loss used.
    pub loss: Loss,
    /// `√(Σ ẽ_iᵀ·ẽ_i / (6N − 12))` over every stop: 1 when the noise levels are right (by
    /// construction when estimated without a robust loss).
    pub rms_whitened: f64,
    /// `‖ẽ_i‖` per stop at the solution: how many standard deviations each stop is off.
    pub stop_sigmas: Vec<f64>,
    /// The stops (0-based) the loss down-weights below [`armcal_problem::OUTLIER_WEIGHT`]
    /// (`ρ'(‖ẽ_i‖²) < ½`): the fit's outliers. Empty without a robust loss.
    pub downweighted: Vec<usize>,
    /// The stops a robust fit with estimated noise left out of its refit (beyond 4.7σ after
    /// the robust fit of all stops: their share of the variances would inflate the noise
    /// levels; see [`Options::loss`]). Empty otherwise.
    pub excluded: Vec<usize>,
    /// The χ² test of `Σ ‖ẽ_i‖²` over the other stops, 12 estimated parameters, at level
    /// 10⁻³: a test of the stated noise with given levels; with estimated ones it holds by
    /// construction.
    pub consistency: Consistency,
    /// The engine's covariance of the estimate, `(Σ ρ'_i·J̃_iᵀ·J̃_i)⁻¹`, over the right
    /// perturbations `[δX; δY]`, each `[θ (rad); ρ (m)]`.
    pub covariance: Matrix12,
}

impl MlReport {
    /// Standard deviations of `X`'s right perturbation `[θ; ρ]` (rad, m).
    pub fn sigma_x(&self) -> Vector6<f64> {
        Vector6::from_fn(|k, _| self.covariance[(k, k)].max(0.0).sqrt())
    }

    /// Standard deviations of `Y`'s right perturbation `[θ; ρ]` (rad, m).
    pub fn sigma_y(&self) -> Vector6<f64> {
        Vector6::from_fn(|k, _| self.covariance[(k + 6, k + 6)].max(0.0).sqrt())
    }
}

/// The three variance components of `S_i`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Variances {
    robot_rot: f64,
    camera_rot: f64,
    pos: f64,
}

impl Variances {
    fn from_noise(n: &Noise) -> Self {
        Variances {
            robot_rot: n.robot.rot * n.robot.rot,
            camera_rot: n.camera.rot * n.camera.rot,
            pos: n.robot.pos * n.robot.pos + n.camera.pos * n.camera.pos,
        }
    }

    fn from_levels(n: &NoiseLevels) -> Self {
        Variances {
            robot_rot: n.robot_rot * n.robot_rot,
            camera_rot: n.camera_rot * n.camera_rot,
            pos: n.pos * n.pos,
        }
    }

    /// The smallest values kept: zero noise (exact data) must still give finite weights, and
    /// a rotation noise below 1e-6 of the other's variance (a much more precise stream) weighs
    /// nothing.
    fn floors(&self, length: f64) -> [f64; 3] {
        let rot_floor = 1e-24 + 1e-6 * (self.robot_rot + self.camera_rot);
        [rot_floor, rot_floor, 1e-24 * length * length]
    }

    fn floored(self, f: &[f64; 3]) -> Self {
        Variances {
            robot_rot: self.robot_rot.max(f[0]),
            camera_rot: self.camera_rot.max(f[1]),
            pos: self.pos.max(f[2]),
        }
    }

    fn plus(self, d: &Vector3<f64>) -> Self {
        Variances {
            robot_rot: self.robot_rot + d[0],
            camera_rot: self.camera_rot + d[1],
            pos: self.pos + d[2],
        }
    }

    fn largest_relative_change(&self, other: &Variances) -> f64 {
        let rel = |a: f64, b: f64| (a - b).abs() / a.max(b);
        rel(self.robot_rot, other.robot_rot)
            .max(rel(self.camera_rot, other.camera_rot))
            .max(rel(self.pos, other.pos))
    }
}
/// The whitening of one stop: `ẽ = L·e` with `LᵀL = S⁻¹`,
/// `ẽ_r = e_r/√s_r`, `ẽ_t = C^{-1/2}·(e_t − λ·p × e_r)`, where `s_r = σ²_ar + σ²_br`,
/// `λ = σ²_ar/s_r` (the regression of the translation residual on the rotation residual) and
/// `C = σ²_t·I + κ·(|p|²·I − p·pᵀ)`, `κ = σ²_ar·σ²_br/s_r` (its conditional covariance:
/// `σ²_t` along `p`, `σ²_t + κ|p|²` across).
struct Whitening {
    p: Vector3<f64>,
    p_hat: Vector3<f64>,
    p2: f64,
    s_r: f64,
    lambda: f64,
    mu: f64,
    inv_s_t: f64,
    inv_sqrt_s_r: f64,
    sqrt_mu: f64,
    inv_sqrt_s_t: f64,
}

impl Whitening {
    /// `C^{-1/2}·v`.
    #[inline]
    fn c_inv_sqrt(&self, v: &Vector3<f64>) -> Vector3<f64> {
        v * self.sqrt_mu + self.p_hat * ((self.inv_sqrt_s_t - self.sqrt_mu) * self.p_hat.dot(v))
    }

    #[inline]
    fn apply(&self, rot: &Vector3<f64>, pos: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let v = pos - self.p.cross(rot) * self.lambda;
        (rot * self.inv_sqrt_s_r, self.c_inv_sqrt(&v))
    }

    /// `log det S = 3·log s_r + log σ²_t + 2·log(σ²_t + κ|p|²)`.
    #[inline]
    fn log_det(&self) -> f64 {
        3.0 * self.s_r.ln() - self.inv_s_t.ln() - 2.0 * self.mu.ln()
    }

    /// Adds the Fisher information `F` and the observed curvature `O` (the latter times
    /// `weight`, the stop's `ρ'/κ`) of this stop, from `u_1 = U_1ᵀ·z`, `u_2 = U_2ᵀ·z = z_r`,
    /// `u_3 = U_3ᵀ·z = z_t`.
    ///
    /// With `G_1 = U_1·U_1ᵀ`, `U_1 = [I; P]` (= `G(p)`: the rotation of `T_i` cancels),
    /// `U_2 = [I; 0]`, `U_3 = [0; I]`, and `Q = PᵀP = |p|²·(I − p̂p̂ᵀ)`, the blocks of `S⁻¹` are
    /// `U_1ᵀS⁻¹U_1 = I/s_r + (1−λ)²μQ`, `U_2ᵀS⁻¹U_2 = I/s_r + λ²μQ`,
    /// `U_1ᵀS⁻¹U_2 = I/s_r − λ(1−λ)μQ`, `U_3ᵀS⁻¹U_3 = C⁻¹`, `U_1ᵀS⁻¹U_3 = (1−λ)μPᵀ`,
    /// `U_2ᵀS⁻¹U_3 = −λμPᵀ`. `F_kl = ‖U_kᵀS⁻¹U_l‖²_F` (`αI + βQ` has eigenvalues `α` along
    /// `p̂` and `α + β|p|²` twice across; `‖βPᵀ‖² = 2β²|p|²`), `O_kl = 2·u_kᵀ(U_kᵀS⁻¹U_l)u_l`.
    #[inline]
    fn noise_statistics(
        &self,
        u1: &Vector3<f64>,
        u2: &Vector3<f64>,
        u3: &Vector3<f64>,
        weight: f64,
        out: &mut Pass,
    ) {
        let (l, mu, p2, ir) = (self.lambda, self.mu, self.p2, 1.0 / self.s_r);
        let q = |a: &Vector3<f64>, b: &Vector3<f64>| p2 * a.dot(b) - self.p.dot(a) * self.p.dot(b);
        let pt = |a: &Vector3<f64>, b: &Vector3<f64>| -a.dot(&self.p.cross(b));
        let c_inv = |a: &Vector3<f64>, b: &Vector3<f64>| {
            mu * a.dot(b) + (self.inv_s_t - mu) * self.p_hat.dot(a) * self.p_hat.dot(b)
        };
        let (l1, l2) = ((1.0 - l) * (1.0 - l) * mu, l * l * mu);
        let l12 = -l * (1.0 - l) * mu;
        let observed = [
            [
                ir * u1.dot(u1) + l1 * q(u1, u1),
                ir * u1.dot(u2) + l12 * q(u1, u2),
                (1.0 - l) * mu * pt(u1, u3),
            ],
            [0.0, ir * u2.dot(u2) + l2 * q(u2, u2), -l * mu * pt(u2, u3)],
            [0.0, 0.0, c_inv(u3, u3)],
        ];
        let block = |alpha: f64| ir * ir + 2.0 * (ir + alpha * p2).powi(2);
        let fisher = [
            [
                block(l1),
                block(l12),
                2.0 * (1.0 - l) * (1.0 - l) * mu * mu * p2,
            ],
            [0.0, block(l2), 2.0 * l * l * mu * mu * p2],
            [0.0, 0.0, self.inv_s_t * self.inv_s_t + 2.0 * mu * mu],
        ];
        for k in 0..3 {
            for m in k..3 {
                out.observed[k][m] += 2.0 * weight * observed[k][m];
                out.fisher[k][m] += fisher[k][m];
                if m > k {
                    out.observed[m][k] += 2.0 * weight * observed[k][m];
                    out.fisher[m][k] += fisher[k][m];
                }
            }
        }
    }
}

/// The coefficients of `J_r⁻¹(ξ) = I + ½·ad_ξ + c₂·ad_ξ² + c₄·ad_ξ⁴` for a rotation angle `t`
/// given by `cos t`, `sin t`. `ad_ξ` has the eigenvalues 0 and ±i·t (each twice), so the even
/// part `h(x) = (x/2)·coth(x/2) − 1 = Σ B₂ₖ·x²ᵏ/(2k)!` of `x/(1 − e⁻ˣ)` is a polynomial
/// `P(x²) = c₂·x² + c₄·x⁴` on it, the Hermite interpolant of `H(u) = h(√u)` at `u₀ = −t²`:
/// `c₄ = (u₀·H′(u₀) − H(u₀))/u₀²`, `c₂ = H′(u₀) − 2·c₄·u₀`, with
/// `H(u₀) = (t/2)·cot(t/2) − 1` and `H′(u₀) = (t/(4·sin²(t/2)) − ½·cot(t/2))/(2t)`; below
/// `t = 0.2`, where those cancel, the series `c₂ = Σ (2 − k)·h_k·u₀^{k−1}`,
/// `c₄ = Σ (k − 1)·h_k·u₀^{k−2}` with `h_k = B₂ₖ/(2k)!` (to 1e-17).
#[inline]
fn jacobian_coefficients(t: f64, cos: f64, sin: f64) -> (f64, f64) {
    if t < 0.2 {
        const H: [f64; 7] = [
            1.0 / 12.0,
            -1.0 / 720.0,
            1.0 / 30_240.0,
            -1.0 / 1_209_600.0,
            1.0 / 47_900_160.0,
            -691.0 / 1_307_674_368_000.0,
            1.0 / 74_724_249_600.0,
        ];
        let u = -t * t;
        // With H[j] = h_{j+1}: c₂ = Σ_j (1 − j)·H[j]·u^j, c₄ = Σ_{j≥1} j·H[j]·u^{j−1}.
        let (mut c2, mut c4, mut power) = (H[0], 0.0, 1.0);
        for (j, h) in H.iter().enumerate().skip(1) {
            c4 += j as f64 * h * power;
            power *= u;
            c2 += (1.0 - j as f64) * h * power;
        }
        return (c2, c4);
    }
    let cot_half = (1.0 + cos) / sin;
    let sin_half2 = 0.5 * (1.0 - cos);
    let value = 0.5 * t * cot_half - 1.0;
    let slope = (t / (4.0 * sin_half2) - 0.5 * cot_half) / (2.0 * t);
    let u = -t * t;
    let c4 = (u * slope - value) / (u * u);
    (slope - 2.0 * c4 * u, c4)
}

/// `Log` of a rotation matrix with its angle's cosine and sine (exact near 0; near π through
/// the quaternion).
#[inline]
fn rotation_log(r: &Matrix3<f64>) -> (Vector3<f64>, f64, f64, f64) {
    let cos = (0.5 * (r.trace() - 1.0)).clamp(-1.0, 1.0);
    let v = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) * 0.5;
    if cos < -0.9 {
        let theta = so3::log(&nalgebra::Rotation3::from_matrix_unchecked(*r));
        let t = theta.norm();
        return (theta, t, t.cos(), t.sin());
    }
    let sin = v.norm();
    let t = sin.atan2(cos);
    let scale = if sin > 1e-300 { t / sin } else { 1.0 };
    (v * scale, t, cos, sin)
}

/// Per-pass constants of the whitening (the per-stop part is the lever arm).
#[derive(Clone, Copy)]
struct Weights {
    s_r: f64,
    inv_sqrt_s_r: f64,
    lambda: f64,
    kappa: f64,
    s_t: f64,
    inv_s_t: f64,
    inv_sqrt_s_t: f64,
}

impl Weights {
    fn new(s: &Variances) -> Self {
        let s_r = s.robot_rot + s.camera_rot;
        Weights {
            s_r,
            inv_sqrt_s_r: 1.0 / s_r.sqrt(),
            lambda: s.robot_rot / s_r,
            kappa: s.robot_rot * s.camera_rot / s_r,
            s_t: s.pos,
            inv_s_t: 1.0 / s.pos,
            inv_sqrt_s_t: 1.0 / s.pos.sqrt(),
        }
    }

    /// The whitening of a stop with lever arm `p` ([`Whitening`]).
    #[inline]
    fn at(&self, p: Vector3<f64>) -> Whitening {
        let p2 = p.norm_squared();
        let p_hat = if p2 > 0.0 {
            p / p2.sqrt()
        } else {
            Vector3::zeros()
        };
        let mu = 1.0 / (self.s_t + self.kappa * p2);
        Whitening {
            p,
            p_hat,
            p2,
            s_r: self.s_r,
            lambda: self.lambda,
            mu,
            inv_s_t: self.inv_s_t,
            inv_sqrt_s_r: self.inv_sqrt_s_r,
            sqrt_mu: mu.sqrt(),
            inv_sqrt_s_t: self.inv_sqrt_s_t,
        }
    }
}

impl Whitening {
    /// `C^{-1/2}·M` for a 3×3 block.
    #[inline]
    fn c_inv_sqrt_block(&self, m: &Matrix3<f64>) -> Matrix3<f64> {
        m * self.sqrt_mu
            + self.p_hat * ((self.p_hat.transpose() * m) * (self.inv_sqrt_s_t - self.sqrt_mu))
    }

    /// The whitened rows of a 6×3 block `[U; V]`: `(U/√s_r, C^{-1/2}·(V − λ·[p]×·U))`.
    #[inline]
    fn block(&self, u: &Matrix3<f64>, v: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
        (
            u * self.inv_sqrt_s_r,
            self.c_inv_sqrt_block(&(v - self.p.cross_matrix() * u * self.lambda)),
        )
    }
}

impl Whitening {
    /// The whitened Jacobian of a stop from its blocks ([`Stop::jacobian`]): X's columns
    /// `[θ; ρ]` are `[a1; a2]`, `[0; a3]`, Y's `[b1; b2]`, `[0; b3]`; returns
    /// `[a1, a2, a3, b1, b2, b3]`.
    #[inline]
    fn jacobian(&self, j: &StopJacobian) -> [Matrix3<f64>; 6] {
        let (a1, a2) = self.block(&j.m_rb, &j.n_rb);
        let a3 = self.c_inv_sqrt_block(&j.m_rb);
        let (b1, b2) = self.block(&-j.m_l, &-j.n_l);
        let b3 = self.c_inv_sqrt_block(&-j.m_l);
        [a1, a2, a3, b1, b2, b3]
    }
}

/// What one pass over the stops accumulates.
struct Pass {
    /// `Σ ρ'_i·J̃ᵀ·J̃`.
    h: Matrix12,
    /// `Σ ρ'_i·J̃ᵀ·ẽ`.
    g: Vector12,
    /// `Σ ρ(ẽᵀ·ẽ)`.
    quadratic: f64,
    /// `Σ ẽᵀ·ẽ`.
    raw: f64,
    /// `Σ log det S_i`.
    log_det: f64,
    /// `Σ ρ(ẽᵀ·ẽ)` and `Σ log det S_i` at this point with the lever arms of the previous
    /// iterate, for the acceptance test.
    test_quadratic: f64,
    test_log_det: f64,
    /// `C_k = Σ ρ'_i·J̃ᵀ·L·G_k·z`, so that `∂g/∂s_k = −C_k`: the coupling of the pose and
    /// noise parameters.
    coupling: SMatrix<f64, 12, 3>,
    /// `q_k = Σ (ρ'_i/κ)·zᵀ·G_k·z` for the components (robot rot, camera rot, pos),
    /// `z = S⁻¹·e`.
    fitted: [f64; 3],
    /// `F_kl = Σ tr(S⁻¹·G_k·S⁻¹·G_l)`, the Fisher information of the components (×2).
    fisher: [[f64; 3]; 3],
    /// `O_kl = 2·Σ (ρ'_i/κ)·zᵀ·G_k·S⁻¹·G_l·z`, the observed curvature of the quadratic term in
    /// s.
    observed: [[f64; 3]; 3],
}

impl Pass {
    /// Nothing accumulated yet.
    fn empty() -> Self {
        Pass {
            h: Matrix12::zeros(),
            g: Vector12::zeros(),
            quadratic: 0.0,
            raw: 0.0,
            log_det: 0.0,
            test_quadratic: 0.0,
            test_log_det: 0.0,
            coupling: SMatrix::zeros(),
            fitted: [0.0; 3],
            fisher: [[0.0; 3]; 3],
            observed: [[0.0; 3]; 3],
        }
    }
}

/// The pose whose translation is the lever arm `p_i` of the robot noise.
fn lever(side: Side, xb: &Iso3, axb: &Iso3) -> Vector3<f64> {
    let t = match side {
        Side::Right => xb,
        Side::Left => axb,
    };
    -(t.rotation.inverse() * t.translation.vector)
}

/// The constants of one evaluation at `(X, Y)`.
struct Frame {
    r_x: Matrix3<f64>,
    t_x: Vector3<f64>,
    /// `R_Xᵀ·t_X`.
    k_x: Vector3<f64>,
    r_yi: Matrix3<f64>,
    t_yi: Vector3<f64>,
}

/// One stop's loop residual `e = [θ; ρ] = Log(Y⁻¹·A·X·B)` and what its Jacobian and lever arm
/// are made of.
struct Stop {
    theta: Vector3<f64>,
    rho: Vector3<f64>,
    /// The rotation angle of `e` and the coefficients of `J_r⁻¹(e)`.
    t: f64,
    c2: f64,
    c4: f64,
    c_so3: f64,
    /// `R_Bᵀ` and `p_b = −R_Bᵀ·t_B`.
    rb_t: Matrix3<f64>,
    p_b: Vector3<f64>,
    /// `A·X·B`.
    r_axb: Matrix3<f64>,
    t_axb: Vector3<f64>,
}

/// The blocks of a stop's Jacobian: `∂e/∂X = J_r⁻¹·Ad(B⁻¹) = [[M_r·R_Bᵀ, 0], [(N_r +
/// M_r·[p_b]×)·R_Bᵀ, M_r·R_Bᵀ]]` and `∂e/∂Y = −J_l⁻¹ = −[[M_l, 0], [N_l, M_l]]`.
struct StopJacobian {
    m_rb: Matrix3<f64>,
    n_rb: Matrix3<f64>,
    m_l: Matrix3<f64>,
    n_l: Matrix3<f64>,
}

impl Frame {
    fn new(x: &Iso3, y: &Iso3) -> Frame {
        let (r_x, t_x) = (
            x.rotation.to_rotation_matrix().into_inner(),
            x.translation.vector,
        );
        let y_inv = y.inverse();
        Frame {
            r_x,
            t_x,
            k_x: r_x.transpose() * t_x,
            r_yi: y_inv.rotation.to_rotation_matrix().into_inner(),
            t_yi: y_inv.translation.vector,
        }
    }

    /// The residual of the stop `(A, B)`.
    #[inline]
    fn stop(&self, a: &Iso3, b: &Iso3) -> Stop {
        let r_a = a.rotation.to_rotation_matrix().into_inner();
        let r_b = b.rotation.to_rotation_matrix().into_inner();
        let (t_a, t_b) = (a.translation.vector, b.translation.vector);
        let r_xb = self.r_x * r_b;
        let t_xb = self.r_x * t_b + self.t_x;
        let r_axb = r_a * r_xb;
        let t_axb = r_a * t_xb + t_a;
        let r_e = self.r_yi * r_axb;
        let t_e = self.r_yi * t_axb + self.t_yi;
        // e = Log(E) = [θ; J_l⁻¹(θ)·t_E].
        let (theta, t, cos, sin) = rotation_log(&r_e);
        let (c2, c4) = jacobian_coefficients(t, cos, sin);
        let c_so3 = c2 - c4 * t * t;
        let th_t = theta.cross(&t_e);
        let rho = t_e - th_t * 0.5 + theta.cross(&th_t) * c_so3;
        let rb_t = r_b.transpose();
        Stop {
            theta,
            rho,
            t,
            c2,
            c4,
            c_so3,
            p_b: -(rb_t * t_b),
            rb_t,
            r_axb,
            t_axb,
        }
    }

    /// The lever arm of the robot noise: `p = p_b − R_Bᵀ·R_Xᵀ·t_X` (right) or
    /// `−R_AXBᵀ·t_AXB` (left).
    #[inline]
    fn lever(&self, s: &Stop, side: Side) -> Vector3<f64> {
        match side {
            Side::Right => s.p_b - s.rb_t * self.k_x,
            Side::Left => -(s.r_axb.transpose() * s.t_axb),
        }
    }
}

impl Stop {
    /// With `A = θ×`, `B = ρ×`, `A² = θθᵀ − t²I`, `K = BA + AB = θρᵀ + ρθᵀ − 2(θ·ρ)I` and
    /// `KA² + A²K = (Kθ)θᵀ + θ(Kθ)ᵀ − 2t²K`: `J_r⁻¹(e) = [[M + ½A, 0], [N + ½B, M + ½A]]`,
    /// `J_l⁻¹(e) = [[M − ½A, 0], [N − ½B, M − ½A]]` with `M = I + (c₂ − c₄t²)·A²`,
    /// `N = c₂·K + c₄·(KA² + A²K)` ([`jacobian_coefficients`]); `Ad(B⁻¹) = [[R_Bᵀ, 0],
    /// [[p_b]×R_Bᵀ, R_Bᵀ]]`.
    #[inline]
    fn jacobian(&self) -> StopJacobian {
        let (theta, rho, t) = (&self.theta, &self.rho, self.t);
        let eye = Matrix3::identity();
        let a2 = theta * theta.transpose() - eye * (t * t);
        let dot = theta.dot(rho);
        let k = theta * rho.transpose() + rho * theta.transpose() - eye * (2.0 * dot);
        let k_theta = rho * (t * t) - theta * dot;
        let ka = k_theta * theta.transpose() + theta * k_theta.transpose() - k * (2.0 * t * t);
        let m_even = eye + a2 * self.c_so3;
        let n_even = k * self.c2 + ka * self.c4;
        let (half_a, half_b) = (theta.cross_matrix() * 0.5, rho.cross_matrix() * 0.5);
        let (m_r, n_r) = (m_even + half_a, n_even + half_b);
        StopJacobian {
            m_rb: m_r * self.rb_t,
            n_rb: (n_r + m_r * self.p_b.cross_matrix()) * self.rb_t,
            m_l: m_even - half_a,
            n_l: n_even - half_b,
        }
    }
}

/// The data and the parts of the model that do not change during a solve.
#[derive(Clone, Copy)]
struct Model<'a> {
    robot: &'a [Iso3],
    camera: &'a [Iso3],
    side: Side,
    loss: Loss,
    /// `κ = E[ρ'(q)·q]/6` for `q ~ χ²₆` ([`consistency_factor`]; 1 without a robust loss).
    kappa: f64,
}

impl Model<'_> {
    /// One pass at `(X, Y)` with the weights of `s` and the lever arms at `X`: the whitened
    /// normal equations (each stop weighted by `ρ'`, as the engine weights it), the cost and,
    /// with `statistics`, the noise statistics. With `test = X_k`, also the objective with the
    /// lever arms of the previous iterate (the weights are re-evaluated at each iterate; a
    /// re-weighting is accepted when it lowers the objective of the lever arms its solve was
    /// computed with). The Jacobian's zero blocks are skipped in `H`. O(1) memory, no
    /// allocation.
    fn pass(
        &self,
        x: &Iso3,
        y: &Iso3,
        s: &Variances,
        statistics: bool,
        test: Option<&Iso3>,
    ) -> Pass {
        let weights = Weights::new(s);
        let frame = Frame::new(x, y);
        let old = test.map(|x_old| {
            let r = x_old.rotation.to_rotation_matrix().into_inner();
            (
                r,
                x_old.translation.vector,
                r.transpose() * x_old.translation.vector,
            )
        });
        // The upper 3×3 blocks of H (x_θ, x_ρ, y_θ, y_ρ), g and C, accumulated as fixed-size
        // locals.
        let mut hb = [[Matrix3::zeros(); 4]; 4];
        let mut gb = [Vector3::zeros(); 4];
        let mut cb = [[Vector3::zeros(); 3]; 4];
        let mut out = Pass::empty();
        for (a, b) in self.robot.iter().zip(self.camera) {
            let stop = frame.stop(a, b);
            let w = weights.at(frame.lever(&stop, self.side));
            let (er, et) = w.apply(&stop.theta, &stop.rho);
            let squared = er.norm_squared() + et.norm_squared();
            let (rho, d_rho) = self.loss.evaluate(squared);
            out.raw += squared;
            out.quadratic += rho;
            out.log_det += w.log_det();
            if let Some((r_old, t_old, k_old)) = &old {
                let p_old = match self.side {
                    Side::Right => stop.p_b - stop.rb_t * k_old,
                    Side::Left => {
                        let r_a = a.rotation.to_rotation_matrix().into_inner();
                        let r_b = b.rotation.to_rotation_matrix().into_inner();
                        let r = r_a * r_old * r_b;
                        let t = r_a * (r_old * b.translation.vector + t_old) + a.translation.vector;
                        -(r.transpose() * t)
                    }
                };
                let w_old = weights.at(p_old);
                let (r, t) = w_old.apply(&stop.theta, &stop.rho);
                out.test_quadratic += self.loss.evaluate(r.norm_squared() + t.norm_squared()).0;
                out.test_log_det += w_old.log_det();
            }
            let [a1, a2, a3, b1, b2, b3] = w.jacobian(&stop.jacobian());
            // H by 3×3 blocks; the columns are [a1; a2], [0; a3], [b1; b2], [0; b3].
            let (a1t, a2t, a3t, b1t, b2t, b3t) = (
                a1.transpose() * d_rho,
                a2.transpose() * d_rho,
                a3.transpose() * d_rho,
                b1.transpose() * d_rho,
                b2.transpose() * d_rho,
                b3.transpose() * d_rho,
            );
            hb[0][0] += a1t * a1 + a2t * a2;
            hb[0][1] += a2t * a3;
            hb[0][2] += a1t * b1 + a2t * b2;
            hb[0][3] += a2t * b3;
            hb[1][1] += a3t * a3;
            hb[1][2] += a3t * b2;
            hb[1][3] += a3t * b3;
            hb[2][2] += b1t * b1 + b2t * b2;
            hb[2][3] += b2t * b3;
            hb[3][3] += b3t * b3;
            // This stop's J̃ᵀ·ẽ, unweighted.
            let gi = [
                a1.tr_mul(&er) + a2.tr_mul(&et),
                a3.tr_mul(&et),
                b1.tr_mul(&er) + b2.tr_mul(&et),
                b3.tr_mul(&et),
            ];
            for (g, v) in gb.iter_mut().zip(&gi) {
                *g += v * d_rho;
            }
            // z = S⁻¹·e = Lᵀ·ẽ and the noise statistics.
            let zt = w.c_inv_sqrt(&et);
            let zr = er * w.inv_sqrt_s_r + w.p.cross(&zt) * w.lambda;
            let u1 = zr - w.p.cross(&zt);
            let weight = d_rho / self.kappa;
            // a_k = zᵀ·G_k·z = −∂(ẽᵀẽ)/∂s_k.
            let fit = [u1.norm_squared(), zr.norm_squared(), zt.norm_squared()];
            for (f, a) in out.fitted.iter_mut().zip(fit) {
                *f += weight * a;
            }
            if !statistics {
                continue;
            }
            w.noise_statistics(&u1, &zr, &zt, weight, &mut out);
            // The loss's curvature: ∂²ρ/∂s_k∂s_l gains ρ''·a_k·a_l, ∂g/∂s_k gains
            // −ρ''·a_k·J̃ᵀẽ (the weights ρ' move with the variances).
            let d2_rho = loss_curvature(self.loss, squared);
            if d2_rho != 0.0 {
                for k in 0..3 {
                    for l in 0..3 {
                        out.observed[k][l] += d2_rho / self.kappa * fit[k] * fit[l];
                    }
                    for (c, v) in cb.iter_mut().zip(&gi) {
                        c[k] += v * (d2_rho * fit[k]);
                    }
                }
            }
            // The coupling C_k = ρ'·J̃ᵀ·L·G_k·z with L·G_k·z = (L·U_k)·(U_kᵀ·z):
            // L·U_1 = [I/√s_r; (1 − λ)·C^{-1/2}·P], L·U_2 = [I/√s_r; −λ·C^{-1/2}·P], L·U_3 = [0; C^{-1/2}].
            let columns = [
                (
                    u1 * w.inv_sqrt_s_r,
                    w.c_inv_sqrt(&w.p.cross(&u1)) * (1.0 - w.lambda),
                ),
                (
                    zr * w.inv_sqrt_s_r,
                    w.c_inv_sqrt(&w.p.cross(&zr)) * -w.lambda,
                ),
                (Vector3::zeros(), w.c_inv_sqrt(&zt)),
            ];
            for (kc, (vr, vt)) in columns.iter().enumerate() {
                cb[0][kc] += a1t * vr + a2t * vt;
                cb[1][kc] += a3t * vt;
                cb[2][kc] += b1t * vr + b2t * vt;
                cb[3][kc] += b3t * vt;
            }
        }
        for i in 0..4 {
            for (j, block) in hb[i].iter().enumerate().skip(i) {
                out.h.fixed_view_mut::<3, 3>(3 * i, 3 * j).copy_from(block);
                out.h
                    .fixed_view_mut::<3, 3>(3 * j, 3 * i)
                    .copy_from(&block.transpose());
            }
            out.g.fixed_rows_mut::<3>(3 * i).copy_from(&gb[i]);
            for (kc, c) in cb[i].iter().enumerate() {
                out.coupling.fixed_view_mut::<3, 1>(3 * i, kc).copy_from(c);
            }
        }
        out
    }

    /// `‖ẽ_i‖²` per stop at `(X, Y)` with the weights of `s` and the lever arms at `X`.
    fn squares(&self, x: &Iso3, y: &Iso3, s: &Variances) -> Vec<f64> {
        let weights = Weights::new(s);
        let frame = Frame::new(x, y);
        self.robot
            .iter()
            .zip(self.camera)
            .map(|(a, b)| {
                let stop = frame.stop(a, b);
                let (er, et) = weights
                    .at(frame.lever(&stop, self.side))
                    .apply(&stop.theta, &stop.rho);
                er.norm_squared() + et.norm_squared()
            })
            .collect()
    }
}

/// `ρ''(s)` of a loss (`armcal_lsq::Loss::evaluate` gives `ρ` and `ρ'`).
fn loss_curvature(loss: Loss, s: f64) -> f64 {
    match loss {
        Loss::Trivial => 0.0,
        Loss::Huber { scale } => {
            if s <= scale * scale {
                0.0
            } else {
                -0.5 * scale / (s * s.sqrt())
            }
        }
        Loss::Cauchy { scale } => {
            let c2 = scale * scale;
            -1.0 / (c2 * (1.0 + s / c2).powi(2))
        }
    }
}

/// Stops per cluster of the engine's rank analysis: 8 stops (48 rows) determine X and Y when
/// their rotations are varied, so one small SVD replaces that of the whole `6N × 12` Jacobian.
const STOPS_PER_CLUSTER: usize = 8;

/// The stops as residual groups of the engine, with the weights frozen for one solve: each
/// stop's whitening (the variances and its lever arm at the solve's start).
struct Frozen<'a> {
    robot: &'a [Iso3],
    camera: &'a [Iso3],
    whitening: Vec<Whitening>,
    groups: Vec<GroupSpec>,
    clusters: Vec<usize>,
}

impl<'a> Frozen<'a> {
    fn new(model: &Model<'a>) -> Self {
        let n = model.robot.len();
        Frozen {
            robot: model.robot,
            camera: model.camera,
            whitening: Vec::with_capacity(n),
            groups: (0..n)
                .map(|_| GroupSpec {
                    rows: 6,
                    blocks: vec![0, 1],
                    loss: model.loss,
                })
                .collect(),
            clusters: (0..n).map(|i| i / STOPS_PER_CLUSTER).collect(),
        }
    }

    /// The weights of `s` with the lever arms at `X`.
    fn freeze(&mut self, x: &Iso3, s: &Variances, side: Side) {
        let weights = Weights::new(s);
        self.whitening.clear();
        self.whitening
            .extend(self.robot.iter().zip(self.camera).map(|(a, b)| {
                let xb = x * b;
                weights.at(lever(side, &xb, &(a * xb)))
            }));
    }
}

/// Coordinate names of a pose block: its right perturbation `[θ; ρ]`.
const COORDINATES: [&str; 6] = ["rot_x", "rot_y", "rot_z", "pos_x", "pos_y", "pos_z"];

/// The engine's parameter blocks `X`, `Y`.
fn blocks(x: &Iso3, y: &Iso3) -> Vec<ParameterBlock> {
    [("x", x), ("y", y)]
        .into_iter()
        .map(|(name, t)| {
            let mut block = ParameterBlock::new(name, Arc::new(Se3), Se3::store(t));
            block.coordinate_names = COORDINATES.iter().map(|c| format!("{name}.{c}")).collect();
            block
        })
        .collect()
}

/// `[[top, 0], [bottom, right]]` into a 6×6 Jacobian.
fn fill(m: &mut DMatrix<f64>, top: &Matrix3<f64>, bottom: &Matrix3<f64>, right: &Matrix3<f64>) {
    m.fill(0.0);
    m.view_mut((0, 0), (3, 3)).copy_from(top);
    m.view_mut((3, 0), (3, 3)).copy_from(bottom);
    m.view_mut((3, 3), (3, 3)).copy_from(right);
}

impl Residuals for Frozen<'_> {
    fn groups(&self) -> &[GroupSpec] {
        &self.groups
    }

    fn clusters(&self) -> Option<&[usize]> {
        Some(&self.clusters)
    }

    fn evaluate(
        &self,
        blocks: &[ParameterBlock],
        residuals: &mut [f64],
        mut jacobians: Option<&mut [Vec<DMatrix<f64>>]>,
    ) -> Result<(), EvalError> {
        let (Some(x), Some(y)) = (blocks.first(), blocks.get(1)) else {
            return Err(EvalError("expected the blocks X and Y".into()));
        };
        let n = self.robot.len();
        if residuals.len() != 6 * n || self.whitening.len() != n {
            return Err(EvalError(format!(
                "{} residual rows and {} weights for {n} stops",
                residuals.len(),
                self.whitening.len()
            )));
        }
        let frame = Frame::new(&Se3::load(&x.value), &Se3::load(&y.value));
        for (i, ((a, b), w)) in self
            .robot
            .iter()
            .zip(self.camera)
            .zip(&self.whitening)
            .enumerate()
        {
            let stop = frame.stop(a, b);
            let (er, et) = w.apply(&stop.theta, &stop.rho);
            let rows = &mut residuals[6 * i..6 * i + 6];
            rows[..3].copy_from_slice(er.as_slice());
            rows[3..].copy_from_slice(et.as_slice());
            if let Some(j) = jacobians.as_deref_mut() {
                let [a1, a2, a3, b1, b2, b3] = w.jacobian(&stop.jacobian());
                match j.get_mut(i).map(|g| g.as_mut_slice()) {
                    Some([jx, jy]) => {
                        fill(jx, &a1, &a2, &a3);
                        fill(jy, &b1, &b2, &b3);
                    }
                    _ => return Err(EvalError(format!("stop {i}: expected two Jacobians"))),
                }
            }
        }
        Ok(())
    }
}

/// `κ = E[ρ'(q)·q]/6` for `q ~ χ²₆` (density `q²·e^{−q/2}/16`), by Simpson's rule on
/// [0, 160]: the factor by which a robust loss shrinks the weighted squares of clean stops
/// (1 for least squares).
fn consistency_factor(loss: Loss) -> f64 {
    if loss == Loss::Trivial {
        return 1.0;
    }
    let f = |q: f64| loss.evaluate(q).1 * q * q * q * (-0.5 * q).exp() / 16.0;
    let (steps, end) = (4000, 160.0);
    let h = end / steps as f64;
    let sum: f64 = (0..=steps)
        .map(|k| {
            let weight = if k == 0 || k == steps {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            weight * f(k as f64 * h)
        })
        .sum();
    sum * h / 3.0 / 6.0
}
/// Moment estimates of the variance components from residuals:
/// `E|e_r|² = 3·s_r`, `E[e_t·(p × e_r)] = 2|p|²·σ²_ar`, and `E[(p̂·e_t)²] = σ²_t` (along the
/// lever arm the robot's rotation noise does not move the translation; across it its share,
/// `|p|·σ_ar` ≈ 10 mm at 1°, would swamp `σ_t`).
fn moments(robot: &[Iso3], camera: &[Iso3], x: &Iso3, y: &Iso3, side: Side) -> Variances {
    let y_inv = y.inverse();
    let (mut rr, mut cross, mut along, mut pp) = (0.0, 0.0, 0.0, 0.0);
    for (a, b) in robot.iter().zip(camera) {
        let xb = x * b;
        let axb = a * xb;
        let e = se3::log(&(y_inv * axb));
        let (er, et): (Vector3<f64>, Vector3<f64>) = se3::split(&e);
        let p = lever(side, &xb, &axb);
        rr += er.norm_squared();
        cross += et.dot(&p.cross(&er));
        along += if p.norm_squared() > 0.0 {
            p.normalize().dot(&et).powi(2)
        } else {
            et.norm_squared() / 3.0
        };
        pp += 2.0 * p.norm_squared();
    }
    let n = robot.len() as f64;
    let s_r = rr / (3.0 * n);
    let robot_rot = if pp > 0.0 { cross / pp } else { 0.5 * s_r }.clamp(0.01 * s_r, 0.99 * s_r);
    Variances {
        robot_rot,
        camera_rot: s_r - robot_rot,
        pos: along / n,
    }
}

fn validate(options: &Options) -> Result<(), HandEyeError> {
    let bad = |what: &str, v: f64| {
        Err(HandEyeError::InvalidOption(format!(
            "{what} must be positive and finite, got {v}"
        )))
    };
    if options.max_iterations == 0 {
        return Err(HandEyeError::InvalidOption(
            "max_iterations must be at least 1".into(),
        ));
    }
    if !(options.step_tolerance.is_finite() && options.step_tolerance > 0.0) {
        return bad("step_tolerance", options.step_tolerance);
    }
    if !(options.noise_tolerance.is_finite() && options.noise_tolerance > 0.0) {
        return bad("noise_tolerance", options.noise_tolerance);
    }
    match options.loss {
        Loss::Trivial => {}
        Loss::Huber { scale } | Loss::Cauchy { scale } => {
            if !(scale.is_finite() && scale > 0.0) {
                return bad("the loss scale", scale);
            }
        }
    }
    if let Some(n) = options.noise {
        for (what, v) in [
            ("the robot's rotation noise", n.robot.rot),
            ("the robot's position noise", n.robot.pos),
            ("the camera's rotation noise", n.camera.rot),
            ("the camera's position noise", n.camera.pos),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(HandEyeError::InvalidOption(format!(
                    "{what} must be non-negative and finite, got {v}"
                )));
            }
        }
        if n.robot.rot + n.camera.rot == 0.0 || n.robot.pos + n.camera.pos == 0.0 {
            return Err(HandEyeError::InvalidOption(
                "the noise levels give zero rotation or position noise: the likelihood has no weights; leave them unset to estimate them".into(),
            ));
        }
    }
    Ok(())
}

/// `X` and `Y` by maximum likelihood from absolute poses with `A_i·X·B_i = Y` (the same inputs
/// as [`crate::axxb::park`]: robot `T_base_gripper`, camera `T_camera_target`), started from
/// [`axyb::shah`]. Returns `(X, Y)` in the report.
///
/// ```
/// use armcal_handeye::{ml, testing};
/// let (robot, camera, x, y) = testing::random_scene(12, 1);
/// let report = ml::axyb(&robot, &camera, &ml::Options::default()).unwrap();
/// assert!(report.status.is_usable());
/// assert!((report.x.rotation.inverse() * x.rotation).angle() < 1e-9);
/// assert!((report.y.translation.vector - y.translation.vector).norm() < 1e-9);
/// ```
pub fn axyb(robot: &[Iso3], camera: &[Iso3], options: &Options) -> Result<MlReport, HandEyeError> {
    check("lm", robot, camera, 3)?;
    validate(options)?;
    check_axes(
        "robot rotations relative to the first pose",
        relative_rotations(robot),
    )?;
    // Shah on A_i·X = Y·B_i⁻¹.
    let start = axyb::shah_core(robot.len(), |i| (robot[i], camera[i].inverse()))?;
    solve(robot, camera, start, "shah", options)
}

/// The same maximum likelihood for AX = XB users: `X` from the absolute poses with the
/// target's pose `Y` as a nuisance unknown (absolute residuals are independent; motions would
/// correlate neighbouring ones). It is the estimate of [`axyb()`] (same model, same data, same
/// start: Shah, which needs nothing AX = XB does not), returned for `X`; [`refine`] starts from
/// another estimate, e.g. [`crate::axxb::park`]'s with [`target_from`].
pub fn axxb(robot: &[Iso3], camera: &[Iso3], options: &Options) -> Result<MlReport, HandEyeError> {
    axyb(robot, camera, options)
}

/// The target's pose implied by a hand-eye estimate: the chordal mean of the loop closures
/// `A_i·X·B_i`, each an estimate of `Y`.
pub fn target_from(robot: &[Iso3], camera: &[Iso3], x: &Iso3) -> Result<Iso3, HandEyeError> {
    check("lm", robot, camera, 1)?;
    let mut r = Matrix3::zeros();
    let mut t = Vector3::zeros();
    for (a, b) in robot.iter().zip(camera) {
        let c = a * x * b;
        r += c.rotation.to_rotation_matrix().into_inner();
        t += c.translation.vector;
    }
    let rotation = so3::project_to_rotation(&r).ok_or_else(|| {
        HandEyeError::Degenerate("the loop closures A·X·B scatter over all rotations".into())
    })?;
    Ok(Iso3::from_parts(
        Translation3::from(t / robot.len() as f64),
        UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}

/// The maximum likelihood from a given start `(X, Y)` (`start` is `"given"` in the report).
///
/// ```
/// use armcal_handeye::{axxb, ml, testing};
/// let (robot, camera, x, _) = testing::random_scene(12, 2);
/// let park = axxb::park(&robot, &camera).unwrap();
/// let y0 = ml::target_from(&robot, &camera, &park).unwrap();
/// let report = ml::refine(&robot, &camera, park, y0, &ml::Options::default()).unwrap();
/// assert!((report.x.rotation.inverse() * x.rotation).angle() < 1e-9);
/// ```
pub fn refine(
    robot: &[Iso3],
    camera: &[Iso3],
    x: Iso3,
    y: Iso3,
    options: &Options,
) -> Result<MlReport, HandEyeError> {
    check("lm", robot, camera, 3)?;
    validate(options)?;
    check_axes(
        "robot rotations relative to the first pose",
        relative_rotations(robot),
    )?;
    let finite = |t: &Iso3| {
        t.translation.vector.iter().all(|v| v.is_finite())
            && t.rotation.coords.iter().all(|v| v.is_finite())
    };
    if !finite(&x) || !finite(&y) {
        return Err(HandEyeError::InvalidOption(
            "the start (X, Y) is not finite".into(),
        ));
    }
    solve(robot, camera, (x, y), "given", options)
}

/// `‖ẽ_i‖²`, the squared norm of each stop's whitened loop residual at `(X, Y)` under the
/// noise levels `noise` (e.g. a report's), with the lever arms at `X`: χ²-distributed with 6
/// degrees of freedom at the truth. What [`crate::judgement`] tests a closed form's estimate
/// with.
pub fn stop_squares(
    robot: &[Iso3],
    camera: &[Iso3],
    x: &Iso3,
    y: &Iso3,
    noise: &NoiseLevels,
    side: Side,
) -> Result<Vec<f64>, HandEyeError> {
    check("lm", robot, camera, 1)?;
    let levels = [noise.robot_rot, noise.camera_rot, noise.pos];
    if levels.iter().any(|v| !(v.is_finite() && *v >= 0.0))
        || noise.robot_rot + noise.camera_rot == 0.0
        || noise.pos == 0.0
    {
        return Err(HandEyeError::InvalidOption(format!(
            "noise levels {levels:?}: expected finite, with positive rotation and position noise"
        )));
    }
    let model = Model {
        robot,
        camera,
        side,
        loss: Loss::Trivial,
        kappa: 1.0,
    };
    Ok(model.squares(x, y, &Variances::from_levels(noise)))
}

/// What the objective and the variance step need besides a pass.
#[derive(Debug, Clone, Copy)]
struct Likelihood {
    /// Whether the variances are estimated.
    estimate: bool,
    /// The dof factor `c = (6N − 12)/6N` of the log det.
    c: f64,
    /// `κ` of the loss ([`consistency_factor`]).
    kappa: f64,
    /// The variances' floors ([`Variances::floors`]).
    floors: [f64; 3],
}

impl Likelihood {
    /// `Φ` at a pass: `Σ ρ/κ + c·Σ log det S` (known noise: `Σ ρ`).
    fn objective(&self, p: &Pass) -> f64 {
        if self.estimate {
            p.quadratic / self.kappa + self.c * p.log_det
        } else {
            p.quadratic
        }
    }

    /// `Φ` at a pass with the previous iterate's lever arms.
    fn test_objective(&self, p: &Pass) -> f64 {
        if self.estimate {
            p.test_quadratic / self.kappa + self.c * p.test_log_det
        } else {
            p.test_quadratic
        }
    }
}

/// The Newton step on `Φ(θ, s) = Σ [ρ(ẽᵀ·ẽ)/κ + c·log det S]` in the poses `θ` and the
/// log-variances `η = log s` jointly: with the Gauss–Newton `2H/κ` for `Φ_θθ`, the observed
/// coupling `Φ_θs = −2C/κ` and the Fisher information `c·F` for `Φ_ss`,
/// `[[2H, −2C·D], [−2D·Cᵀ/κ, c·D·F·D]]·[δθ; δη] = −[2g; D·(c·F·s − q)]` (first row times κ)
/// with `D = diag(s)`, solved through the Schur complement in `δθ`. The coupling matters at
/// small N, where alternating the two updates converges only linearly (rate ≈ 0.5 at N = 28).
/// With known noise, or when the Schur complement is not positive definite, the two are
/// decoupled (Gauss–Newton and Fisher scoring). `λ` damps both blocks (Levenberg–Marquardt).
/// Returns `(δθ, δs)`: `δs` is the outer loop's variance update, `δθ` warm-starts the engine's
/// pose solve at the new variances.
fn step(
    p: &Pass,
    s: &Variances,
    likelihood: &Likelihood,
    lambda: f64,
    radius: f64,
    far: bool,
) -> Option<(Vector12, Vector3<f64>, bool)> {
    let (floors, c) = (likelihood.floors, likelihood.c);
    let two = 2.0 / likelihood.kappa;
    let mut h = p.h;
    for k in 0..12 {
        h[(k, k)] *= 1.0 + lambda;
    }
    if !likelihood.estimate {
        return Some((-h.cholesky()?.solve(&p.g), Vector3::zeros(), false));
    }
    // In η = log s (the likelihood is closer to quadratic in log-variances, and s stays
    // positive): ∂/∂η = s·∂/∂s.
    let sv = Vector3::new(s.robot_rot, s.camera_rot, s.pos);
    let d = Matrix3::from_diagonal(&sv);
    let fisher = d * Matrix3::from_fn(|k, m| p.fisher[k][m]) * d * c;
    let psi =
        fisher * Vector3::repeat(1.0) - sv.component_mul(&Vector3::from_column_slice(&p.fitted));
    // Far from the solution the expected information (Fisher), close to it the observed one,
    // D·(O − c·F)·D + diag(ψ_η), where that is positive definite.
    let observed =
        d * Matrix3::from_fn(|k, m| p.observed[k][m]) * d - fisher + Matrix3::from_diagonal(&psi);
    let damp = |mut m: Matrix3<f64>| {
        for k in 0..3 {
            m[(k, k)] *= 1.0 + lambda;
        }
        m
    };
    let joint =
        |f: Matrix3<f64>, free: [bool; 3], g: &Vector12| -> Option<(Vector12, Vector3<f64>)> {
            let (mut f, mut psi, mut coupling) = (f, psi, p.coupling * d);
            for k in (0..3).filter(|k| !free[*k]) {
                f.row_mut(k).fill(0.0);
                f.column_mut(k).fill(0.0);
                f[(k, k)] = 1.0;
                psi[k] = 0.0;
                coupling.column_mut(k).fill(0.0);
            }
            let f_chol = f.cholesky()?;
            // δη = F_η⁻¹·((2/κ)·C_ηᵀδθ − ψ_η); (H − (2/κ)·C_η·F_η⁻¹·C_ηᵀ)·δθ = −g − C_η·F_η⁻¹·ψ_η.
            let schur = h - coupling * f_chol.solve(&coupling.transpose()) * two;
            Some(match schur.cholesky() {
                Some(ch) => {
                    let delta = -ch.solve(&(g + coupling * f_chol.solve(&psi)));
                    (
                        delta,
                        f_chol.solve(&(coupling.transpose() * delta * two - psi)),
                    )
                }
                None => (-h.cholesky()?.solve(g), -f_chol.solve(&psi)),
            })
        };
    // A variance heading for zero (a much more precise stream, e.g. a robot against a camera)
    // would crawl there in η, about e-fold per iteration, and a variance at its floor has no
    // usable curvature in η. Such components leave the joint system (active bounds): a
    // component whose scoring step in s (Fisher, linear in s, without the coupling, which is
    // unreliable far from the solution) reaches the floor goes there; one at the floor stays
    // or, if the scoring step raises it, takes that step. Their change enters the poses'
    // gradient to first order, g − C_k·Δs_k.
    let eta_scoring = -damp(fisher).cholesky()?.solve(&psi);
    let bound: [bool; 3] = std::array::from_fn(|k| {
        sv[k] <= 1.01 * floors[k] || sv[k] * (1.0 + eta_scoring[k]) <= 1.01 * floors[k]
    });
    let ds_bound = Vector3::from_fn(|k, _| {
        if !bound[k] {
            0.0
        } else if sv[k] <= 1.01 * floors[k] && eta_scoring[k] > 0.0 {
            sv[k] * eta_scoring[k]
        } else {
            floors[k] - sv[k]
        }
    });
    let f = damp(if !far && observed.cholesky().is_some() {
        observed
    } else {
        fisher
    });
    let (mut delta, mut eta) = joint(f, bound.map(|b| !b), &(p.g - p.coupling * ds_bound))?;
    // A trust region on the free components: at most a factor e^radius per iteration (the
    // split between the two rotation noises is poorly determined, and a step along it can be
    // large).
    let largest = (0..3)
        .filter(|k| !bound[*k])
        .map(|k| eta[k].abs())
        .fold(0.0, f64::max);
    let limited = largest > radius;
    if limited {
        delta *= radius / largest;
        eta *= radius / largest;
    }
    let ds = Vector3::from_fn(|k, _| {
        if bound[k] {
            ds_bound[k]
        } else {
            sv[k] * eta[k].exp_m1()
        }
    });
    Some((delta, ds, limited))
}

/// The variances' trust region ([`step`]): a factor e^0.7 = 2 per re-weighting, doubled (in
/// `η = log s`) after each accepted re-weighting it limited, up to a factor e^2.8 = 16 (a
/// robust fit starts from levels inflated by the outliers, hundreds of times too large), and
/// reset when a re-weighting is rejected.
const RADIUS: (f64, f64) = (0.7, 2.8);

/// The engine's covariance over `[δX; δY]` (NaN if it has none: a singular information).
fn covariance_of(report: Option<&LmReport>) -> Matrix12 {
    report
        .and_then(|r| r.covariance.as_ref())
        .filter(|c| c.matrix.nrows() == 12 && c.matrix.ncols() == 12)
        .map(|c| Matrix12::from_fn(|i, j| c.matrix[(i, j)]))
        .unwrap_or_else(|| Matrix12::from_element(f64::NAN))
}

/// One engine solve of the poses with frozen weights, from `(X, Y)`.
fn engine(
    frozen: &Frozen<'_>,
    (x, y): (Iso3, Iso3),
    max_iterations: usize,
    step_tolerance: f64,
) -> Result<(LmReport, Iso3, Iso3), HandEyeError> {
    let settings = LmSettings {
        max_iterations,
        step_tolerance,
        ..LmSettings::default()
    };
    let lm = LevenbergMarquardt::new(settings)
        .map_err(|e| HandEyeError::InvalidOption(e.to_string()))?;
    let report = lm
        .solve(frozen, blocks(&x, &y))
        .map_err(|e| HandEyeError::Numerical(format!("the maximum likelihood's solve: {e}")))?;
    let (Some(bx), Some(by)) = (report.blocks.first(), report.blocks.get(1)) else {
        return Err(HandEyeError::Numerical(
            "the engine returned no pose blocks".into(),
        ));
    };
    let (x, y) = (Se3::load(&bx.value), Se3::load(&by.value));
    Ok((report, x, y))
}

/// The outcome of the re-weighted solves on one set of stops.
struct Fit {
    x: Iso3,
    y: Iso3,
    s: Variances,
    status: Status,
    reweighting: Termination,
    iterations: usize,
    solves: usize,
    cost_history: Vec<f64>,
    /// The engine's report of the solve that gave the estimate.
    last: Option<LmReport>,
}

/// The re-weighted engine solves on the stops `robot`, `camera` from `(X, Y)` and the
/// variances `s0` (within their `floors`), with at most `budget` engine iterations (`used`
/// already spent by earlier fits of the same solve).
#[allow(clippy::too_many_arguments)]
fn fit(
    robot: &[Iso3],
    camera: &[Iso3],
    (mut x, mut y): (Iso3, Iso3),
    s0: Variances,
    floors: [f64; 3],
    length: f64,
    options: &Options,
    (used, budget): (usize, usize),
) -> Result<Fit, HandEyeError> {
    let n = robot.len() as f64;
    let side = options.robot_side;
    let estimate = options.noise.is_none();
    let model = Model {
        robot,
        camera,
        side,
        loss: options.loss,
        kappa: consistency_factor(options.loss),
    };
    let likelihood = Likelihood {
        estimate,
        // With the dof factor on the log det, the stationarity in s is Σ zᵀG_kz = c·Σ tr(S⁻¹G_k).
        c: (6.0 * n - 12.0) / (6.0 * n),
        kappa: model.kappa,
        floors,
    };
    let mut s = s0;
    let mut current = model.pass(&x, &y, &s, estimate, None);
    let mut cost = likelihood.objective(&current);
    let mut cost_history = vec![cost];
    let mut frozen = Frozen::new(&model);
    let (mut lambda, mut radius) = (0.0, RADIUS.0);
    let (mut iterations, mut solves) = (0, 0);
    // The engine's report of the solve that gave the current estimate.
    let mut last: Option<LmReport> = None;
    // Whether the last accepted move was beyond one standard deviation (or there was none yet).
    let mut far = true;
    let (status, reweighting) = loop {
        let Some((delta, ds, limited)) = step(&current, &s, &likelihood, lambda, radius, far)
        else {
            break (
                Status::NumericallySingular,
                Termination::new("singular_normal_equations", 0.0, 0.0),
            );
        };
        let s_trial = s.plus(&ds).floored(&floors);
        let noise_change = s_trial.largest_relative_change(&s);
        let step_sigma = (delta.transpose() * current.h * delta)[(0, 0)]
            .max(0.0)
            .sqrt();
        let rounding = (0..12)
            .map(|k| {
                let unit = if k % 6 < 3 { 1.0 } else { length };
                delta[k].abs() / unit
            })
            .fold(0.0, f64::max);
        if let Some(report) = &last
            && noise_change < options.noise_tolerance
        {
            let settled = if step_sigma < options.step_tolerance {
                Some(Termination::new(
                    "weights_settled",
                    step_sigma,
                    options.step_tolerance,
                ))
            } else if rounding < 1e-14 {
                Some(Termination::new(
                    "weights_settled_at_rounding",
                    rounding,
                    1e-14,
                ))
            } else {
                None
            };
            if let Some(settled) = settled {
                // The last step, below the tolerances, is taken without another solve: the
                // estimate is then within its square of the fixed point instead of within the
                // step (from any start the same to about 1e-6 standard deviations).
                x *= se3::exp(&delta.fixed_rows::<6>(0).into_owned());
                y *= se3::exp(&delta.fixed_rows::<6>(6).into_owned());
                s = s_trial;
                break (Status::from(report.status), settled);
            }
        }
        if iterations >= budget {
            break (
                Status::MaxIterations,
                Termination::new(
                    "max_iterations",
                    (used + iterations) as f64,
                    options.max_iterations as f64,
                ),
            );
        }
        // The poses at the trial variances, the lever arms frozen at X, warm-started by the
        // joint step's pose part.
        frozen.freeze(&x, &s_trial, side);
        let warm = (
            x * se3::exp(&delta.fixed_rows::<6>(0).into_owned()),
            y * se3::exp(&delta.fixed_rows::<6>(6).into_owned()),
        );
        // An inexact Newton iteration: each solve to a tenth of the outer step (between a
        // tenth of the tolerance and one standard deviation), so that early solves at poor
        // variances stop early and the last ones leave nothing the outer test would see.
        let inner_tolerance = (0.1 * step_sigma).clamp(
            0.1 * options.step_tolerance,
            options.step_tolerance.max(1.0),
        );
        let (report, x_trial, y_trial) =
            engine(&frozen, warm, budget - iterations, inner_tolerance)?;
        iterations += report.iterations;
        solves += 1;
        let solved = report.status;
        let trial = model.pass(&x_trial, &y_trial, &s_trial, estimate, Some(&x));
        // Accept what does not increase the objective of the lever arms the solve was computed
        // with, beyond rounding.
        let accepted = trial.test_quadratic.is_finite()
            && likelihood.test_objective(&trial) <= cost + 1e-12 * cost.abs().max(1.0);
        if accepted {
            let moved = Vector12::from_fn(|k, _| {
                let d = if k < 6 {
                    se3::minus(&x_trial, &x)
                } else {
                    se3::minus(&y_trial, &y)
                };
                d[k % 6]
            });
            far = (moved.transpose() * current.h * moved)[(0, 0)] > 1.0;
            x = x_trial;
            y = y_trial;
            s = s_trial;
            current = trial;
            cost = likelihood.objective(&current);
            cost_history.push(cost);
            lambda *= 0.1;
            if lambda < 1e-10 {
                lambda = 0.0;
            }
            if limited {
                radius = (2.0 * radius).min(RADIUS.1);
            }
        } else {
            lambda = if lambda > 0.0 { lambda * 10.0 } else { 1e-4 };
            radius = RADIUS.0;
        }
        if solved != LmStatus::Converged {
            let termination = Termination::new(
                report.termination.0.clone(),
                report.termination.1,
                report.termination.2,
            );
            if accepted || last.is_none() {
                last = Some(report);
            }
            break (Status::from(solved), termination);
        }
        if accepted {
            last = Some(report);
        }
    };
    Ok(Fit {
        x,
        y,
        s,
        status,
        reweighting,
        iterations,
        solves,
        cost_history,
        last,
    })
}

/// How often a robust fit with estimated noise is repeated without the stops it finds beyond
/// [`Consistency`]'s χ²₆ quantile (at most; it stops when that set no longer changes).
const MAX_REFITS: usize = 3;

/// The re-weighted engine solves from a start `(X, Y)` ([`fit`]), with a robust loss and
/// estimated noise refitted without the stops beyond 4.7σ; the inputs are checked.
///
/// Why the refit: the loss bounds a stop's pull on the poses, but not its share of the
/// variances: each outlier adds up to the loss's `c²` to the weighted squares (a swapped pose
/// pair, hundreds of σ off, raised the camera's rotation noise 2–4×, and its position noise
/// 3–8×, with Cauchy at scale 5 and 3 of 28 stops swapped). A stop whose whitened residual
/// after the robust fit is beyond the χ²₆ quantile at 1 − 10⁻³ (22.5, 4.7σ; one clean stop in
/// a thousand) is left out and the fit repeated from its estimate; the loss still acts on the
/// others, and every stop is reported ([`MlReport::stop_sigmas`], [`MlReport::downweighted`]).
fn solve(
    robot: &[Iso3],
    camera: &[Iso3],
    (x, y): (Iso3, Iso3),
    start: &'static str,
    options: &Options,
) -> Result<MlReport, HandEyeError> {
    let n = robot.len();
    let nf = n as f64;
    let side = options.robot_side;
    let length = (robot
        .iter()
        .chain(camera)
        .map(|t| t.translation.vector.norm_squared())
        .sum::<f64>()
        / (2.0 * nf))
        .sqrt()
        .max(1e-3);
    let estimate = options.noise.is_none();
    let s0 = match &options.noise {
        Some(noise) => Variances::from_noise(noise),
        None => moments(robot, camera, &x, &y, side),
    };
    // Fixed floors (from the starting levels), so that a component held at its floor stays put.
    let floors = s0.floors(length);
    let mut result = fit(
        robot,
        camera,
        (x, y),
        s0.floored(&floors),
        floors,
        length,
        options,
        (0, options.max_iterations),
    )?;
    let all = Model {
        robot,
        camera,
        side,
        loss: options.loss,
        kappa: consistency_factor(options.loss),
    };
    let reject = Consistency::chi_square(0.0, 6, 0).threshold;
    let mut excluded: Vec<usize> = Vec::new();
    if estimate && options.loss != Loss::Trivial {
        for _ in 0..MAX_REFITS {
            if result.status != Status::Converged || result.iterations >= options.max_iterations {
                break;
            }
            let squares = all.squares(&result.x, &result.y, &result.s);
            let out: Vec<usize> = (0..n).filter(|i| squares[*i] > reject).collect();
            if out == excluded {
                break;
            }
            let kept: Vec<usize> = (0..n).filter(|i| squares[*i] <= reject).collect();
            let (r, c): (Vec<Iso3>, Vec<Iso3>) =
                kept.iter().map(|&i| (robot[i], camera[i])).unzip();
            // Too few left, or the rest about one axis: keep the robust fit of all.
            if 2 * kept.len() < n
                || kept.len() < 3
                || check_axes("kept", relative_rotations(&r)).is_err()
            {
                break;
            }
            let refit = fit(
                &r,
                &c,
                (result.x, result.y),
                result.s,
                floors,
                length,
                options,
                (
                    result.iterations,
                    options.max_iterations - result.iterations,
                ),
            )?;
            let mut cost_history = std::mem::take(&mut result.cost_history);
            cost_history.extend(refit.cost_history.iter().copied());
            result = Fit {
                iterations: result.iterations + refit.iterations,
                solves: result.solves + refit.solves,
                cost_history,
                ..refit
            };
            excluded = out;
        }
    }
    let Fit {
        x,
        y,
        s,
        status,
        reweighting,
        iterations,
        solves,
        cost_history,
        last,
    } = result;
    let dof = 6.0 * nf - 12.0;
    let termination = last.as_ref().map_or_else(
        || reweighting.clone(),
        |r| Termination::new(r.termination.0.clone(), r.termination.1, r.termination.2),
    );
    let squares = all.squares(&x, &y, &s);
    let fits: Vec<RowFit> = squares
        .iter()
        .map(|&squared| RowFit {
            // Only the squares enter the test.
            whitened: Vec::new(),
            squared,
            dim: 6,
            loss: options.loss,
        })
        .collect();
    let consistency = Consistency::of_inliers(&fits, (0.0, 0), 12);
    let status = if status == Status::Converged && !consistency.consistent {
        Status::Inconsistent
    } else {
        status
    };
    let noise = NoiseLevels {
        robot_rot: s.robot_rot.sqrt(),
        camera_rot: s.camera_rot.sqrt(),
        pos: s.pos.sqrt(),
        estimated: estimate,
    };
    Ok(MlReport {
        x,
        y,
        start,
        status,
        termination,
        reweighting,
        iterations,
        solves,
        cost_history,
        noise,
        loss: options.loss,
        rms_whitened: (squares.iter().sum::<f64>() / dof).sqrt(),
        stop_sigmas: squares.iter().map(|q| q.sqrt()).collect(),
        downweighted: fits
            .iter()
            .enumerate()
            .filter(|(_, f)| f.is_outlier())
            .map(|(i, _)| i)
            .collect(),
        excluded,
        consistency,
        covariance: covariance_of(last.as_ref()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing;

    fn noisy_scene(n: usize, seed: u64) -> (Vec<Iso3>, Vec<Iso3>, Iso3, Iso3) {
        let (robot, camera, x, y) = testing::random_scene(n, seed);
        let sigma = Sigma {
            rot: 0.02,
            pos: 2e-3,
        };
        let (r, c) = testing::noisy(&robot, &camera, seed, sigma, sigma);
        (r, c, x, y)
    }

    fn variances() -> Variances {
        Variances {
            robot_rot: 3e-4,
            camera_rot: 2e-4,
            pos: 4e-6,
        }
    }

    fn model<'a>(robot: &'a [Iso3], camera: &'a [Iso3], side: Side, loss: Loss) -> Model<'a> {
        Model {
            robot,
            camera,
            side,
            loss,
            kappa: consistency_factor(loss),
        }
    }

    /// The straightforward pass (se3 Jacobians and adjoints, column-by-column whitening) that
    /// [`Model::pass`] is tested against.
    fn pass_reference(
        m: &Model<'_>,
        x: &Iso3,
        y: &Iso3,
        s: &Variances,
        statistics: bool,
        test: Option<&Iso3>,
    ) -> Pass {
        let y_inv = y.inverse();
        let mut out = Pass::empty();
        for (a, b) in m.robot.iter().zip(m.camera) {
            let xb = x * b;
            let axb = a * xb;
            let e = se3::log(&(y_inv * axb));
            let w = Weights::new(s).at(lever(m.side, &xb, &axb));
            let (er, et) = w.apply(&e.fixed_rows::<3>(0).into(), &e.fixed_rows::<3>(3).into());
            let ew = se3::join(&er, &et);
            let (rho, d_rho) = m.loss.evaluate(ew.norm_squared());
            if let Some(x_old) = test {
                let xb_old = x_old * b;
                let w_old = Weights::new(s).at(lever(m.side, &xb_old, &(a * xb_old)));
                let (r, t) =
                    w_old.apply(&e.fixed_rows::<3>(0).into(), &e.fixed_rows::<3>(3).into());
                out.test_quadratic += m.loss.evaluate(r.norm_squared() + t.norm_squared()).0;
                out.test_log_det += w_old.log_det();
            }
            // J = [J_r⁻¹(e)·Ad(B⁻¹), −J_l⁻¹(e)], J_l⁻¹(e) = J_r⁻¹(−e).
            let mut j = SMatrix::<f64, 6, 12>::zeros();
            j.fixed_view_mut::<6, 6>(0, 0)
                .copy_from(&(se3::right_jacobian_inverse(&e) * se3::adjoint(&b.inverse())));
            j.fixed_view_mut::<6, 6>(0, 6)
                .copy_from(&-se3::right_jacobian_inverse(&-e));
            let mut jw = SMatrix::<f64, 6, 12>::zeros();
            for c in 0..12 {
                let (r, t) = w.apply(
                    &j.fixed_view::<3, 1>(0, c).into_owned(),
                    &j.fixed_view::<3, 1>(3, c).into_owned(),
                );
                jw.fixed_view_mut::<3, 1>(0, c).copy_from(&r);
                jw.fixed_view_mut::<3, 1>(3, c).copy_from(&t);
            }
            out.h += jw.transpose() * jw * d_rho;
            out.g += jw.transpose() * ew * d_rho;
            out.quadratic += rho;
            out.raw += ew.norm_squared();
            out.log_det += w.log_det();
            // z = S⁻¹·e = Lᵀ·ẽ.
            let zt = w.c_inv_sqrt(&et);
            let zr = er * w.inv_sqrt_s_r + w.p.cross(&zt) * w.lambda;
            let u1 = zr - w.p.cross(&zt);
            let weight = d_rho / m.kappa;
            out.fitted[0] += weight * u1.norm_squared();
            out.fitted[1] += weight * zr.norm_squared();
            out.fitted[2] += weight * zt.norm_squared();
            if !statistics {
                continue;
            }
            w.noise_statistics(&u1, &zr, &zt, weight, &mut out);
            let d2_rho = loss_curvature(m.loss, ew.norm_squared());
            let fit = Vector3::new(u1.norm_squared(), zr.norm_squared(), zt.norm_squared());
            for k in 0..3 {
                for l in 0..3 {
                    out.observed[k][l] += d2_rho / m.kappa * fit[k] * fit[l];
                }
            }
            out.coupling += jw.transpose() * ew * fit.transpose() * d2_rho;
            // L·G_k·z = (L·U_k)·(U_kᵀ·z) with L·U_1 = [I/√s_r; (1 − λ)·C^{-1/2}·P],
            // L·U_2 = [I/√s_r; −λ·C^{-1/2}·P], L·U_3 = [0; C^{-1/2}].
            let mut v = SMatrix::<f64, 6, 3>::zeros();
            v.fixed_view_mut::<3, 1>(0, 0)
                .copy_from(&(u1 * w.inv_sqrt_s_r));
            v.fixed_view_mut::<3, 1>(3, 0)
                .copy_from(&(w.c_inv_sqrt(&w.p.cross(&u1)) * (1.0 - w.lambda)));
            v.fixed_view_mut::<3, 1>(0, 1)
                .copy_from(&(zr * w.inv_sqrt_s_r));
            v.fixed_view_mut::<3, 1>(3, 1)
                .copy_from(&(w.c_inv_sqrt(&w.p.cross(&zr)) * -w.lambda));
            v.fixed_view_mut::<3, 1>(3, 2).copy_from(&w.c_inv_sqrt(&zt));
            out.coupling += jw.transpose() * v * d_rho;
        }
        out
    }

    #[test]
    fn jacobian_polynomial_is_the_se3_right_jacobian_inverse() {
        let rho = Vector3::new(0.3, -0.2, 0.5);
        for t in [
            0.0, 1e-9, 1e-4, 0.01, 0.049, 0.051, 0.19, 0.21, 0.3, 1.5, 2.5, 3.1,
        ] {
            let axis = Vector3::new(1.0, 2.0, -2.0).normalize();
            let xi = se3::join(&(axis * t), &rho);
            let (theta, rho) = se3::split(&xi);
            let (c2, c4) = jacobian_coefficients(t, t.cos(), t.sin());
            let stop = Stop {
                theta,
                rho,
                t,
                c2,
                c4,
                c_so3: c2 - c4 * t * t,
                rb_t: Matrix3::identity(),
                p_b: Vector3::zeros(),
                r_axb: Matrix3::identity(),
                t_axb: Vector3::zeros(),
            };
            // With B = I, J_r⁻¹·Ad(B⁻¹) = J_r⁻¹: M_r and N_r are its blocks.
            let j = stop.jacobian();
            let (m, n) = (j.m_rb, j.n_rb);
            // An independent reference: J_r = Σ (−ad)ⁿ/(n+1)! summed to convergence, inverted.
            let mut ad = nalgebra::Matrix6::zeros();
            ad.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&theta.cross_matrix());
            ad.fixed_view_mut::<3, 3>(3, 3)
                .copy_from(&theta.cross_matrix());
            ad.fixed_view_mut::<3, 3>(3, 0)
                .copy_from(&rho.cross_matrix());
            let (mut term, mut jr) = (nalgebra::Matrix6::identity(), nalgebra::Matrix6::identity());
            for n in 1..60 {
                term = term * (-ad) / (n as f64 + 1.0);
                jr += term;
            }
            let reference = jr.try_inverse().unwrap();
            assert!((reference - se3::right_jacobian_inverse(&xi)).norm() < 1e-10);
            let e = (reference.fixed_view::<3, 3>(0, 0) - m).norm()
                + (reference.fixed_view::<3, 3>(3, 3) - m).norm()
                + (reference.fixed_view::<3, 3>(3, 0) - n).norm();
            assert!(e < 1e-13, "t = {t}: {e:e}");
            // J_l⁻¹(e) = J_r⁻¹(−e).
            let left = se3::right_jacobian_inverse(&-xi);
            let e = (left.fixed_view::<3, 3>(0, 0) - j.m_l).norm()
                + (left.fixed_view::<3, 3>(3, 0) - j.n_l).norm();
            assert!(e < 1e-12, "t = {t}: {e:e}");
        }
    }

    #[test]
    fn rotation_log_matches_so3() {
        for t in [
            0.0,
            1e-12,
            1e-5,
            0.5,
            2.0,
            2.7,
            3.0,
            std::f64::consts::PI - 1e-5,
        ] {
            let w = Vector3::new(-0.3, 0.8, 0.2).normalize() * t;
            let r = so3::exp(&w).into_inner();
            let (theta, angle, cos, sin) = rotation_log(&r);
            assert!((theta - w).norm() < 1e-12, "{t}");
            assert!((angle - t).abs() < 1e-12 && (cos - t.cos()).abs() < 1e-12);
            assert!((sin - t.sin()).abs() < 1e-12);
        }
    }

    fn close(a: f64, b: f64, scale: f64) -> bool {
        (a - b).abs() <= 1e-9 * scale.max(a.abs()).max(b.abs())
    }

    #[test]
    fn fast_pass_matches_the_reference() {
        let (robot, camera, x, y) = noisy_scene(9, 3);
        let s = variances();
        let x_old = x * se3::exp(&Vector6::new(0.01, 0.0, -0.01, 0.002, 0.0, 0.001));
        for side in [Side::Right, Side::Left] {
            for loss in [Loss::Trivial, Loss::Cauchy { scale: 2.0 }] {
                for statistics in [false, true] {
                    let m = model(&robot, &camera, side, loss);
                    let f = m.pass(&x, &y, &s, statistics, Some(&x_old));
                    let r = pass_reference(&m, &x, &y, &s, statistics, Some(&x_old));
                    let hs = r.h.amax();
                    for (a, b) in f.h.iter().zip(r.h.iter()) {
                        assert!(close(*a, *b, hs), "H {a} vs {b} ({side:?}, {loss:?})");
                    }
                    let gs = r.g.amax();
                    for (a, b) in f.g.iter().zip(r.g.iter()) {
                        assert!(close(*a, *b, gs), "g {a} vs {b}");
                    }
                    for (a, b) in [
                        (f.quadratic, r.quadratic),
                        (f.raw, r.raw),
                        (f.log_det, r.log_det),
                        (f.test_quadratic, r.test_quadratic),
                        (f.test_log_det, r.test_log_det),
                    ] {
                        assert!(close(a, b, 1.0), "{a} vs {b}");
                    }
                    for k in 0..3 {
                        assert!(close(f.fitted[k], r.fitted[k], 1.0));
                        for l in 0..3 {
                            assert!(close(f.fisher[k][l], r.fisher[k][l], 1.0));
                            assert!(close(f.observed[k][l], r.observed[k][l], 1.0));
                        }
                    }
                    let cs = r.coupling.amax().max(1e-300);
                    for (a, b) in f.coupling.iter().zip(r.coupling.iter()) {
                        assert!(close(*a, *b, cs), "C {a} vs {b}");
                    }
                    let squares = m.squares(&x, &y, &s);
                    assert!(close(squares.iter().sum(), r.raw, 1.0));
                }
            }
        }
    }

    /// The engine's residual groups are the pass's whitened stops, and their Jacobians the
    /// derivatives of those residuals under right perturbations of X and Y (weights frozen).
    #[test]
    fn engine_residuals_and_jacobians_match_the_pass_and_finite_differences() {
        let (robot, camera, x, y) = noisy_scene(5, 4);
        let s = variances();
        for side in [Side::Right, Side::Left] {
            let m = model(&robot, &camera, side, Loss::Trivial);
            let mut frozen = Frozen::new(&m);
            frozen.freeze(&x, &s, side);
            let n = robot.len();
            let evaluate = |x: &Iso3, y: &Iso3, jac: bool| {
                let mut r = vec![0.0; 6 * n];
                let mut j: Vec<Vec<DMatrix<f64>>> =
                    (0..n).map(|_| vec![DMatrix::zeros(6, 6); 2]).collect();
                frozen
                    .evaluate(&blocks(x, y), &mut r, jac.then_some(j.as_mut_slice()))
                    .unwrap();
                (r, j)
            };
            let (r, j) = evaluate(&x, &y, true);
            let pass = m.pass(&x, &y, &s, false, None);
            assert!(close(r.iter().map(|v| v * v).sum(), pass.raw, 1.0));
            let h = 1e-6;
            for k in 0..12 {
                let d = Vector6::from_fn(|i, _| if i == k % 6 { h } else { 0.0 });
                let at = |sign: f64| {
                    if k < 6 {
                        evaluate(&(x * se3::exp(&(d * sign))), &y, false).0
                    } else {
                        evaluate(&x, &(y * se3::exp(&(d * sign))), false).0
                    }
                };
                let (plus, minus) = (at(1.0), at(-1.0));
                for i in 0..6 * n {
                    let fd = (plus[i] - minus[i]) / (2.0 * h);
                    let analytic = j[i / 6][k / 6][(i % 6, k % 6)];
                    assert!(
                        (fd - analytic).abs() < 1e-5 * analytic.abs().max(1.0),
                        "{side:?} row {i} column {k}: {fd} vs {analytic}"
                    );
                }
            }
        }
    }

    /// `[J_r⁻¹(e)·Ad(B⁻¹), −J_r⁻¹(−e)]` of the reference against central differences of
    /// `e = Log(Y⁻¹·A·X·B)` under right perturbations of X and Y.
    #[test]
    fn residual_jacobian_matches_finite_differences() {
        let (robot, camera, x, y) = noisy_scene(3, 5);
        let residual =
            |x: &Iso3, y: &Iso3, i: usize| se3::log(&(y.inverse() * robot[i] * x * camera[i]));
        for (i, b) in camera.iter().enumerate() {
            let e = residual(&x, &y, i);
            let jx = se3::right_jacobian_inverse(&e) * se3::adjoint(&b.inverse());
            let jy = -se3::right_jacobian_inverse(&-e);
            let h = 1e-6;
            for k in 0..6 {
                let d = Vector6::from_fn(|j, _| if j == k { h } else { 0.0 });
                let fx = (residual(&(x * se3::exp(&d)), &y, i)
                    - residual(&(x * se3::exp(&-d)), &y, i))
                    / (2.0 * h);
                let fy = (residual(&x, &(y * se3::exp(&d)), i)
                    - residual(&x, &(y * se3::exp(&-d)), i))
                    / (2.0 * h);
                assert!((fx - jx.column(k)).norm() < 1e-8, "X column {k}");
                assert!((fy - jy.column(k)).norm() < 1e-8, "Y column {k}");
            }
        }
    }

    /// `g = Σ ρ'·J̃ᵀ·ẽ` is half the derivative of the (robust) whitened cost with the lever
    /// arms held.
    #[test]
    fn gradient_matches_finite_differences_of_the_cost() {
        let (robot, camera, x, y) = noisy_scene(6, 8);
        let s = variances();
        for side in [Side::Right, Side::Left] {
            for loss in [Loss::Trivial, Loss::Huber { scale: 2.0 }] {
                let m = model(&robot, &camera, side, loss);
                let p = m.pass(&x, &y, &s, false, None);
                let h = 1e-6;
                for k in 0..12 {
                    let d = Vector6::from_fn(|j, _| if j == k % 6 { h } else { 0.0 });
                    let cost = |sign: f64| {
                        let (xt, yt) = if k < 6 {
                            (x * se3::exp(&(d * sign)), y)
                        } else {
                            (x, y * se3::exp(&(d * sign)))
                        };
                        m.pass(&xt, &yt, &s, false, Some(&x)).test_quadratic
                    };
                    let fd = (cost(1.0) - cost(-1.0)) / (4.0 * h);
                    assert!(
                        (fd - p.g[k]).abs() < 1e-6 * p.g.amax().max(1.0),
                        "{side:?} {loss:?} {k}: {fd} vs {}",
                        p.g[k]
                    );
                }
            }
        }
    }

    /// The noise statistics against derivatives in the variance components:
    /// `∂g/∂s_k = −C_k`, `∂q_k/∂s_l = −O_kl`, `∂(Σ log det S)/∂s_k = (F·s)_k`.
    #[test]
    fn noise_statistics_match_finite_differences() {
        let (robot, camera, x, y) = noisy_scene(6, 11);
        let s = variances();
        for loss in [
            Loss::Trivial,
            Loss::Cauchy { scale: 2.0 },
            Loss::Huber { scale: 1.5 },
        ] {
            let m = model(&robot, &camera, Side::Right, loss);
            let at = |s: &Variances| m.pass(&x, &y, s, true, None);
            let p = at(&s);
            let sv = [s.robot_rot, s.camera_rot, s.pos];
            let shifted = |l: usize, h: f64| {
                let mut v = sv;
                v[l] += h;
                Variances {
                    robot_rot: v[0],
                    camera_rot: v[1],
                    pos: v[2],
                }
            };
            for l in 0..3 {
                let h = sv[l] * 1e-5;
                let (plus, minus) = (at(&shifted(l, h)), at(&shifted(l, -h)));
                let dg = (plus.g - minus.g) / (2.0 * h);
                let c = p.coupling.column(l);
                assert!((dg + c).norm() < 1e-5 * c.norm(), "{loss:?} C column {l}");
                for k in 0..3 {
                    let dq = (plus.fitted[k] - minus.fitted[k]) / (2.0 * h);
                    assert!(
                        (dq + p.observed[k][l]).abs() < 1e-5 * p.observed[k][l].abs(),
                        "{loss:?} O {k}{l}: {dq} vs {}",
                        p.observed[k][l]
                    );
                }
                let dl = (plus.log_det - minus.log_det) / (2.0 * h);
                let fs: f64 = (0..3).map(|k| p.fisher[l][k] * sv[k]).sum();
                assert!((dl - fs).abs() < 1e-6 * fs.abs(), "F·s {l}: {dl} vs {fs}");
                // q_k = −∂(Σρ/κ)/∂s_k.
                let dr = (plus.quadratic - minus.quadratic) / (2.0 * h) / m.kappa;
                assert!(
                    (dr + p.fitted[l]).abs() < 1e-6 * p.fitted[l].abs(),
                    "{loss:?} q {l}: {dr} vs {}",
                    p.fitted[l]
                );
            }
        }
    }

    /// `κ = E[ρ'(|u|²)·|u|²]/6` makes the weighted squares of an isotropic 6-vector unbiased
    /// per direction: `E[ρ'(|u|²)·uᵀMu] = κ·tr M` (Monte Carlo, 200,000 draws).
    #[test]
    fn the_consistency_factor_unbiases_weighted_squares() {
        assert_eq!(consistency_factor(Loss::Trivial), 1.0);
        assert!((consistency_factor(Loss::Cauchy { scale: 1e4 }) - 1.0).abs() < 1e-6);
        let mut rng = armcal_sim::stream(1, "kappa");
        let m = nalgebra::Matrix6::from_diagonal(&Vector6::new(3.0, 0.0, 1.0, 0.5, 0.0, 2.0));
        for loss in [Loss::Cauchy { scale: 3.0 }, Loss::Huber { scale: 2.0 }] {
            let kappa = consistency_factor(loss);
            let draws = 200_000;
            let mut sum = 0.0;
            for _ in 0..draws {
                let u = se3::join(
                    &armcal_sim::normal3(&mut rng),
                    &armcal_sim::normal3(&mut rng),
                );
                sum += loss.evaluate(u.norm_squared()).1 * (u.transpose() * m * u)[(0, 0)];
            }
            let mean = sum / draws as f64;
            assert!(
                (mean / (kappa * m.trace()) - 1.0).abs() < 0.01,
                "{loss:?}: {mean} vs κ·tr M = {}",
                kappa * m.trace()
            );
            assert!(kappa > 0.3 && kappa < 1.0, "{loss:?}: κ = {kappa}");
        }
    }
}
