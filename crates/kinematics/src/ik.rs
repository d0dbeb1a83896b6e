//! Numerical inverse kinematics by damped least squares with joint limits.

/// Settings of [`crate::Chain::inverse`].
#[derive(Debug, Clone, PartialEq)]
pub struct IkOptions {
    /// Maximum number of damped-least-squares iterations per attempt.
    pub max_iterations: usize,
    /// Position tolerance (m).
    pub position_tolerance: f64,
    /// Orientation tolerance (rad).
    pub orientation_tolerance: f64,
    /// Damping λ of `(JᵀJ + λ²I)⁻¹Jᵀ`.
    pub damping: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions { max_iterations: 200, position_tolerance: 1e-10, orientation_tolerance: 1e-10, damping: 1e-3 }
    }
}

/// A converged IK solution.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Joint values, within limits.
    pub q: Vec<f64>,
    /// Iterations used.
    pub iterations: usize,
    /// Final position error (m).
    pub position_error: f64,
    /// Final orientation error (rad).
    pub orientation_error: f64,
}
