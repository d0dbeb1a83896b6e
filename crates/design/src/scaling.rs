//! Scaling parameters of different units so that they compare.
//!
//! The identification Jacobian mixes radians (rotations, link twists and offsets) and metres
//! (translations, link lengths): its singular values, and every index and criterion but D,
//! change with the units. armcal measures angles as the arc length they sweep at the cell's
//! **characteristic length** `ℓ`: a scaled angle coordinate is `ℓ·θ` (metres), so the Jacobian's
//! angle columns are divided by `ℓ`. `ℓ` is the largest robot's reach bound, `Σ(|a| + |d|)`
//! over its nominal links (1.16 m for the paper's Reinovo arms), or 1 m in a cell without
//! robots: a rotation error of 1 mrad then weighs as much as the ~1 mm it moves the robot's
//! far end. Lengths keep their metres. The whitened residuals are already dimensionless.

use armcal_problem::Problem;

/// The scale of each coordinate (see the module documentation (its source file)).
#[derive(Debug, Clone, PartialEq)]
pub struct Scaling {
    /// The characteristic length `ℓ` (m).
    pub length_m: f64,
    /// Per coordinate, the factor that turns it into a scaled coordinate: `ℓ` for an angle,
    /// 1 for a length.
    pub scale: Vec<f64>,
}

/// Whether the identification coordinate `name` of `problem` is an angle (radians): an
/// unknown's `rot_*`, or a kinematic parameter its link model declares an angle
/// ([`System::coordinate_kind`](armcal_problem::System::coordinate_kind)).
pub fn is_angle(problem: &Problem, name: &str) -> bool {
    problem.system.coordinate_kind(name) == Some(armcal_kinematics::ParamKind::Angle)
}

impl Scaling {
    /// The scaling of the coordinates `names` of `problem`.
    pub fn of(problem: &Problem, names: &[String]) -> Self {
        let reach = problem
            .system
            .nominal
            .chains
            .iter()
            .map(|chain| chain.links.iter().map(|l| l.length_bound()).sum::<f64>())
            .fold(0.0, f64::max);
        let length_m = if reach > 0.0 { reach } else { 1.0 };
        let scale = names
            .iter()
            .map(|n| if is_angle(problem, n) { length_m } else { 1.0 })
            .collect();
        Scaling { length_m, scale }
    }
}
