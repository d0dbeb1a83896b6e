//! Numerical inverse kinematics by damped least squares with joint limits.
//!
//! Each iteration solves `(JᵀJ + λ²I)·dq = Jᵀ·e` for the body-frame error
//! `e = Log(T(q)⁻¹·T_target)` and the joint Jacobian `J` (flange frame, so `T(q + dq) ≈
//! T(q)·Exp(J·dq)` and `J·dq = e` is the first-order step onto the target). Joints that the step
//! would push past a limit are pinned to that limit and the step is re-solved for the others,
//! so every iterate stays feasible. The damping `λ` adapts Levenberg–Marquardt style: a step
//! that lowers `‖e‖` is accepted and `λ` shrinks (towards Gauss–Newton, for fast final
//! convergence); a step that does not is rejected and `λ` grows (towards a short gradient step).

use armcal_geometry::{Iso3, Vector6, se3};
use nalgebra::{DMatrix, DVector, Matrix6xX};

use crate::{Chain, KinematicsError};

/// Factor by which `λ` shrinks after an accepted step.
const DAMPING_DECREASE: f64 = 0.3;
/// Factor by which `λ` grows after a rejected step.
const DAMPING_INCREASE: f64 = 10.0;
/// Lower bound of `λ`; keeps `JᵀJ + λ²I` positive definite at singular configurations.
const MIN_DAMPING: f64 = 1e-9;
/// Above this `λ` steps are negligible: the iteration has stalled (local minimum, unreachable
/// target or a limit in the way), so the attempt stops early.
const MAX_DAMPING: f64 = 1e4;
/// Largest change of any joint per iteration (rad or m).
const MAX_STEP: f64 = 0.5;
/// An attempt whose cost fell by less than [`STALL_DECREASE`] over this many iterations has
/// stalled in a local minimum or against a limit: it stops rather than creep on (a converging
/// iteration falls by orders of magnitude in that many).
const STALL_WINDOW: usize = 20;
/// See [`STALL_WINDOW`].
const STALL_DECREASE: f64 = 0.01;

/// Settings of [`crate::Chain::inverse`].
#[derive(Debug, Clone, PartialEq)]
pub struct IkOptions {
    /// Maximum number of damped-least-squares iterations (accepted or rejected steps) per
    /// attempt.
    pub max_iterations: usize,
    /// Position tolerance (m).
    pub position_tolerance: f64,
    /// Orientation tolerance (rad).
    pub orientation_tolerance: f64,
    /// Initial damping λ of `(JᵀJ + λ²I)⁻¹Jᵀ`; adapted during the iteration.
    pub damping: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            max_iterations: 300,
            position_tolerance: 1e-10,
            orientation_tolerance: 1e-10,
            damping: 1e-3,
        }
    }
}

/// A converged IK solution.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Joint values, within limits.
    pub q: Vec<f64>,
    /// Iterations used (over all attempts for [`Chain::inverse_with_restarts`]).
    pub iterations: usize,
    /// Final position error (m).
    pub position_error: f64,
    /// Final orientation error (rad).
    pub orientation_error: f64,
}

/// Errors from [`Chain::inverse`] and [`Chain::inverse_with_restarts`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IkError {
    /// The seed has the wrong length or a non-finite value.
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    /// The target pose has a NaN or infinite entry.
    #[error("the target pose is not finite")]
    NonFiniteTarget,
    /// No attempt reached the tolerances; the errors are those of the best attempt.
    #[error(
        "IK did not converge in {attempts} attempt(s), {iterations} iterations: best position error \
         {position_error:.3e} m, orientation error {orientation_error:.3e} rad"
    )]
    NotConverged {
        /// Iterations used over all attempts.
        iterations: usize,
        /// Attempts made (1 for [`Chain::inverse`]).
        attempts: usize,
        /// Position error of the best attempt (m).
        position_error: f64,
        /// Orientation error of the best attempt (rad).
        orientation_error: f64,
    },
}

/// The pose error at one configuration.
struct Residual {
    /// `Log(T(q)⁻¹·T_target)`, the body-frame twist onto the target.
    twist: Vector6<f64>,
    /// `‖p_target − p(q)‖` (m).
    position: f64,
    /// Rotation angle of `R(q)ᵀ·R_target` (rad).
    orientation: f64,
}

impl Residual {
    fn at(chain: &Chain, q: &[f64], target: &Iso3) -> Self {
        let flange_from_target = chain.forward_unchecked(q).inverse() * target;
        Residual {
            twist: se3::log(&flange_from_target),
            position: flange_from_target.translation.vector.norm(),
            orientation: flange_from_target.rotation.angle(),
        }
    }

    fn cost(&self) -> f64 {
        self.twist.norm_squared()
    }

    fn converged(&self, options: &IkOptions) -> bool {
        self.position <= options.position_tolerance
            && self.orientation <= options.orientation_tolerance
    }

    /// Distance from convergence in units of the tolerances, to rank failed attempts.
    fn badness(position: f64, orientation: f64, options: &IkOptions) -> f64 {
        (position / options.position_tolerance).max(orientation / options.orientation_tolerance)
    }
}

fn clamp(q: &mut [f64], limits: &[Option<[f64; 2]>]) {
    for (qi, limit) in q.iter_mut().zip(limits) {
        if let Some([lo, hi]) = limit {
            *qi = qi.clamp(*lo, *hi);
        }
    }
}

/// The damped-least-squares step from `q`, with joints that would leave their limits pinned
/// at the limit and the step re-solved for the remaining joints. `None` if the damped normal
/// equations could not be factorised (only possible with non-finite input).
///
/// With `J_F`, `J_P` the free and pinned columns and `s_P` the pinned joints' moves to their
/// limits, the free step solves `(J_FᵀJ_F + λ²I)·s_F = J_Fᵀ(e − J_P·s_P)`: every block comes
/// from `JᵀJ` and `Jᵀe`, formed once per step; `work` holds the buffers, so the passes do not
/// allocate (this is the inner loop of every simulation).
fn limited_step(
    jacobian: &Matrix6xX<f64>,
    error: &Vector6<f64>,
    damping: f64,
    q: &[f64],
    limits: &[Option<[f64; 2]>],
    work: &mut StepWork,
) -> Option<DVector<f64>> {
    let n = q.len();
    let StepWork {
        gram,
        gradient,
        pinned,
        normal,
        rhs,
    } = work;
    for j in 0..n {
        gradient[j] = jacobian.column(j).dot(error);
        for k in 0..=j {
            let g = jacobian.column(j).dot(&jacobian.column(k));
            gram[(j, k)] = g;
            gram[(k, j)] = g;
        }
    }
    pinned.fill(false);
    let mut step = DVector::zeros(n);
    // Each pass pins at least one more joint, so at most n + 1 passes.
    for _ in 0..=n {
        let mut buffer = std::mem::replace(normal, DMatrix::zeros(0, 0));
        for j in 0..n {
            // Pinned rows become λ²·s_j = 0: the solve leaves their moves to `step`.
            rhs[j] = if pinned[j] {
                0.0
            } else {
                gradient[j]
                    - (0..n)
                        .filter(|&k| pinned[k])
                        .map(|k| gram[(j, k)] * step[k])
                        .sum::<f64>()
            };
            for k in 0..n {
                buffer[(j, k)] = if pinned[j] || pinned[k] {
                    0.0
                } else {
                    gram[(j, k)]
                };
            }
            buffer[(j, j)] += damping * damping;
        }
        let Some(cholesky) = buffer.cholesky() else {
            *normal = DMatrix::zeros(n, n);
            return None;
        };
        cholesky.solve_mut(rhs);
        *normal = cholesky.unpack();

        let mut newly_pinned = false;
        for j in 0..n {
            if pinned[j] {
                continue;
            }
            step[j] = rhs[j];
            if let Some([lo, hi]) = limits[j] {
                let target = q[j] + step[j];
                if target < lo || target > hi {
                    pinned[j] = true;
                    step[j] = target.clamp(lo, hi) - q[j];
                    newly_pinned = true;
                }
            }
        }
        if !newly_pinned {
            break;
        }
        // Re-solve the free joints from scratch against the updated pinned moves.
        for j in 0..n {
            if !pinned[j] {
                step[j] = 0.0;
            }
        }
    }
    let largest = step.amax();
    if largest > MAX_STEP {
        step *= MAX_STEP / largest;
    }
    Some(step)
}

/// The buffers of [`limited_step`], allocated once per IK attempt.
struct StepWork {
    gram: DMatrix<f64>,
    gradient: DVector<f64>,
    pinned: Vec<bool>,
    normal: DMatrix<f64>,
    rhs: DVector<f64>,
}

impl StepWork {
    fn new(n: usize) -> Self {
        StepWork {
            gram: DMatrix::zeros(n, n),
            gradient: DVector::zeros(n),
            pinned: vec![false; n],
            normal: DMatrix::zeros(n, n),
            rhs: DVector::zeros(n),
        }
    }
}

impl Chain {
    /// Joint values that put the flange at `base_from_flange_target`, by damped least squares
    /// from the seed `q0`, within the joint limits.
    ///
    /// The seed is clamped into the limits first; joints without limits are free (and not
    /// wrapped). The result is accepted when both the position error (m) and the orientation
    /// error (rad) are within the tolerances of `options`. A local method: from a poor seed it
    /// may stall in a local minimum or against a limit, see [`Chain::inverse_with_restarts`].
    ///
    /// # Errors
    /// [`IkError::Kinematics`] for a seed of the wrong length or with NaN/infinite values,
    /// [`IkError::NonFiniteTarget`], and [`IkError::NotConverged`] when the tolerances were not
    /// reached (unreachable target, local minimum, or `max_iterations` too small).
    ///
    /// ```
    /// use armcal_kinematics::{IkOptions, testing::reinovo_table1};
    ///
    /// let robot = reinovo_table1();
    /// let q_true = [0.3, 0.8, -0.4, 1.1, 0.6, -0.9];
    /// let target = robot.forward(&q_true)?;
    /// let seed = [0.4, 0.7, -0.2, 1.0, 0.8, -1.0];
    /// let solution = robot.inverse(&target, &seed, &IkOptions::default())?;
    /// assert!(solution.position_error < 1e-10 && solution.orientation_error < 1e-10);
    /// let reached = robot.forward(&solution.q)?;
    /// assert!((reached.translation.vector - target.translation.vector).norm() < 1e-10);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn inverse(
        &self,
        base_from_flange_target: &Iso3,
        q0: &[f64],
        options: &IkOptions,
    ) -> Result<IkSolution, IkError> {
        self.check_joints(q0)?;
        let target = base_from_flange_target;
        let finite = target.translation.vector.iter().all(|v| v.is_finite())
            && target.rotation.coords.iter().all(|v| v.is_finite());
        if !finite {
            return Err(IkError::NonFiniteTarget);
        }

        let limits = self.joint_limits();
        let mut q = q0.to_vec();
        clamp(&mut q, &limits);
        let mut residual = Residual::at(self, &q, target);
        let mut jacobian = self.joint_jacobian(&q);
        let mut damping = options.damping.max(MIN_DAMPING);
        let mut iterations = 0;
        let mut window_start_cost = residual.cost();
        let mut work = StepWork::new(q.len());

        while !residual.converged(options) {
            let mut stalled = false;
            if iterations > 0 && iterations % STALL_WINDOW == 0 {
                stalled = residual.cost() > (1.0 - STALL_DECREASE) * window_start_cost;
                window_start_cost = residual.cost();
            }
            if stalled || iterations >= options.max_iterations || damping > MAX_DAMPING {
                return Err(IkError::NotConverged {
                    iterations,
                    attempts: 1,
                    position_error: residual.position,
                    orientation_error: residual.orientation,
                });
            }
            iterations += 1;
            let accepted =
                limited_step(&jacobian, &residual.twist, damping, &q, &limits, &mut work)
                    .map(|step| {
                        let mut candidate: Vec<f64> =
                            q.iter().zip(&step).map(|(a, b)| a + b).collect();
                        // Only rounding can leave the limits here; keep the promise exactly.
                        clamp(&mut candidate, &limits);
                        let r = Residual::at(self, &candidate, target);
                        (candidate, r)
                    })
                    .filter(|(_, r)| r.cost() < residual.cost());
            match accepted {
                Some((candidate, r)) => {
                    q = candidate;
                    residual = r;
                    jacobian = self.joint_jacobian(&q);
                    damping = (damping * DAMPING_DECREASE).max(MIN_DAMPING);
                }
                None => damping *= DAMPING_INCREASE,
            }
        }
        Ok(IkSolution {
            q,
            iterations,
            position_error: residual.position,
            orientation_error: residual.orientation,
        })
    }

    /// [`Chain::inverse`] from `q0`, then from up to `restarts` further seeds drawn from
    /// `sample`, returning the first solution found.
    ///
    /// `sample` supplies the seeds (e.g. uniform within the limits from a seeded generator), so
    /// the caller controls reproducibility. [`IkSolution::iterations`] counts all attempts.
    ///
    /// # Errors
    /// As [`Chain::inverse`]; a seed of the wrong length or with non-finite values stops the
    /// search at once. [`IkError::NotConverged`] reports the best attempt.
    ///
    /// ```
    /// use armcal_kinematics::{IkOptions, testing::reinovo_table1};
    ///
    /// let robot = reinovo_table1();
    /// let target = robot.forward(&[1.2, -0.5, 0.9, -2.0, 1.1, 2.5])?;
    /// // A small deterministic generator standing in for a seeded RNG.
    /// let mut state = 12345_u64;
    /// let mut uniform = move || {
    ///     state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ///     (state >> 11) as f64 / (1u64 << 53) as f64
    /// };
    /// let sample = || (0..6).map(|_| (uniform() * 2.0 - 1.0) * 2.9).collect();
    /// let solution = robot.inverse_with_restarts(&target, &[0.0; 6], &IkOptions::default(), 20, sample)?;
    /// assert!(solution.position_error < 1e-10 && solution.orientation_error < 1e-10);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn inverse_with_restarts(
        &self,
        base_from_flange_target: &Iso3,
        q0: &[f64],
        options: &IkOptions,
        restarts: usize,
        mut sample: impl FnMut() -> Vec<f64>,
    ) -> Result<IkSolution, IkError> {
        let mut total_iterations = 0;
        let mut best: Option<(f64, f64)> = None;
        for attempt in 0..=restarts {
            let seed = if attempt == 0 { q0.to_vec() } else { sample() };
            match self.inverse(base_from_flange_target, &seed, options) {
                Ok(mut solution) => {
                    solution.iterations += total_iterations;
                    return Ok(solution);
                }
                Err(IkError::NotConverged {
                    iterations,
                    position_error,
                    orientation_error,
                    ..
                }) => {
                    total_iterations += iterations;
                    let better = best.is_none_or(|(p, o)| {
                        Residual::badness(position_error, orientation_error, options)
                            < Residual::badness(p, o, options)
                    });
                    if better {
                        best = Some((position_error, orientation_error));
                    }
                }
                Err(e) => return Err(e),
            }
        }
        // At least one attempt is made, so `best` is set.
        let (position_error, orientation_error) = best.unwrap_or((f64::INFINITY, f64::INFINITY));
        Err(IkError::NotConverged {
            iterations: total_iterations,
            attempts: restarts + 1,
            position_error,
            orientation_error,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Link;
    use crate::testing::reinovo_table1;

    /// SplitMix64: a deterministic seed source without a rand dependency.
    struct SplitMix(u64);

    impl SplitMix {
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
        }

        fn within_limits(&mut self, chain: &Chain) -> Vec<f64> {
            chain
                .joint_limits()
                .into_iter()
                .map(|l| {
                    let [lo, hi] = l.unwrap_or([-3.0, 3.0]);
                    self.uniform(lo, hi)
                })
                .collect()
        }
    }

    fn assert_reaches(chain: &Chain, target: &Iso3, solution: &IkSolution) {
        let options = IkOptions::default();
        assert!(solution.position_error <= options.position_tolerance);
        assert!(solution.orientation_error <= options.orientation_tolerance);
        let reached = chain.forward(&solution.q).unwrap();
        let error = reached.inverse() * target;
        assert!(error.translation.vector.norm() <= 1e-10);
        assert!(error.rotation.angle() <= 1e-10);
        for (q, limit) in solution.q.iter().zip(chain.joint_limits()) {
            if let Some([lo, hi]) = limit {
                assert!((lo..=hi).contains(q), "{q} outside [{lo}, {hi}]");
            }
        }
    }

    // Deterministic seeds rather than proptest: IK is a local method, so an unlucky random
    // case would make a flaky test rather than reveal a bug.

    #[test]
    fn recovers_random_reachable_targets() {
        let robot = reinovo_table1();
        let mut rng = SplitMix(2019);
        for _ in 0..100 {
            let target = robot.forward(&rng.within_limits(&robot)).unwrap();
            let solution = robot
                .inverse_with_restarts(&target, &[0.0; 6], &IkOptions::default(), 200, || {
                    rng.within_limits(&robot)
                })
                .unwrap();
            assert_reaches(&robot, &target, &solution);
        }
    }

    #[test]
    fn converges_from_a_nearby_seed() {
        let robot = reinovo_table1();
        // The wrist is singular where θ5 + q5 ≡ 0 (mod π); stay 0.3 rad clear of it.
        let wrist_offset = robot.links[4].get(crate::Param::THETA).unwrap();
        let mut rng = SplitMix(1);
        let mut tried = 0;
        while tried < 300 {
            let q_true: Vec<f64> = (0..6).map(|_| rng.uniform(-2.7, 2.7)).collect();
            let wrist = (q_true[4] + wrist_offset).rem_euclid(std::f64::consts::PI);
            if wrist.min(std::f64::consts::PI - wrist) < 0.3 {
                continue;
            }
            tried += 1;
            let target = robot.forward(&q_true).unwrap();
            let q0: Vec<f64> = q_true.iter().map(|q| q + rng.uniform(-0.2, 0.2)).collect();
            let solution = robot.inverse(&target, &q0, &IkOptions::default()).unwrap();
            assert_reaches(&robot, &target, &solution);
        }
    }

    #[test]
    fn chain_without_joints_is_handled() {
        let chain = Chain::new(vec![Link::dh(0.3, 0.2, 0.1, 0.4).fixed()]);
        let here = chain.forward(&[]).unwrap();
        let s = chain.inverse(&here, &[], &IkOptions::default()).unwrap();
        assert!(s.q.is_empty() && s.iterations == 0);
        let elsewhere = Iso3::translation(1.0, 0.0, 0.0);
        let err = chain
            .inverse(&elsewhere, &[], &IkOptions::default())
            .unwrap_err();
        assert!(matches!(err, IkError::NotConverged { .. }));
    }

    #[test]
    fn exact_seed_converges_without_iterating() {
        let robot = reinovo_table1();
        let q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
        let s = robot
            .inverse(&robot.forward(&q).unwrap(), &q, &IkOptions::default())
            .unwrap();
        assert_eq!(s.iterations, 0);
        assert_eq!(s.q, q);
    }

    #[test]
    fn respects_joint_limits() {
        let robot = reinovo_table1();
        let mut rng = SplitMix(7);
        for _ in 0..20 {
            let target = robot.forward(&rng.within_limits(&robot)).unwrap();
            // Seeds outside the limits are clamped, not rejected.
            let q0: Vec<f64> = (0..6).map(|_| rng.uniform(-3.1, 3.1) * 1.5).collect();
            let solution = robot
                .inverse_with_restarts(&target, &q0, &IkOptions::default(), 30, || {
                    rng.within_limits(&robot)
                })
                .unwrap();
            assert_reaches(&robot, &target, &solution);
        }
    }

    #[test]
    fn an_attempt_that_stalls_against_a_limit_stops() {
        // The pose of q2 = 3.05 rad, beyond its 170° limit: from the zero seed the iteration
        // creeps along the limit; without the stall exit it goes on until the damping blows up
        // (94 iterations), with it it stops at the end of the window that stalled.
        let robot = reinovo_table1();
        let mut free = robot.clone();
        free.links.iter_mut().for_each(|l| l.limits = None);
        let target = free.forward(&[0.3, 3.05, 1.0, 1.1, 0.6, -0.9]).unwrap();
        match robot.inverse(&target, &[0.0; 6], &IkOptions::default()) {
            Err(IkError::NotConverged { iterations, .. }) => {
                assert!(
                    iterations % STALL_WINDOW == 0 && iterations < 94,
                    "{iterations}"
                );
            }
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn target_beyond_a_limit_is_not_reached() {
        // One revolute joint limited to [-0.5, 0.5]; the target needs q = 1.
        let chain = Chain::new(vec![Link::dh(0.3, 0.4, 0.1, 0.0).with_limits(-0.5, 0.5)]);
        let target = chain.forward(&[1.0]).unwrap();
        let err = chain
            .inverse(&target, &[0.0], &IkOptions::default())
            .unwrap_err();
        assert!(matches!(err, IkError::NotConverged { .. }), "{err}");
        // Unlimited, the same target is reached.
        let mut free = chain.clone();
        free.links[0].limits = None;
        assert_reaches(
            &free,
            &target,
            &free
                .inverse(&target, &[0.0], &IkOptions::default())
                .unwrap(),
        );
    }

    #[test]
    fn unreachable_target_is_an_error() {
        let robot = reinovo_table1();
        let target = Iso3::translation(10.0, 0.0, 0.0);
        let mut rng = SplitMix(3);
        let err = robot
            .inverse_with_restarts(&target, &[0.0; 6], &IkOptions::default(), 3, || {
                rng.within_limits(&robot)
            })
            .unwrap_err();
        match err {
            IkError::NotConverged {
                attempts,
                position_error,
                ..
            } => {
                assert_eq!(attempts, 4);
                // The arm reaches about 1 m, so at least 9 m remain.
                assert!(position_error > 8.0, "{position_error}");
            }
            other => panic!("unexpected {other}"),
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        let robot = reinovo_table1();
        let target = robot.forward(&[0.0; 6]).unwrap();
        let options = IkOptions::default();
        assert_eq!(
            robot.inverse(&target, &[0.0; 5], &options),
            Err(IkError::Kinematics(KinematicsError::WrongJointCount {
                expected: 6,
                got: 5
            }))
        );
        let err = robot
            .inverse(&target, &[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0], &options)
            .unwrap_err();
        assert!(matches!(
            err,
            IkError::Kinematics(KinematicsError::NonFiniteJoint { joint: 2, .. })
        ));
        let nan_target = Iso3::translation(f64::NAN, 0.0, 0.0);
        assert_eq!(
            robot.inverse(&nan_target, &[0.0; 6], &options),
            Err(IkError::NonFiniteTarget)
        );
        // A bad sampled seed stops the restarts with the same error.
        let err = robot
            .inverse_with_restarts(
                &Iso3::translation(10.0, 0.0, 0.0),
                &[0.0; 6],
                &options,
                5,
                || vec![0.0; 2],
            )
            .unwrap_err();
        assert!(matches!(
            err,
            IkError::Kinematics(KinematicsError::WrongJointCount { .. })
        ));
    }

    #[test]
    fn forward_rejects_bad_joints() {
        let robot = reinovo_table1();
        assert!(matches!(
            robot.forward(&[0.0; 7]),
            Err(KinematicsError::WrongJointCount {
                expected: 6,
                got: 7
            })
        ));
        assert!(matches!(
            robot.forward(&[0.0, 0.0, 0.0, f64::INFINITY, 0.0, 0.0]),
            Err(KinematicsError::NonFiniteJoint { joint: 4, .. })
        ));
    }

    #[test]
    fn prismatic_and_modified_dh_chains_are_solved() {
        let mut slider = Link::dh(0.4, 0.1, 0.2, 0.0).with_limits(-0.5, 0.5);
        slider.joint = crate::JointKind::Prismatic;
        let mut chain = Chain::new(vec![
            Link::modified_dh(0.0, 0.0, 0.3, 0.0),
            slider,
            Link::modified_dh(1.2, 0.3, 0.0, 0.2),
            Link::hayati(0.01, 0.25, 0.1, 0.02),
            Link::dh(-1.3, 0.05, 0.1, 0.0),
            Link::modified_dh(0.9, 0.0, 0.12, 0.0),
        ]);
        assert_eq!(chain.links[0].model.name(), "modified_dh");
        chain.links.push(Link::dh(0.0, 0.0, 0.05, 0.0).fixed());
        let mut rng = SplitMix(11);
        for _ in 0..10 {
            let target = chain.forward(&rng.within_limits(&chain)).unwrap();
            let solution = chain
                .inverse_with_restarts(&target, &[0.0; 6], &IkOptions::default(), 30, || {
                    rng.within_limits(&chain)
                })
                .unwrap();
            assert_reaches(&chain, &target, &solution);
        }
    }
}
