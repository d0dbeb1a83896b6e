//! Design criteria: what "a better pose set" means, as a function of the information matrix.
//!
//! All criteria are evaluated on the information matrix `M = J̃ᵀJ̃ + P` in **scaled
//! coordinates** (see [`crate::Scaling`]): `J̃` the whitened identification Jacobian, `P` the
//! priors' information. The covariance of the estimate is `M⁻¹` (the Cramér–Rao bound), so
//!
//! - **D** maximises `log det M`: the smallest confidence ellipsoid of all parameters; it does
//!   not depend on the scaling (up to a constant) and is the default;
//! - **A** minimises `trace M⁻¹`: the mean variance of the (scaled) parameters;
//! - **E** maximises the smallest eigenvalue of `M`: the worst direction's variance;
//! - **c** minimises the variance of one quantity, `trace(Kᵀ M⁻¹ K)` with `K` selecting the
//!   three rotation or translation coordinates of one unknown (`c:active.base.translation`):
//!   when one transform matters most.

use std::fmt;
use std::str::FromStr;

use nalgebra::{DMatrix, SymmetricEigen};

/// Which half of an unknown transform a c criterion is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// Its rotation (`rot_x`, `rot_y`, `rot_z`).
    Rotation,
    /// Its translation (`pos_x`, `pos_y`, `pos_z`).
    Translation,
}

impl Part {
    /// The coordinate names' prefix in the identification (`rot_`, `pos_`).
    pub fn prefix(self) -> &'static str {
        match self {
            Part::Rotation => "rot_",
            Part::Translation => "pos_",
        }
    }
}

/// A quantity of a c criterion: `<frame>.translation` or `<frame>.rotation` of an unknown frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Quantity {
    /// The unknown frame (`active.base`).
    pub frame: String,
    /// Rotation or translation.
    pub part: Part,
}

impl Quantity {
    /// Whether the identification coordinate `name` (`active.base.pos_x`) belongs to it.
    pub fn covers(&self, name: &str) -> bool {
        name.strip_prefix(&self.frame)
            .and_then(|rest| rest.strip_prefix('.'))
            .is_some_and(|c| c.starts_with(self.part.prefix()) && !c.contains('.'))
    }
}

impl fmt::Display for Quantity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let part = match self.part {
            Part::Rotation => "rotation",
            Part::Translation => "translation",
        };
        write!(f, "{}.{part}", self.frame)
    }
}

/// A design criterion (see the module documentation (its source file)).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Criterion {
    /// Maximise `log det M`.
    D,
    /// Minimise `trace M⁻¹`.
    A,
    /// Maximise `λ_min(M)`.
    E,
    /// Minimise the variance of one quantity.
    C(Quantity),
}

impl FromStr for Criterion {
    type Err = String;

    /// `D`, `A`, `E` or `c:<frame>.translation` / `c:<frame>.rotation`.
    ///
    /// ```
    /// use armcal_design::{Criterion, Part};
    /// let c: Criterion = "c:active.base.translation".parse().unwrap();
    /// let Criterion::C(q) = &c else { panic!() };
    /// assert_eq!((q.frame.as_str(), q.part), ("active.base", Part::Translation));
    /// assert_eq!(c.to_string(), "c:active.base.translation");
    /// assert!("c:active.base".parse::<Criterion>().is_err());
    /// assert_eq!("D".parse::<Criterion>(), Ok(Criterion::D));
    /// ```
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let expected = || {
            format!(
                "expected D, A, E or c:<frame>.translation / c:<frame>.rotation (e.g. c:active.base.translation), got `{s}`"
            )
        };
        match s {
            "D" | "d" => return Ok(Criterion::D),
            "A" | "a" => return Ok(Criterion::A),
            "E" | "e" => return Ok(Criterion::E),
            _ => {}
        }
        let rest = s
            .strip_prefix("c:")
            .or_else(|| s.strip_prefix("C:"))
            .ok_or_else(expected)?;
        let (frame, part) = rest.rsplit_once('.').ok_or_else(expected)?;
        let part = match part {
            "translation" => Part::Translation,
            "rotation" => Part::Rotation,
            _ => return Err(expected()),
        };
        if frame.is_empty() {
            return Err(expected());
        }
        Ok(Criterion::C(Quantity {
            frame: frame.to_string(),
            part,
        }))
    }
}

impl fmt::Display for Criterion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Criterion::D => f.write_str("D"),
            Criterion::A => f.write_str("A"),
            Criterion::E => f.write_str("E"),
            Criterion::C(q) => write!(f, "c:{q}"),
        }
    }
}

/// A pivot² of the Cholesky factor below this fraction of `M`'s largest diagonal entry is a
/// direction the information does not determine: rounding lets the factorisation of a
/// singular `M` succeed (two optical-axis lines give pivots² of ~1e-17 of the largest), while
/// the weakest direction of a usable design is ~1e-3 of it.
const SINGULAR: f64 = 1e-12;

/// The Cholesky factor of `M`, or `None` when `M` is singular to rounding ([`SINGULAR`]).
fn regular_cholesky(m: &DMatrix<f64>) -> Option<nalgebra::Cholesky<f64, nalgebra::Dyn>> {
    let chol = m.clone().cholesky()?;
    let largest = m.diagonal().iter().copied().fold(0.0, f64::max);
    let l = chol.l_dirty();
    let smallest = (0..m.nrows())
        .map(|i| l[(i, i)].powi(2))
        .fold(f64::INFINITY, f64::min);
    (smallest > SINGULAR * largest).then_some(chol)
}

/// `log det M`, or `None` when `M` is singular (to rounding).
pub fn log_det(m: &DMatrix<f64>) -> Option<f64> {
    let chol = regular_cholesky(m)?;
    let l = chol.l_dirty();
    let s: f64 = (0..m.nrows()).map(|i| l[(i, i)].ln()).sum();
    Some(2.0 * s)
}

/// `trace(Kᵀ M⁻¹ K)`, or `None` when `M` is singular (to rounding).
pub fn linear(m: &DMatrix<f64>, k: &DMatrix<f64>) -> Option<f64> {
    let chol = regular_cholesky(m)?;
    let x = chol.solve(k);
    Some(k.component_mul(&x).sum())
}

/// The smallest eigenvalue of the symmetric `M`, or `None` when it is not positive (relative
/// to the largest, to rounding).
pub fn smallest_eigenvalue(m: &DMatrix<f64>) -> Option<f64> {
    let e = SymmetricEigen::new(m.clone()).eigenvalues;
    let (lo, hi) = e.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &v| {
        (lo.min(v), hi.max(v))
    });
    (lo > 1e-13 * hi).then_some(lo)
}

/// A criterion bound to the coordinates of one analysis: the matrix `K` of a c criterion.
#[derive(Debug, Clone)]
pub struct Objective {
    /// The criterion.
    pub criterion: Criterion,
    /// `K` in scaled coordinates (`n × 3` for c, `n × n` identity for A, empty otherwise).
    pub k: DMatrix<f64>,
}

impl Objective {
    /// Binds `criterion` to the coordinates `names` with their `scale` ([`crate::Scaling`]).
    ///
    /// # Errors
    /// A c criterion whose quantity has no free coordinate among `names`.
    pub fn new(criterion: &Criterion, names: &[String], scale: &[f64]) -> Result<Self, String> {
        let n = names.len();
        let k = match criterion {
            Criterion::A => DMatrix::identity(n, n),
            Criterion::C(q) => {
                let columns: Vec<usize> = (0..n).filter(|&i| q.covers(&names[i])).collect();
                if columns.is_empty() {
                    let frames: std::collections::BTreeSet<&str> = names
                        .iter()
                        .filter_map(|c| c.rsplit_once('.').map(|(f, _)| f))
                        .collect();
                    return Err(format!(
                        "criterion c:{q}: `{}` has no free {} coordinate here; the estimated frames are {}",
                        q.frame,
                        match q.part {
                            Part::Rotation => "rotation",
                            Part::Translation => "translation",
                        },
                        frames.into_iter().collect::<Vec<_>>().join(", ")
                    ));
                }
                let mut k = DMatrix::zeros(n, columns.len());
                // θ = S⁻¹ θ_scaled: a physical coordinate is its scaled one over its scale.
                for (j, &i) in columns.iter().enumerate() {
                    k[(i, j)] = 1.0 / scale[i];
                }
                k
            }
            Criterion::D | Criterion::E => DMatrix::zeros(0, 0),
        };
        Ok(Objective {
            criterion: criterion.clone(),
            k,
        })
    }

    /// The loss of information matrix `m` (scaled coordinates): lower is better; `+∞` for a
    /// singular `m` (a pose set that leaves some direction undetermined).
    /// D: `−log det M`; A, c: `trace(Kᵀ M⁻¹ K)`; E: `−λ_min(M)`.
    pub fn loss(&self, m: &DMatrix<f64>) -> f64 {
        match self.criterion {
            Criterion::D => log_det(m).map_or(f64::INFINITY, |v| -v),
            Criterion::A | Criterion::C(_) => linear(m, &self.k).unwrap_or(f64::INFINITY),
            Criterion::E => smallest_eigenvalue(m).map_or(f64::INFINITY, |l| -l),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantities_cover_their_coordinates_only() {
        let q = Quantity {
            frame: "active.base".into(),
            part: Part::Translation,
        };
        assert!(q.covers("active.base.pos_x"));
        assert!(!q.covers("active.base.rot_x"));
        assert!(!q.covers("active.base2.pos_x"));
        assert!(!q.covers("camera.pos_x"));
    }

    #[test]
    fn losses_match_their_definitions() {
        let m = DMatrix::from_row_slice(2, 2, &[4.0, 1.0, 1.0, 3.0]);
        let names = vec!["f.rot_x".to_string(), "f.pos_x".to_string()];
        let scale = [2.0, 1.0];
        let d = Objective::new(&Criterion::D, &names, &scale).unwrap();
        assert!((d.loss(&m) + 11f64.ln()).abs() < 1e-12);
        let a = Objective::new(&Criterion::A, &names, &scale).unwrap();
        assert!((a.loss(&m) - 7.0 / 11.0).abs() < 1e-12);
        let c: Criterion = "c:f.rotation".parse().unwrap();
        let c = Objective::new(&c, &names, &scale).unwrap();
        // (M⁻¹)₀₀ = 3/11, over scale² = 4.
        assert!((c.loss(&m) - 3.0 / 11.0 / 4.0).abs() < 1e-12);
        let e = Objective::new(&Criterion::E, &names, &scale).unwrap();
        let l = 3.5 - (0.25f64 + 1.0).sqrt();
        assert!((e.loss(&m) + l).abs() < 1e-12);
        let singular = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
        for o in [&d, &a, &c, &e] {
            assert_eq!(o.loss(&singular), f64::INFINITY);
        }
        let missing: Criterion = "c:g.translation".parse().unwrap();
        assert!(Objective::new(&missing, &names, &scale).is_err());
    }
}
