//! Scaling the measurement noise a constraint block states: the helpers behind
//! [`ConstraintKind::scale_noise`](crate::ConstraintKind::scale_noise).
//!
//! A block is edited in the scenario file's units, as it is written: a noise key is multiplied
//! by the factor, and an absent key whose default is a noise gets the scaled default written
//! in ([`scale_key`]), the default converted to the file's units by [`file_length`] or
//! [`file_angle`] so that, at factor 1, the block builds the same constraint as without the
//! key.
//!
//! ```
//! use armcal_problem::noise::{file_length, scale_key};
//! use armcal_problem::Units;
//! let units = Units::default(); // mm, deg
//! let mut block: toml::Table = toml::from_str("sigma = 0.2\n[simulation]\nmax = 1").unwrap();
//! scale_key(&mut block, "sigma", 2.0, None).unwrap();
//! scale_key(&mut block, "simulation.max", 2.0, None).unwrap();
//! scale_key(&mut block, "simulation.spread", 2.0, Some(file_length(&units, 1e-4))).unwrap();
//! scale_key(&mut block, "other.key", 2.0, Some(1.0)).unwrap(); // no table `other`: nothing
//! assert_eq!(block["sigma"].as_float(), Some(0.4));
//! assert_eq!(block["simulation"]["max"].as_float(), Some(2.0));
//! assert_eq!(block["simulation"]["spread"].as_float(), Some(0.2));
//! assert!(!block.contains_key("other"));
//! let mut bad: toml::Table = toml::from_str("sigma = \"a\"").unwrap();
//! assert_eq!(scale_key(&mut bad, "sigma", 2.0, None).unwrap_err().key.as_deref(), Some("sigma"));
//! ```

use crate::{SpecError, Units};

/// Multiplies the number at `key` of `block` by `factor`.
///
/// `key` is a dotted path of plain keys inside the block (`sigma`,
/// `simulation.alignment.du_max`). When the key is absent, `default` (in the file's units) times
/// `factor` is written in, or nothing when `default` is `None` (a key whose default is not a
/// noise, or follows another key). When a table on the way is absent, nothing is written:
/// adding `[simulation]` to a block would change what it means. An integer is read as a
/// number; the result is always a float. An error names the key (relative to the block)
/// whose value, or whose enclosing value, is of the wrong type.
pub fn scale_key(
    block: &mut toml::Table,
    key: &str,
    factor: f64,
    default: Option<f64>,
) -> Result<(), SpecError> {
    let parts: Vec<&str> = key.split('.').collect();
    let Some((last, tables)) = parts.split_last() else {
        return Ok(());
    };
    let mut table = block;
    for (i, part) in tables.iter().enumerate() {
        match table.get_mut(*part) {
            None => return Ok(()),
            Some(toml::Value::Table(t)) => table = t,
            Some(other) => {
                return Err(SpecError::at(
                    parts[..=i].join("."),
                    format!("invalid type: {}, expected a table", other.type_str()),
                ));
            }
        }
    }
    let value = match table.get(*last) {
        None => match default {
            None => return Ok(()),
            Some(d) => d,
        },
        Some(toml::Value::Float(v)) => *v,
        Some(toml::Value::Integer(v)) => *v as f64,
        Some(other) => {
            return Err(SpecError::at(
                key,
                format!("invalid type: {}, expected a number", other.type_str()),
            ));
        }
    };
    table.insert((*last).to_string(), toml::Value::Float(value * factor));
    Ok(())
}

/// A length `si` (m) in the file's length unit, as a default written into a block: the
/// number `v` nearest `si / metres_per_length` for which [`Units::length_to_si`] gives `si`
/// back exactly, when one within two units in the last place does.
///
/// ```
/// let units = armcal_problem::Units::default(); // mm
/// let v = armcal_problem::noise::file_length(&units, 0.2e-3 / 3.0);
/// assert_eq!(units.length_to_si(v), 0.2e-3 / 3.0);
/// ```
pub fn file_length(units: &Units, si: f64) -> f64 {
    exact_in_file(si, units.metres_per_length())
}

/// An angle `si` (rad) in the file's angle unit, as [`file_length`] does for lengths: the
/// value for which [`Units::angle_to_si`] gives `si` back exactly, when a nearby one does.
///
/// ```
/// let units = armcal_problem::Units::default(); // deg
/// let si = 0.05 * std::f64::consts::PI / 180.0;
/// assert_eq!(units.angle_to_si(armcal_problem::noise::file_angle(&units, si)), si);
/// ```
pub fn file_angle(units: &Units, si: f64) -> f64 {
    exact_in_file(si, units.radians_per_angle())
}

/// The number `v` near `si / per_unit` with `v * per_unit == si`, if one within two ulps is.
fn exact_in_file(si: f64, per_unit: f64) -> f64 {
    let v = si / per_unit;
    if !v.is_finite() || v == 0.0 {
        return v;
    }
    let bits = v.to_bits();
    [0i64, 1, -1, 2, -2]
        .iter()
        .map(|d| f64::from_bits(bits.wrapping_add_signed(*d)))
        .find(|c| c * per_unit == si)
        .unwrap_or(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AngleUnit, LengthUnit};

    #[test]
    fn defaults_convert_back_exactly() {
        let all = [
            (LengthUnit::Mm, AngleUnit::Deg),
            (LengthUnit::M, AngleUnit::Rad),
            (LengthUnit::Mm, AngleUnit::Rad),
            (LengthUnit::M, AngleUnit::Deg),
        ];
        let lengths = [1e-4, 3e-4, 0.2e-3 / 3.0, 5e-3, 0.0164e-3, 1.0 / 3.0];
        let angles = [
            0.05 * std::f64::consts::PI / 180.0,
            80.0 * std::f64::consts::PI / 180.0,
            0.1,
        ];
        for (length, angle) in all {
            let units = Units { length, angle };
            for si in lengths {
                assert_eq!(units.length_to_si(file_length(&units, si)), si, "{units:?}");
            }
            for si in angles {
                assert_eq!(units.angle_to_si(file_angle(&units, si)), si, "{units:?}");
            }
        }
    }

    #[test]
    fn nested_keys_and_wrong_types() {
        let mut block: toml::Table =
            toml::from_str("simulation = 3\n[a]\nb = { c = 2 }\n").unwrap();
        scale_key(&mut block, "a.b.c", 3.0, None).unwrap();
        assert_eq!(block["a"]["b"]["c"].as_float(), Some(6.0));
        let e = scale_key(&mut block, "simulation.x", 2.0, None).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("simulation"));
        // Factor 1 keeps the number (an integer becomes the same float).
        let mut block: toml::Table = toml::from_str("sigma = 7").unwrap();
        scale_key(&mut block, "sigma", 1.0, Some(1.0)).unwrap();
        assert_eq!(block["sigma"].as_float(), Some(7.0));
    }
}
