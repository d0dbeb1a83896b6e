//! Hand-eye calibration from pose pairs with its misfit judged: what `armcal handeye` does,
//! as a library, so that a Rust program gets the same estimate, status and hint.
//!
//! [`calibrate`] runs the chosen method and every other method of the problem on the same
//! data, and judges the estimate's loop misfit against the lowest any of them reaches
//! ([`Verdict`]): `inconsistent` when its RMS rotation or translation misfit exceeds
//! [`MISFIT_FACTOR`] times it. When the maximum likelihood runs with a robust loss and
//! down-weights stops (outliers, e.g. swapped pose pairs), each estimate is also tested on the
//! other stops under the maximum likelihood's noise levels ([`OutlierTest`]): a closed form,
//! which has no loss, is dragged by the outliers and fails that χ² test.
//!
//! ```
//! use armcal_handeye::judgement::{Method, Problem, Settings, calibrate};
//! use armcal_handeye::testing;
//! let (robot, camera, x, _) = testing::random_scene(12, 1);
//! let result = calibrate(&robot, &camera, &Settings::new(Problem::Axxb)).unwrap();
//! assert_eq!(result.method, Method::Park);
//! assert_eq!(result.status(), armcal_problem::Status::Converged);
//! assert!((result.transforms[0].2.rotation.inverse() * x.rotation).angle() < 1e-9);
//! ```

use armcal_geometry::Iso3;
use armcal_problem::{Consistency, Status};

use crate::ml::{self, MlReport, Side};
use crate::{HandEyeError, axxb, axyb};

/// The problem the pose pairs pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Problem {
    /// A·X = X·B: the camera in the gripper (or in the base, eye-to-hand).
    Axxb,
    /// A·X = Y·B: the camera in the gripper and the target in the base (or swapped).
    Axyb,
}

impl Problem {
    /// `axxb`, `axyb`.
    pub fn name(self) -> &'static str {
        match self {
            Problem::Axxb => "axxb",
            Problem::Axyb => "axyb",
        }
    }

    /// The methods that solve it, in the order they are tried as references (`lm` first).
    pub fn methods(self) -> &'static [Method] {
        match self {
            Problem::Axxb => &[Method::Lm, Method::Park, Method::Daniilidis, Method::Tsai],
            Problem::Axyb => &[Method::Lm, Method::Shah, Method::Li],
        }
    }

    /// The method used when none is chosen: Park (AX = XB), Shah (AX = YB).
    pub fn default_method(self) -> Method {
        match self {
            Problem::Axxb => Method::Park,
            Problem::Axyb => Method::Shah,
        }
    }
}

/// The method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Tsai & Lenz 1989 (axxb).
    Tsai,
    /// Park & Martin 1994 (axxb).
    Park,
    /// Daniilidis 1999, dual quaternions (axxb).
    Daniilidis,
    /// Shah 2013, Kronecker product (axyb).
    Shah,
    /// Li, Wang & Wu 2010, Kronecker product with the translations (axyb).
    Li,
    /// Maximum likelihood over both noisy pose streams (axxb, axyb).
    Lm,
}

impl Method {
    /// The name `armcal handeye --method` takes.
    pub fn name(self) -> &'static str {
        match self {
            Method::Tsai => "tsai",
            Method::Park => "park",
            Method::Daniilidis => "daniilidis",
            Method::Shah => "shah",
            Method::Li => "li",
            Method::Lm => "lm",
        }
    }
}

/// What to solve and how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// The problem.
    pub problem: Problem,
    /// The method; `None` is the problem's [`Problem::default_method`].
    pub method: Option<Method>,
    /// The camera is fixed in the robot's base and the target rides on the gripper: the robot
    /// poses are inverted (`T_gripper_base`), which moves their noise to the left
    /// (`ml::Side::Left`; the options' `robot_side` is set from this).
    pub eye_to_hand: bool,
    /// The maximum likelihood's options (its own run, and its run as a reference), e.g. its
    /// robust loss.
    pub ml: ml::Options,
}

impl Settings {
    /// The problem's default method, eye-in-hand, default maximum-likelihood options.
    pub fn new(problem: Problem) -> Settings {
        Settings {
            problem,
            method: None,
            eye_to_hand: false,
            ml: ml::Options::default(),
        }
    }
}

/// A misfit judged against the lowest any method reaches on the same data: `inconsistent`
/// when the RMS rotation or translation misfit exceeds [`MISFIT_FACTOR`] times it (plus
/// [`MISFIT_SLACK_DEG`] / [`MISFIT_SLACK_MM`], so that exact data stay consistent).
///
/// Why: the misfit of the best estimate is what the data's noise leaves; an estimate whose
/// misfit is `k` times it adds `(k² − 1)` times the noise's mean square through its own error.
/// At 2× its own error explains 3/4 of the mean square: the data support an estimate that fits
/// twice as well. On 120 ordinary noisy sets (N = 28, 1°/1 mm, `docs/cli.md`) no method's
/// ratio exceeded 1.17 except LI's translations (2.4–10×, a known bias); Tsai with X near 180°
/// before the all-pairs rewrite: 30× (105° against Park's 3.5°).
pub const MISFIT_FACTOR: f64 = 2.0;
/// Absolute slack of the rotation test (degrees), far below any real noise.
pub const MISFIT_SLACK_DEG: f64 = 1e-4;
/// Absolute slack of the translation test (mm).
pub const MISFIT_SLACK_MM: f64 = 1e-3;

/// One method's loop misfit on the data (RMS, degrees and mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Misfit {
    /// The method.
    pub method: Method,
    /// RMS rotation misfit (degrees).
    pub rot_deg: f64,
    /// RMS translation misfit (mm).
    pub pos_mm: f64,
}

/// Each estimate on the stops the robust maximum likelihood keeps: the χ² test of
/// `Σ ‖ẽ_i‖²` over them under its noise levels (lever arms at the estimate; AX = XB closed
/// forms with the target's pose their loop closures' chordal mean over those stops), with
/// `6·n − 12` degrees of freedom at level 10⁻³.
#[derive(Debug, Clone, PartialEq)]
pub struct OutlierTest {
    /// The stops (0-based) the maximum likelihood down-weights below ½.
    pub downweighted: Vec<usize>,
    /// Each method's test.
    pub tests: Vec<(Method, Consistency)>,
}

impl OutlierTest {
    /// The test of `method`, if it gave an estimate.
    pub fn of(&self, method: Method) -> Option<&Consistency> {
        self.tests
            .iter()
            .find(|(m, _)| *m == method)
            .map(|(_, c)| c)
    }

    fn passes(&self, method: Method) -> bool {
        self.of(method).is_none_or(|c| c.consistent)
    }
}

/// The estimate's misfit against the lowest of every method of the problem on the same data.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// Every method of the problem that gave an estimate, the chosen one included.
    pub methods: Vec<Misfit>,
    /// The lowest rotation misfit (with the method reaching it).
    pub lowest_rot: Misfit,
    /// The lowest translation misfit.
    pub lowest_pos: Misfit,
    /// The estimate's rotation misfit over the lowest.
    pub ratio_rot: f64,
    /// The estimate's translation misfit over the lowest.
    pub ratio_pos: f64,
    /// Both ratios within [`MISFIT_FACTOR`] (and the slack).
    pub ratios_consistent: bool,
    /// Both tests passed: the misfit ratios, and the outlier test if there is one.
    pub consistent: bool,
    /// When inconsistent: the methods that pass, best first (`lm` first).
    pub better: Vec<Misfit>,
    /// With a robust maximum likelihood that down-weights stops: each estimate on the others.
    pub outliers: Option<OutlierTest>,
}

impl Verdict {
    fn passes(m: &Misfit, lowest_rot: f64, lowest_pos: f64) -> bool {
        m.rot_deg <= MISFIT_FACTOR * lowest_rot + MISFIT_SLACK_DEG
            && m.pos_mm <= MISFIT_FACTOR * lowest_pos + MISFIT_SLACK_MM
    }

    /// The judgement of `own` among `methods` (its own entry added if missing), with the
    /// outlier test if any.
    pub fn new(own: Misfit, mut methods: Vec<Misfit>, outliers: Option<OutlierTest>) -> Verdict {
        if !methods.iter().any(|m| m.method == own.method) {
            methods.push(own);
        }
        let lowest = |key: fn(&Misfit) -> f64| {
            methods
                .iter()
                .copied()
                .min_by(|a, b| key(a).total_cmp(&key(b)))
                .unwrap_or(own)
        };
        let lowest_rot = lowest(|m| m.rot_deg);
        let lowest_pos = lowest(|m| m.pos_mm);
        let fits = |m: &Misfit| {
            Verdict::passes(m, lowest_rot.rot_deg, lowest_pos.pos_mm)
                && outliers.as_ref().is_none_or(|o| o.passes(m.method))
        };
        let ratios_consistent = Verdict::passes(&own, lowest_rot.rot_deg, lowest_pos.pos_mm);
        let consistent = fits(&own);
        let score = |m: &Misfit| {
            (m.rot_deg / lowest_rot.rot_deg.max(1e-300))
                .max(m.pos_mm / lowest_pos.pos_mm.max(1e-300))
        };
        let mut better: Vec<Misfit> = if consistent {
            vec![]
        } else {
            methods
                .iter()
                .filter(|m| m.method != own.method && fits(m))
                .copied()
                .collect()
        };
        better.sort_by(|a, b| {
            (b.method == Method::Lm)
                .cmp(&(a.method == Method::Lm))
                .then(score(a).total_cmp(&score(b)))
        });
        Verdict {
            ratio_rot: own.rot_deg / lowest_rot.rot_deg.max(1e-300),
            ratio_pos: own.pos_mm / lowest_pos.pos_mm.max(1e-300),
            ratios_consistent,
            methods,
            lowest_rot,
            lowest_pos,
            consistent,
            better,
            outliers,
        }
    }

    /// `use --method lm (…) or --method park (…)` (the methods by their
    /// `armcal handeye --method` names), when inconsistent and another method fits.
    pub fn hint(&self) -> Option<String> {
        if self.consistent || self.better.is_empty() {
            return None;
        }
        let list: Vec<String> = self
            .better
            .iter()
            .map(|m| {
                format!(
                    "--method {} (loop misfit {:.4} deg, {:.3} mm)",
                    m.method.name(),
                    m.rot_deg,
                    m.pos_mm
                )
            })
            .collect();
        Some(format!("use {}", list.join(" or ")))
    }
}

/// The outcome: each estimated transform with its parent, how well the loop closes, and the
/// judgement.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEye {
    /// The problem.
    pub problem: Problem,
    /// The method.
    pub method: Method,
    /// Pose pairs.
    pub poses: usize,
    /// `(child, parent, parent_from_child)`: `camera` and, for AX = YB, `target`.
    pub transforms: Vec<(&'static str, &'static str, Iso3)>,
    /// RMS over the motions (AX = XB) or stops (AX = YB) of the loop's rotation misfit (deg).
    pub rms_rot_deg: f64,
    /// … and translation misfit (mm).
    pub rms_pos_mm: f64,
    /// The misfit against what the data allow.
    pub verdict: Verdict,
    /// The maximum-likelihood report (method `lm`).
    pub ml: Option<MlReport>,
}

impl HandEye {
    /// `converged`; `inconsistent` (the verdict); or, for `lm`, its status when not usable
    /// (`max_iterations`, `inconsistent` with given noise levels, …).
    pub fn status(&self) -> Status {
        if let Some(m) = &self.ml
            && !m.status.is_usable()
        {
            return m.status;
        }
        if self.verdict.consistent {
            Status::Converged
        } else {
            Status::Inconsistent
        }
    }

    /// The verdict's hint ([`Verdict::hint`]).
    pub fn hint(&self) -> Option<String> {
        self.verdict.hint()
    }

    /// The one-line verdict a report starts with, in the words of a scenario calibration's
    /// (`docs/robustness.md`, "The verdict"): its kind (`trustworthy`, `suboptimal`,
    /// `inconsistent_data`, `failed`) and a sentence for a person.
    ///
    /// - `failed`: the maximum likelihood did not end at a solution;
    /// - `inconsistent_data`: the misfit is above the stated noise (the χ² test with given
    ///   noise levels), or the estimate fails on the stops a robust fit keeps (outliers);
    /// - `suboptimal`: another method of the problem fits the same data much better (the
    ///   misfit ratios), so the data are fine and this estimate falls short of them;
    /// - `trustworthy` otherwise.
    pub fn summary(&self) -> (&'static str, String) {
        let v = &self.verdict;
        let status = self.status();
        if let Some(m) = &self.ml {
            if !matches!(status, Status::Converged | Status::Inconsistent) {
                return (
                    "failed",
                    format!(
                        "failed: the maximum likelihood ended {status:?} ({}); its estimate is not usable",
                        m.termination
                    ),
                );
            }
            if m.status == Status::Inconsistent {
                let c = &m.consistency;
                return (
                    "inconsistent_data",
                    format!(
                        "inconsistent data: χ² = {:.4} over {} degrees of freedom, above the bound {:.4} of the given noise levels",
                        c.statistic, c.dof, c.threshold
                    ),
                );
            }
        }
        let hint = self.hint().map_or(String::new(), |h| format!("; {h}"));
        if !v.ratios_consistent {
            return (
                "suboptimal",
                format!(
                    "suboptimal estimate: loop misfit {:.1}× (rotation) and {:.1}× (translation) the lowest any method reaches on these data{hint}",
                    v.ratio_rot, v.ratio_pos
                ),
            );
        }
        if !v.consistent {
            let stops = v.outliers.as_ref().map_or(0, |o| o.downweighted.len());
            return (
                "inconsistent_data",
                format!(
                    "inconsistent data: the estimate does not fit the stops the robust maximum likelihood keeps ({stops} stops down-weighted as outliers){hint}"
                ),
            );
        }
        let outliers = match &self.ml {
            Some(m) if !m.downweighted.is_empty() => format!(
                "; {} of {} stops down-weighted by the robust loss as outliers",
                m.downweighted.len(),
                self.poses
            ),
            _ => String::new(),
        };
        (
            "trustworthy",
            format!(
                "trustworthy: loop misfit {:.4} deg, {:.3} mm, within {MISFIT_FACTOR}× the lowest any method reaches on these data{outliers}",
                self.rms_rot_deg, self.rms_pos_mm
            ),
        )
    }
}

/// One method's estimate.
struct Estimate {
    transforms: Vec<(&'static str, &'static str, Iso3)>,
    /// The loop pairs whose misfit is reported (`(left, right)`, equal without noise).
    pairs: Vec<(Iso3, Iso3)>,
    /// `X` and, if the method estimates it, `Y` (`A·X·B = Y`).
    x: Iso3,
    y: Option<Iso3>,
    ml: Option<MlReport>,
}

/// The frames' names and parents: `(camera parent, other frame, its parent)`.
fn frames(eye_to_hand: bool) -> (&'static str, &'static str, &'static str) {
    if eye_to_hand {
        ("base", "target", "gripper")
    } else {
        ("gripper", "target", "base")
    }
}

fn estimate(
    problem: Problem,
    method: Method,
    robot: &[Iso3],
    camera: &[Iso3],
    settings: &Settings,
) -> Result<Estimate, HandEyeError> {
    let (camera_parent, other, other_parent) = frames(settings.eye_to_hand);
    let motion_misfit = |x: &Iso3| -> Vec<(Iso3, Iso3)> {
        axxb::motions(robot, camera)
            .into_iter()
            .map(|(a, b)| (a * x, x * b))
            .collect()
    };
    match (problem, method) {
        (Problem::Axxb, Method::Tsai | Method::Park | Method::Daniilidis) => {
            let solve = match method {
                Method::Tsai => axxb::tsai,
                Method::Park => axxb::park,
                _ => axxb::daniilidis,
            };
            solve(robot, camera).map(|x| Estimate {
                transforms: vec![("camera", camera_parent, x)],
                pairs: motion_misfit(&x),
                x,
                y: None,
                ml: None,
            })
        }
        (_, Method::Lm) => {
            let options = ml::Options {
                robot_side: if settings.eye_to_hand {
                    Side::Left
                } else {
                    Side::Right
                },
                ..settings.ml
            };
            match problem {
                Problem::Axxb => ml::axxb(robot, camera, &options),
                Problem::Axyb => ml::axyb(robot, camera, &options),
            }
            .map(|r| {
                let (x, y) = (r.x, r.y);
                match problem {
                    // Y is a nuisance unknown of AX = XB: reported in the lm block only.
                    Problem::Axxb => Estimate {
                        transforms: vec![("camera", camera_parent, x)],
                        pairs: motion_misfit(&x),
                        x,
                        y: Some(y),
                        ml: Some(r),
                    },
                    Problem::Axyb => Estimate {
                        transforms: vec![("camera", camera_parent, x), (other, other_parent, y)],
                        pairs: robot
                            .iter()
                            .zip(camera)
                            .map(|(a, b)| (a * x, y * b.inverse()))
                            .collect(),
                        x,
                        y: Some(y),
                        ml: Some(r),
                    },
                }
            })
        }
        (Problem::Axyb, Method::Shah | Method::Li) => {
            // A·X·B = Y, i.e. A·X = Y·B⁻¹.
            let b_inv: Vec<Iso3> = camera.iter().map(|b| b.inverse()).collect();
            let solve = if method == Method::Shah {
                axyb::shah
            } else {
                axyb::li
            };
            solve(robot, &b_inv).map(|(x, y)| Estimate {
                transforms: vec![("camera", camera_parent, x), (other, other_parent, y)],
                pairs: robot
                    .iter()
                    .zip(&b_inv)
                    .map(|(a, b)| (a * x, y * b))
                    .collect(),
                x,
                y: Some(y),
                ml: None,
            })
        }
        (p, m) => Err(HandEyeError::InvalidOption(format!(
            "method `{}` does not solve {}; use tsai, park, daniilidis or lm for axxb, shah, li or lm for axyb",
            m.name(),
            p.name()
        ))),
    }
}

/// RMS rotation (deg) and translation (mm) misfit of loop pairs.
fn rms(misfit: &[(Iso3, Iso3)]) -> (f64, f64) {
    let n = misfit.len().max(1) as f64;
    let rot = (misfit
        .iter()
        .map(|(l, r)| (l.rotation.inverse() * r.rotation).angle().powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
        .to_degrees();
    let pos = (misfit
        .iter()
        .map(|(l, r)| (l.translation.vector - r.translation.vector).norm_squared())
        .sum::<f64>()
        / n)
        .sqrt()
        * 1e3;
    (rot, pos)
}

/// The χ² test of an estimate on the stops `kept` under the noise levels of `reference`.
fn outlier_test(
    robot: &[Iso3],
    camera: &[Iso3],
    kept: &[usize],
    e: &Estimate,
    reference: &MlReport,
    side: Side,
) -> Result<Consistency, HandEyeError> {
    let (r, c): (Vec<Iso3>, Vec<Iso3>) = kept.iter().map(|&i| (robot[i], camera[i])).unzip();
    let y = match e.y {
        Some(y) => y,
        None => ml::target_from(&r, &c, &e.x)?,
    };
    let squares = ml::stop_squares(&r, &c, &e.x, &y, &reference.noise, side)?;
    Ok(Consistency::chi_square(
        squares.iter().sum(),
        6 * kept.len(),
        12,
    ))
}

/// Hand-eye calibration of the pose pairs `robot` (`T_base_gripper`, as measured; inverted
/// here for eye-to-hand) and `camera` (`T_camera_target`) by `settings.method`, with every
/// other method of the problem run on the same data to judge its misfit ([`Verdict`]).
///
/// Errors are the chosen method's (bad input, degenerate motions, a method that does not
/// solve the problem, a misfit that is not finite); another method's failure only leaves it
/// out of the comparison.
pub fn calibrate(
    robot: &[Iso3],
    camera: &[Iso3],
    settings: &Settings,
) -> Result<HandEye, HandEyeError> {
    let problem = settings.problem;
    let method = settings.method.unwrap_or(problem.default_method());
    // Eye-to-hand: the same equations with the robot poses inverted (T_gripper_base).
    let robot: Vec<Iso3> = if settings.eye_to_hand {
        robot.iter().map(|a| a.inverse()).collect()
    } else {
        robot.to_vec()
    };
    let side = if settings.eye_to_hand {
        Side::Left
    } else {
        Side::Right
    };
    let own = estimate(problem, method, &robot, camera, settings)?;
    let (rms_rot_deg, rms_pos_mm) = rms(&own.pairs);
    if !(rms_rot_deg.is_finite() && rms_pos_mm.is_finite()) {
        return Err(HandEyeError::Numerical(format!(
            "the loop misfit of `{}` is not finite ({rms_rot_deg} deg, {rms_pos_mm} mm): the \
             estimate is unusable (poses of extreme size or inconsistent rows)",
            method.name()
        )));
    }
    let mut others: Vec<Estimate> = Vec::new();
    let mut misfits = Vec::new();
    for &m in problem.methods() {
        if m == method {
            continue;
        }
        if let Ok(e) = estimate(problem, m, &robot, camera, settings) {
            let (rot_deg, pos_mm) = rms(&e.pairs);
            if rot_deg.is_finite() && pos_mm.is_finite() {
                misfits.push(Misfit {
                    method: m,
                    rot_deg,
                    pos_mm,
                });
                others.push(e);
            }
        }
    }
    // The outlier test, when the maximum likelihood (the chosen method or the reference)
    // down-weights stops.
    let reference = own
        .ml
        .as_ref()
        .or_else(|| others.iter().find_map(|e| e.ml.as_ref()));
    let outliers = match reference {
        Some(r) if !r.downweighted.is_empty() => {
            let kept: Vec<usize> = (0..robot.len())
                .filter(|i| !r.downweighted.contains(i))
                .collect();
            let mut tests = Vec::new();
            for (m, e) in
                std::iter::once((method, &own)).chain(misfits.iter().map(|m| m.method).zip(&others))
            {
                if let Ok(test) = outlier_test(&robot, camera, &kept, e, r, side) {
                    tests.push((m, test));
                }
            }
            Some(OutlierTest {
                downweighted: r.downweighted.clone(),
                tests,
            })
        }
        _ => None,
    };
    let own_misfit = Misfit {
        method,
        rot_deg: rms_rot_deg,
        pos_mm: rms_pos_mm,
    };
    Ok(HandEye {
        problem,
        method,
        poses: robot.len(),
        transforms: own.transforms,
        rms_rot_deg,
        rms_pos_mm,
        verdict: Verdict::new(own_misfit, misfits, outliers),
        ml: own.ml,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn misfit(method: Method, rot_deg: f64, pos_mm: f64) -> Misfit {
        Misfit {
            method,
            rot_deg,
            pos_mm,
        }
    }

    /// The failure of issue 11 (the peers' set `--seed 0 --max-roll-deg 180`): Tsai's loop
    /// misfit 104.9° / 433 mm where the other methods reach 3.54–3.58° / 25.9–27.4 mm.
    #[test]
    fn a_misfit_far_above_the_lowest_is_inconsistent_with_a_hint() {
        let own = misfit(Method::Tsai, 104.9, 433.0);
        let v = Verdict::new(
            own,
            vec![
                misfit(Method::Park, 3.538, 27.4),
                misfit(Method::Lm, 3.580, 26.7),
                misfit(Method::Daniilidis, 3.541, 25.9),
            ],
            None,
        );
        assert!(!v.consistent);
        assert!((v.ratio_rot - 104.9 / 3.538).abs() < 1e-12);
        assert_eq!(v.lowest_pos.method, Method::Daniilidis);
        let hint = v.hint().unwrap();
        assert!(
            hint.starts_with("use --method lm (loop misfit 3.5800 deg, 26.700 mm) or --method "),
            "{hint}"
        );
        assert!(
            hint.contains("park") && hint.contains("daniilidis"),
            "{hint}"
        );
    }

    #[test]
    fn ordinary_and_exact_misfits_are_consistent() {
        let v = Verdict::new(
            misfit(Method::Tsai, 2.50, 12.6),
            vec![
                misfit(Method::Park, 2.47, 12.5),
                misfit(Method::Lm, 2.45, 12.1),
            ],
            None,
        );
        assert!(v.consistent && v.hint().is_none());
        // Exact data: rounding-level misfits, any ratio.
        let v = Verdict::new(
            misfit(Method::Li, 3e-9, 2e-7),
            vec![misfit(Method::Shah, 1e-12, 1e-10)],
            None,
        );
        assert!(v.consistent, "{} {}", v.ratio_rot, v.ratio_pos);
        // Just above twice the lowest translation misfit: inconsistent, and nothing else fits
        // better than the test asks of it except the lowest.
        let v = Verdict::new(
            misfit(Method::Li, 2.45, 24.3),
            vec![misfit(Method::Shah, 2.45, 12.1)],
            None,
        );
        assert!(!v.consistent);
        assert!(v.hint().unwrap().starts_with("use --method shah"));
    }

    /// A misfit ratio that passes but an outlier test that fails is inconsistent, and the
    /// hint names only the methods that pass both.
    #[test]
    fn the_outlier_test_decides_too() {
        let test = |statistic: f64| Consistency::chi_square(statistic, 150, 12);
        let outliers = OutlierTest {
            downweighted: vec![3, 9],
            tests: vec![
                (Method::Shah, test(5000.0)),
                (Method::Li, test(4000.0)),
                (Method::Lm, test(120.0)),
            ],
        };
        let v = Verdict::new(
            misfit(Method::Shah, 5.0, 40.0),
            vec![misfit(Method::Li, 5.2, 41.0), misfit(Method::Lm, 6.0, 45.0)],
            Some(outliers),
        );
        assert!(v.ratio_rot < MISFIT_FACTOR && v.ratio_pos < MISFIT_FACTOR);
        assert!(!v.consistent);
        assert_eq!(v.better.len(), 1);
        assert!(v.hint().unwrap().starts_with("use --method lm"));
    }
}
