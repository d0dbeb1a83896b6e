//! `A·X·B = Y·C·Z` from measured pose triples, without a scenario or kinematics: what
//! `armcal handeye --problem axbycz` runs.
//!
//! Per stop the first (active) arm's `A_i = active.base_from_active.flange`, the camera's
//! `B_i = camera_from_target` and the second (passive) arm's
//! `C_i = passive.base_from_passive.flange`, all measured. The unknowns are [`wu2016`]'s:
//! `X = active.flange_from_camera`, `Y = active.base_from_passive.base`,
//! `Z = passive.flange_from_target`.
//!
//! Two methods, both started from [`wu2016::closed_form`] (the lifted Kronecker system and
//! linear least-squares translations) and both on the shared engine:
//! - [`Method::Wu2016`]: Wu et al.'s least squares whitened by the stated noise
//!   ([`Settings::sigma_rotation`], [`Settings::sigma_position`]); its relative weight of the
//!   rotation and translation rows is that of the stated noise, whatever the data say;
//! - [`Method::Lm`]: the same residuals with the two noise levels estimated from the misfit
//!   (one isotropic rotation level and one position level of the loop residual, re-estimated
//!   and re-solved until they settle), so the weighting and the standard deviations are those
//!   the data support. Neither models the three pose streams' noise separately (the hand-eye
//!   `lm` of `armcal_handeye::ml` does, for two streams).
//!
//! The result is judged as `armcal handeye` judges every problem: an estimate whose RMS
//! rotation or translation misfit exceeds [`MISFIT_FACTOR`] × the lowest either method reaches
//! (plus [`MISFIT_SLACK_DEG`] / [`MISFIT_SLACK_MM`]) is `inconsistent`.
//!
//! ```
//! use armcal_axbycz::triples::{self, Method, Settings};
//! use armcal_geometry::{Iso3, Vector6, se3};
//!
//! let pose = |k: f64| se3::exp(&Vector6::new(0.3 * k.sin(), 0.7 * k.cos(), 1.1 * k, 0.2, -0.1 * k, 0.4));
//! let (x, y, z) = (pose(0.3), pose(1.7), pose(-0.9));
//! let a: Vec<Iso3> = (0..12).map(|i| pose(2.1 + i as f64)).collect();
//! let c: Vec<Iso3> = (0..12).map(|i| pose(-0.4 - 0.7 * i as f64)).collect();
//! let b: Vec<Iso3> = a.iter().zip(&c).map(|(a, c)| (a * x).inverse() * y * c * z).collect();
//! let settings = Settings { method: Method::Lm, ..Settings::default() };
//! let result = triples::calibrate(&a, &b, &c, &settings).unwrap();
//! assert!((result.estimate.y.to_homogeneous() - y.to_homogeneous()).norm() < 1e-9);
//! assert!(result.misfit.pos_mm_rms < 1e-6);
//! assert_eq!(result.status(), armcal_problem::Status::Converged);
//! ```

use armcal_geometry::{Iso3, Vector6};
use armcal_problem::measured_pose::{DEFAULT_SIGMA_POSITION_M, DEFAULT_SIGMA_ROTATION_RAD};
use armcal_problem::{Consistency, Status};
use serde::Serialize;

use crate::wu2016::{self, AxbyczError, Estimate, Lifting, Options, Solution, Start};

/// An estimate is `inconsistent` when its RMS misfit exceeds this many times the lowest any
/// method reaches on the same data (the hand-eye judgement's factor: at 2× the estimate's own
/// error explains three quarters of its misfit).
pub const MISFIT_FACTOR: f64 = 2.0;

/// Added to the rotation threshold (deg), so that exact data pass.
pub const MISFIT_SLACK_DEG: f64 = 1e-4;

/// Added to the translation threshold (mm), so that exact data pass.
pub const MISFIT_SLACK_MM: f64 = 1e-3;

/// Rounds of the noise re-estimation of [`Method::Lm`] at most.
pub const MAX_NOISE_ROUNDS: usize = 30;

/// The largest per-axis noise a real cell's loop residual can have, rotation (deg) and
/// position (mm): robot repeatability and calibration are below 0.1° and 1 mm, PnP on a board
/// below 0.5° and 5 mm; four times that covers the worst of both. An estimate that needs more
/// noise than this explains the misfit by noise that cannot be there: the poses do not
/// satisfy `A·X·B = Y·C·Z` (a wrong frame, an inverse, a target that slipped).
pub const PLAUSIBLE_NOISE: (f64, f64) = (2.0, 20.0);

/// [`Method::Lm`] stops re-estimating when neither level changes by more than this (relative).
pub const NOISE_TOLERANCE: f64 = 1e-4;

/// The method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Wu et al. (2016) least squares, whitened by the stated noise.
    Wu2016,
    /// The same least squares with both noise levels estimated from the data.
    Lm,
}

impl Method {
    /// Every method, in the order they are run and listed.
    pub const ALL: [Method; 2] = [Method::Wu2016, Method::Lm];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Wu2016 => "wu2016",
            Method::Lm => "lm",
        }
    }
}

/// Settings of [`calibrate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// The method whose estimate is returned (the other is run to judge it).
    pub method: Method,
    /// The stated rotation noise per axis (rad): [`Method::Wu2016`]'s whitening, and
    /// [`Method::Lm`]'s first round.
    pub sigma_rotation: f64,
    /// The stated position noise per axis (m).
    pub sigma_position: f64,
}

impl Default for Settings {
    /// `wu2016` with the `axbycz` constraint's default noise (0.05°, 0.3 mm).
    fn default() -> Self {
        Settings {
            method: Method::Wu2016,
            sigma_rotation: DEFAULT_SIGMA_ROTATION_RAD,
            sigma_position: DEFAULT_SIGMA_POSITION_M,
        }
    }
}

/// The RMS over the stops of the loop misfit between `A·X·B` and `Y·C·Z`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Misfit {
    /// RMS of the angle of `(A·X·B)⁻¹·Y·C·Z` (deg).
    pub rot_deg_rms: f64,
    /// RMS of the distance between the two sides' translations, the target's origin in the
    /// active base (mm).
    pub pos_mm_rms: f64,
}

/// The loop misfit of `estimate` on the stops `(A_i, B_i, C_i)` (no stops: zero).
///
/// ```
/// use armcal_axbycz::{triples, wu2016::Estimate};
/// use armcal_geometry::Iso3;
///
/// let id = Iso3::identity();
/// let moved = Iso3::translation(0.002, 0.0, 0.0); // 2 mm
/// let e = Estimate { x: id, y: id, z: id };
/// let m = triples::misfit(&[id], &[moved], &[id], &e);
/// assert!((m.pos_mm_rms - 2.0).abs() < 1e-12 && m.rot_deg_rms == 0.0);
/// ```
pub fn misfit(a: &[Iso3], b: &[Iso3], c: &[Iso3], estimate: &Estimate) -> Misfit {
    let (mut rot, mut pos, mut n) = (0.0, 0.0, 0usize);
    for ((a, b), c) in a.iter().zip(b).zip(c) {
        let (angle, distance) = loop_error(a, b, c, estimate);
        rot += angle * angle;
        pos += distance * distance;
        n += 1;
    }
    let n = n.max(1) as f64;
    Misfit {
        rot_deg_rms: (rot / n).sqrt().to_degrees(),
        pos_mm_rms: (pos / n).sqrt() * 1e3,
    }
}

/// One stop's rotation angle (rad) and translation distance (m) between the two sides.
fn loop_error(a: &Iso3, b: &Iso3, c: &Iso3, e: &Estimate) -> (f64, f64) {
    let left = a * e.x * b;
    let right = e.y * c * e.z;
    (
        left.rotation.angle_to(&right.rotation),
        (left.translation.vector - right.translation.vector).norm(),
    )
}

/// The noise levels a method weighted the rows with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Noise {
    /// Rotation, per axis (rad).
    pub rotation: f64,
    /// Position, per axis (m).
    pub position: f64,
    /// Estimated from the data ([`Method::Lm`]) or as stated ([`Method::Wu2016`]).
    pub estimated: bool,
    /// Engine solves (1 for the stated noise; one per re-estimation otherwise).
    pub solves: usize,
}

/// One method's result on the data.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodRun {
    /// The method.
    pub method: Method,
    /// The engine's last solve (estimate, status, termination, covariance at [`Self::noise`]).
    pub solution: Solution,
    /// The noise levels of that solve.
    pub noise: Noise,
    /// The loop misfit at the estimate.
    pub misfit: Misfit,
    /// The χ² test of the loop residual whitened by [`Self::noise`] (`6n` rows, 18
    /// parameters): a test of the stated noise for [`Method::Wu2016`]; with the levels
    /// estimated ([`Method::Lm`]) it holds by construction.
    pub consistency: Consistency,
}

impl MethodRun {
    /// One standard deviation of each coordinate of `X`, `Y`, `Z` (right tangents `[θ; ρ]`,
    /// rad and m, in each transform's own frame), from the engine's covariance at the
    /// method's noise levels; `None` without a covariance.
    pub fn standard_deviations(&self) -> Option<[Vector6<f64>; 3]> {
        let cov = self.solution.covariance.as_ref()?;
        let sigma = cov.sigma();
        let mut out = [Vector6::zeros(); 3];
        for (k, block) in wu2016::BLOCK_NAMES.iter().enumerate() {
            for (j, coord) in wu2016::COORDINATES.iter().enumerate() {
                let name = format!("{block}.{coord}");
                let i = cov.names.iter().position(|n| *n == name)?;
                out[k][j] = *sigma.get(i)?;
            }
        }
        Some(out)
    }
}

/// The result of [`calibrate`].
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The chosen method.
    pub method: Method,
    /// The number of stops.
    pub stops: usize,
    /// The closed form both methods start from, and the lifting it used.
    pub start: Estimate,
    /// The lifted form of the closed form.
    pub lifting: Lifting,
    /// The loop misfit at the closed-form start.
    pub misfit_start: Misfit,
    /// The chosen method's estimate.
    pub estimate: Estimate,
    /// Its loop misfit.
    pub misfit: Misfit,
    /// Every method's run on the same data, in [`Method::ALL`]'s order.
    pub runs: Vec<MethodRun>,
    /// The lowest RMS rotation misfit any method reaches, and which.
    pub lowest_rot: (Method, f64),
    /// The lowest RMS translation misfit any method reaches, and which.
    pub lowest_pos: (Method, f64),
    /// The estimate's misfit over the lowest (rotation, translation).
    pub ratio: (f64, f64),
    /// Both ratios within [`MISFIT_FACTOR`] (with the slack).
    pub consistent: bool,
}

impl Calibration {
    /// The chosen method's run.
    pub fn run(&self) -> Option<&MethodRun> {
        self.runs.iter().find(|r| r.method == self.method)
    }

    /// `Converged` only when the engine converged, the misfit test passes and the misfit is
    /// within the χ² bound of the noise the method weighted with; the engine's status when it
    /// did not converge; `Inconsistent` otherwise.
    pub fn status(&self) -> Status {
        match self
            .run()
            .map(|r| (r.solution.status, r.consistency.consistent))
        {
            Some((Status::Converged, true))
                if self.consistent && self.implausible_noise().is_none() =>
            {
                Status::Converged
            }
            Some((Status::Converged, _)) => Status::Inconsistent,
            Some((other, _)) => other,
            None => Status::Inconsistent,
        }
    }

    /// The verdict, as `armcal_handeye`'s: its kind (`failed`, `suboptimal`, `trustworthy`)
    /// and one line saying why.
    pub fn summary(&self) -> (&'static str, String) {
        let status = self.status();
        if let Some(run) = self
            .run()
            .filter(|r| r.solution.status != Status::Converged)
        {
            return (
                "failed",
                format!(
                    "failed: the least squares ended {status:?} ({}); its estimate is not usable",
                    run.solution.termination
                ),
            );
        }
        if let Some(run) = self.run().filter(|r| !r.consistency.consistent) {
            let c = &run.consistency;
            return (
                "inconsistent_data",
                format!(
                    "inconsistent data: χ² = {:.1} over {} degrees of freedom, above the bound {:.1} of \
                     the stated noise ({:.4} deg, {:.3} mm per axis; the misfit implies about {:.3} deg, \
                     {:.2} mm): state the noise, or use --method lm to estimate it",
                    c.statistic,
                    c.dof,
                    c.threshold,
                    run.noise.rotation.to_degrees(),
                    run.noise.position * 1e3,
                    self.misfit.rot_deg_rms / 3f64.sqrt(),
                    self.misfit.pos_mm_rms / 3f64.sqrt()
                ),
            );
        }
        if let Some(noise) = self.implausible_noise() {
            return (
                "inconsistent_data",
                format!(
                    "inconsistent data: the misfit (loop {:.4} deg, {:.3} mm) needs a noise of {:.4} deg, \
                     {:.3} mm per axis, beyond what a robot cell produces ({} deg, {} mm): the poses do not \
                     satisfy A·X·B = Y·C·Z; check which pose is which and their directions (inverses)",
                    self.misfit.rot_deg_rms,
                    self.misfit.pos_mm_rms,
                    noise.rotation.to_degrees(),
                    noise.position * 1e3,
                    PLAUSIBLE_NOISE.0,
                    PLAUSIBLE_NOISE.1
                ),
            );
        }
        if !self.consistent {
            let passing: Vec<&str> = self.passing().iter().map(|m| m.name()).collect();
            return (
                "suboptimal",
                format!(
                    "suboptimal estimate: loop misfit {:.1}× (rotation) and {:.1}× (translation) the \
                     lowest any method reaches on these data; use --method {}",
                    self.ratio.0,
                    self.ratio.1,
                    passing.join(" or --method ")
                ),
            );
        }
        // With estimated noise the χ² test holds by construction: say what noise it took.
        let noise = match self.run().map(|r| r.noise) {
            Some(n) if n.estimated => format!(
                ", at the noise it estimates ({:.4} deg, {:.3} mm per axis: compare with your arms' \
                 and camera's)",
                n.rotation.to_degrees(),
                n.position * 1e3
            ),
            _ => String::new(),
        };
        (
            "trustworthy",
            format!(
                "trustworthy: loop misfit {:.4} deg, {:.3} mm, within {MISFIT_FACTOR}× the lowest \
                 any method reaches on these data{noise}",
                self.misfit.rot_deg_rms, self.misfit.pos_mm_rms
            ),
        )
    }

    /// The estimated noise levels, when they exceed [`PLAUSIBLE_NOISE`].
    pub fn implausible_noise(&self) -> Option<Noise> {
        self.run().map(|r| r.noise).filter(|n| {
            n.estimated
                && (n.rotation.to_degrees() > PLAUSIBLE_NOISE.0
                    || n.position * 1e3 > PLAUSIBLE_NOISE.1)
        })
    }

    /// The methods whose estimates pass the misfit test, for a hint when this one does not.
    pub fn passing(&self) -> Vec<Method> {
        self.runs
            .iter()
            .filter(|r| passes(&r.misfit, self.lowest_rot.1, self.lowest_pos.1))
            .map(|r| r.method)
            .collect()
    }
}

fn passes(m: &Misfit, lowest_rot: f64, lowest_pos: f64) -> bool {
    m.rot_deg_rms <= MISFIT_FACTOR * lowest_rot + MISFIT_SLACK_DEG
        && m.pos_mm_rms <= MISFIT_FACTOR * lowest_pos + MISFIT_SLACK_MM
}

/// Calibrates `X`, `Y`, `Z` from stops `(A_i, B_i, C_i)` by `settings.method`, runs the other
/// method on the same data and judges the estimate's misfit against the lowest.
///
/// Errors are [`wu2016::solve`]'s: unequal lengths, fewer than
/// [`wu2016::MIN_STOPS_CLOSED_FORM`] stops, non-finite or non-orthonormal poses, degenerate
/// data (naming the data set and the directions); non-convergence is a status.
pub fn calibrate(
    a: &[Iso3],
    b: &[Iso3],
    c: &[Iso3],
    settings: &Settings,
) -> Result<Calibration, AxbyczError> {
    let options = options_for(settings.sigma_rotation, settings.sigma_position)?;
    let (start, lifting) = wu2016::closed_form(a, b, c, &options)?;
    let runs = Method::ALL
        .iter()
        .map(|&m| run_method(a, b, c, m, &start, settings))
        .collect::<Result<Vec<_>, _>>()?;
    let lowest = |f: fn(&Misfit) -> f64| {
        runs.iter().map(|r| (r.method, f(&r.misfit))).fold(
            (settings.method, f64::INFINITY),
            |best, m| {
                if m.1 < best.1 { m } else { best }
            },
        )
    };
    let lowest_rot = lowest(|m| m.rot_deg_rms);
    let lowest_pos = lowest(|m| m.pos_mm_rms);
    let chosen = runs
        .iter()
        .find(|r| r.method == settings.method)
        .ok_or_else(|| AxbyczError::Engine("the chosen method did not run".into()))?;
    let ratio = |v: f64, low: f64| if low > 0.0 { v / low } else { 1.0 };
    Ok(Calibration {
        method: settings.method,
        stops: a.len(),
        start,
        lifting,
        misfit_start: misfit(a, b, c, &start),
        estimate: chosen.solution.estimate(),
        misfit: chosen.misfit,
        ratio: (
            ratio(chosen.misfit.rot_deg_rms, lowest_rot.1),
            ratio(chosen.misfit.pos_mm_rms, lowest_pos.1),
        ),
        consistent: passes(&chosen.misfit, lowest_rot.1, lowest_pos.1),
        lowest_rot,
        lowest_pos,
        runs,
    })
}

fn options_for(sigma_rotation: f64, sigma_position: f64) -> Result<Options, AxbyczError> {
    for (option, v) in [
        ("sigma_rotation", sigma_rotation),
        ("sigma_position", sigma_position),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(AxbyczError::InvalidOption {
                option,
                message: format!("must be positive and finite, got {v}"),
            });
        }
    }
    Ok(Options {
        sigma_rotation,
        length_scale: sigma_position / sigma_rotation,
        ..Options::default()
    })
}

fn run_method(
    a: &[Iso3],
    b: &[Iso3],
    c: &[Iso3],
    method: Method,
    start: &Estimate,
    settings: &Settings,
) -> Result<MethodRun, AxbyczError> {
    let (mut sr, mut sp) = (settings.sigma_rotation, settings.sigma_position);
    let solve = |sr: f64, sp: f64, from: &Estimate| {
        let options = Options {
            start: Start::From(*from),
            ..options_for(sr, sp)?
        };
        wu2016::solve(a, b, c, &options)
    };
    let mut solution = solve(sr, sp, start)?;
    let mut solves = 1;
    if method == Method::Lm {
        // Only the ratio σ_pos/σ_rot moves the estimate; the levels themselves scale the
        // covariance. Re-estimate both from the misfit at the estimate until they settle.
        while solves < MAX_NOISE_ROUNDS {
            let (nr, np) = estimate_noise(a, b, c, &solution.estimate());
            // Exact data: a floor far below the stated noise keeps the whitening finite.
            let (nr, np) = (
                nr.max(1e-6 * settings.sigma_rotation),
                np.max(1e-6 * settings.sigma_position),
            );
            let settled = ((nr - sr) / sr).abs() <= NOISE_TOLERANCE
                && ((np - sp) / sp).abs() <= NOISE_TOLERANCE;
            sr = nr;
            sp = np;
            let from = solution.estimate();
            solution = solve(sr, sp, &from)?;
            solves += 1;
            if settled {
                break;
            }
        }
    }
    Ok(MethodRun {
        method,
        misfit: misfit(a, b, c, &solution.estimate()),
        consistency: chi_square(a, b, c, &solution.estimate(), sr, sp),
        noise: Noise {
            rotation: sr,
            position: sp,
            estimated: method == Method::Lm,
            solves,
        },
        solution,
    })
}

/// The χ² test of the loop residual whitened by per-axis levels `sr` (rad) and `sp` (m).
fn chi_square(a: &[Iso3], b: &[Iso3], c: &[Iso3], e: &Estimate, sr: f64, sp: f64) -> Consistency {
    let statistic: f64 = a
        .iter()
        .zip(b)
        .zip(c)
        .map(|((a, b), c)| {
            let (angle, distance) = loop_error(a, b, c, e);
            (angle / sr).powi(2) + (distance / sp).powi(2)
        })
        .sum();
    Consistency::chi_square(statistic, 6 * a.len(), 18)
}

/// Per-axis noise levels of the loop residual at `e`: `Σθ_i²` and `Σ‖Δt_i‖²` over `3n − 9`
/// degrees of freedom each (the 18 unknowns split between the two, as each family of rows
/// fixes nine of them), the unbiased variance of isotropic 3-vectors.
fn estimate_noise(a: &[Iso3], b: &[Iso3], c: &[Iso3], e: &Estimate) -> (f64, f64) {
    let (mut rot, mut pos) = (0.0, 0.0);
    for ((a, b), c) in a.iter().zip(b).zip(c) {
        let (angle, distance) = loop_error(a, b, c, e);
        rot += angle * angle;
        pos += distance * distance;
    }
    let dof = (3 * a.len()).saturating_sub(9).max(1) as f64;
    ((rot / dof).sqrt(), (pos / dof).sqrt())
}
