//! Checks of values read from constraint and solver blocks: each returns the value or a
//! [`SpecError`] at its key saying what was expected, so that every plugin words the same
//! mistake the same way.
//!
//! ```
//! use armcal_problem::check;
//! assert_eq!(check::positive("sigma", 0.3, "length").unwrap(), 0.3);
//! let e = check::positive("sigma", -1.0, "length").unwrap_err();
//! assert_eq!(e.to_string(), "key `sigma`: expected a positive length, got -1");
//! ```

use crate::{Loss, SpecError};

/// A finite number `> 0`; `what` names the quantity (`length`, `angle`, `number`).
pub fn positive(key: &str, value: f64, what: &str) -> Result<f64, SpecError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(SpecError::at(
            key,
            format!("expected a positive {what}, got {value}"),
        ))
    }
}

/// A finite number `≥ 0` (a noise level, where 0 means none).
pub fn non_negative(key: &str, value: f64, what: &str) -> Result<f64, SpecError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(SpecError::at(
            key,
            format!("expected a {what} ≥ 0, got {value}"),
        ))
    }
}

/// A count of at least one (iterations, tries).
pub fn at_least_one(key: &str, n: usize) -> Result<usize, SpecError> {
    if n >= 1 {
        Ok(n)
    } else {
        Err(SpecError::at(key, "expected at least 1"))
    }
}

/// A number strictly between 0 and 1 (a relative tolerance such as a rank threshold).
pub fn fraction(key: &str, value: f64) -> Result<f64, SpecError> {
    if value > 0.0 && value < 1.0 {
        Ok(value)
    } else {
        Err(SpecError::at(key, "expected a number in (0, 1)"))
    }
}

/// An interval `[lo, hi]` of finite numbers with `0 < lo ≤ hi` (a distance range); `names`
/// are the ends as the documentation writes them (`["L_min", "L_max"]`).
///
/// ```
/// use armcal_problem::check;
/// assert!(check::positive_interval("distance", [300.0, 600.0], ["lo", "hi"]).is_ok());
/// let e = check::positive_interval("distance", [600.0, 300.0], ["lo", "hi"]).unwrap_err();
/// assert_eq!(e.message, "expected [lo, hi] with 0 < lo ≤ hi, got [600, 300]");
/// ```
pub fn positive_interval(
    key: &str,
    [lo, hi]: [f64; 2],
    [lo_name, hi_name]: [&str; 2],
) -> Result<[f64; 2], SpecError> {
    if lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo {
        Ok([lo, hi])
    } else {
        Err(SpecError::at(
            key,
            format!(
                "expected [{lo_name}, {hi_name}] with 0 < {lo_name} ≤ {hi_name}, got [{lo}, {hi}]"
            ),
        ))
    }
}

/// A robust loss whose scale (in units of the constraint's σ) is positive and finite; an
/// error at `loss.scale` otherwise.
///
/// ```
/// use armcal_problem::{Loss, check};
/// assert!(check::loss(Loss::Huber { scale: 3.0 }).is_ok());
/// let e = check::loss(Loss::Cauchy { scale: 0.0 }).unwrap_err();
/// assert_eq!(e.key.as_deref(), Some("loss.scale"));
/// ```
pub fn loss(loss: Loss) -> Result<Loss, SpecError> {
    match loss {
        Loss::Trivial => Ok(loss),
        Loss::Huber { scale } | Loss::Cauchy { scale } => {
            positive("loss.scale", scale, "scale (in units of sigma)").map(|_| loss)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_check_names_its_key_and_refuses_non_finite_values() {
        for bad in [f64::NAN, f64::INFINITY, -1.0] {
            assert_eq!(
                positive("a", bad, "x").unwrap_err().key.as_deref(),
                Some("a")
            );
            assert!(non_negative("b", bad, "x").is_err());
            assert!(fraction("c", bad).is_err());
            assert!(positive_interval("d", [bad, 1.0], ["lo", "hi"]).is_err());
            assert!(positive_interval("d", [1.0, bad], ["lo", "hi"]).is_err());
        }
        assert!(positive("a", 0.0, "x").is_err());
        assert_eq!(non_negative("b", 0.0, "x").unwrap(), 0.0);
        assert!(fraction("c", 0.0).is_err() && fraction("c", 1.0).is_err());
        assert_eq!(fraction("c", 0.5).unwrap(), 0.5);
        assert_eq!(
            at_least_one("n", 0).unwrap_err().message,
            "expected at least 1"
        );
        assert_eq!(at_least_one("n", 2).unwrap(), 2);
        assert_eq!(
            positive_interval("d", [2.0, 2.0], ["lo", "hi"]).unwrap(),
            [2.0, 2.0]
        );
        assert!(positive_interval("d", [0.0, 2.0], ["lo", "hi"]).is_err());
    }

    #[test]
    fn a_loss_scale_must_be_positive() {
        assert_eq!(loss(Loss::Trivial).unwrap(), Loss::Trivial);
        let e = loss(Loss::Huber { scale: f64::NAN }).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("loss.scale"));
        assert!(
            e.message.contains("positive scale (in units of sigma)"),
            "{e}"
        );
        assert!(loss(Loss::Cauchy { scale: -2.0 }).is_err());
    }
}
