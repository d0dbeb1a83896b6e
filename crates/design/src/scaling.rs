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

/// Whether the identification coordinate `name` is an angle (radians): an unknown's `rot_*`,
/// a link's `alpha`, `theta` or `beta`, a URDF joint's `droll`, `dpitch`, `dyaw` or `offset`
/// (read as a revolute joint's: a prismatic URDF joint's offset is shown as an angle too).
pub fn is_angle(name: &str) -> bool {
    let last = name.rsplit('.').next().unwrap_or(name);
    last.starts_with("rot")
        || matches!(
            last,
            "alpha" | "theta" | "beta" | "gamma" | "droll" | "dpitch" | "dyaw" | "offset"
        )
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
            .map(|n| if is_angle(n) { length_m } else { 1.0 })
            .collect();
        Scaling { length_m, scale }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_are_recognised_by_their_coordinate() {
        assert!(is_angle("active.base.rot_z"));
        assert!(is_angle("active.link2.beta"));
        assert!(is_angle("passive.link1.theta"));
        assert!(!is_angle("active.base.pos_z"));
        assert!(!is_angle("active.link2.a"));
        assert!(!is_angle("active.link4.d"));
    }
}
