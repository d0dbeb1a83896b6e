//! The units a scenario file is written in. Everything inside armcal is SI (m, rad).

use armcal_kinematics::{Chain, JointKind};
use serde::{Deserialize, Serialize};

/// A length unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LengthUnit {
    /// Millimetres.
    #[default]
    Mm,
    /// Metres.
    M,
}

/// An angle unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum AngleUnit {
    /// Degrees.
    #[default]
    Deg,
    /// Radians.
    Rad,
}

/// The units of a scenario file.
///
/// ```
/// use armcal_problem::{AngleUnit, LengthUnit, Units};
/// let u = Units { length: LengthUnit::Mm, angle: AngleUnit::Deg };
/// assert_eq!(u.length_to_si(1200.0), 1.2);
/// assert!((u.angle_to_si(180.0) - std::f64::consts::PI).abs() < 1e-15);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Units {
    /// The length unit (`"mm"` or `"m"`).
    pub length: LengthUnit,
    /// The angle unit (`"deg"` or `"rad"`).
    pub angle: AngleUnit,
}

impl Units {
    /// Metres per file length unit.
    pub fn metres_per_length(&self) -> f64 {
        match self.length {
            LengthUnit::Mm => 1e-3,
            LengthUnit::M => 1.0,
        }
    }

    /// Radians per file angle unit.
    pub fn radians_per_angle(&self) -> f64 {
        match self.angle {
            AngleUnit::Deg => std::f64::consts::PI / 180.0,
            AngleUnit::Rad => 1.0,
        }
    }

    /// A file length in metres.
    pub fn length_to_si(&self, v: f64) -> f64 {
        v * self.metres_per_length()
    }

    /// Metres in the file's length unit.
    pub fn length_from_si(&self, v: f64) -> f64 {
        v / self.metres_per_length()
    }

    /// A file angle in radians.
    pub fn angle_to_si(&self, v: f64) -> f64 {
        v * self.radians_per_angle()
    }

    /// Radians in the file's angle unit.
    pub fn angle_from_si(&self, v: f64) -> f64 {
        v / self.radians_per_angle()
    }

    /// A value of joint `j` (0-based among the joints) of `chain`, written in the file's
    /// units, in SI: an angle for a revolute joint, a length for a prismatic one.
    ///
    /// ```
    /// use armcal_problem::Units;
    /// let chain = armcal_kinematics::testing::reinovo_table1();
    /// let u = Units::default(); // mm, deg
    /// assert!((u.joint_to_si(&chain, 0, 90.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    /// ```
    pub fn joint_to_si(&self, chain: &Chain, j: usize, v: f64) -> f64 {
        let prismatic = chain
            .links
            .iter()
            .filter(|l| l.is_joint())
            .nth(j)
            .is_some_and(|l| l.joint == JointKind::Prismatic);
        if prismatic {
            self.length_to_si(v)
        } else {
            self.angle_to_si(v)
        }
    }

    /// The length unit's name as written in files (`mm`, `m`).
    pub fn length_name(&self) -> &'static str {
        match self.length {
            LengthUnit::Mm => "mm",
            LengthUnit::M => "m",
        }
    }

    /// The angle unit's name as written in files (`deg`, `rad`).
    pub fn angle_name(&self) -> &'static str {
        match self.angle {
            AngleUnit::Deg => "deg",
            AngleUnit::Rad => "rad",
        }
    }
}
