//! The `[[constraints]] type = "optical_axis"` block.

use serde::Deserialize;

use armcal_problem::{BuildContext, SpecError, Units, check};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSpec {
    /// The camera frame; its z axis is the optical axis.
    pub camera: String,
    /// The feature-point frame (its origin is the point).
    pub point: String,
    /// One standard deviation of the point's offset across the axis, per axis (length unit).
    #[serde(default)]
    pub sigma: Option<f64>,
    /// Robust loss for least-squares solvers, in units of sigma.
    #[serde(default)]
    pub loss: armcal_problem::Loss,
    /// How to simulate the data collection of section 4.1.
    #[serde(default)]
    pub simulation: Option<RawSimulation>,
}

/// The default `sigma`: 0.1 mm, about the alignment error of the paper's camera.
pub const DEFAULT_SIGMA_M: f64 = 1e-4;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSimulation {
    /// `[L_min, L_max]`, distance of the feature point from the camera (length unit).
    distance: [f64; 2],
    /// `[α_min, α_max]`, angle between the optical axis and the target plate (angle unit).
    #[serde(default = "default_plate_angle")]
    plate_angle: [f64; 2],
    /// Alignment error of the feature point across the axis.
    #[serde(default)]
    alignment: RawAlignment,
    /// Sampling box of the camera robot's joints (angle unit); its joint limits by default.
    #[serde(default)]
    camera_robot_joints: Option<Vec<[f64; 2]>>,
    /// IK restarts per feature point.
    #[serde(default = "default_restarts")]
    ik_restarts: usize,
    /// Random plate orientations tried per feature point before the pose is rejected.
    #[serde(default = "default_orientation_tries")]
    orientation_tries: usize,
    /// Gross alignment failures mixed into the data (robustness studies).
    #[serde(default)]
    outliers: Option<RawOutliers>,
}

/// `outliers = { fraction = 0.1, offset = 20, seed = 0 }`: each stop, with probability
/// `fraction`, is an alignment failure `offset` (length unit) from the axis in a random
/// direction.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawOutliers {
    fraction: f64,
    offset: f64,
    #[serde(default)]
    seed: u64,
}

fn default_plate_angle() -> [f64; 2] {
    [90.0, 90.0]
}
fn default_restarts() -> usize {
    4
}
fn default_orientation_tries() -> usize {
    3
}

#[derive(Debug, Deserialize, Default)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub(crate) enum RawAlignment {
    /// The point is exactly on the axis.
    #[default]
    None,
    /// Gaussian across the axis, per axis `sigma` (length unit), optionally truncated at a
    /// radius `max`.
    Gaussian { sigma: f64, max: Option<f64> },
    /// The paper's eqs. (17–18): alignment stops when the pixel difference is below
    /// `(du_max, dv_max)`; at depth z₁ that is `x₁max = du_max·z₁/kx`, `y₁max = dv_max·z₁/ky`.
    /// The error is Gaussian per axis with σ = max/3, truncated at the max.
    Pixel {
        du_max: f64,
        dv_max: f64,
        kx: f64,
        ky: f64,
    },
}

/// Alignment error of the feature point across the optical axis (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AlignmentNoise {
    /// Exactly on the axis.
    None,
    /// Gaussian per axis with standard deviation `sigma_m`, optionally truncated at radius
    /// `max_m`.
    Gaussian { sigma_m: f64, max_m: Option<f64> },
    /// Eqs. (17–18): per-axis bounds proportional to the depth.
    Pixel {
        du_max: f64,
        dv_max: f64,
        kx: f64,
        ky: f64,
    },
}

impl AlignmentNoise {
    /// The maximum alignment error `e_cmax` of eq. (18) at depth `z1_m`, if bounded.
    pub fn max_error(&self, z1_m: f64) -> Option<f64> {
        match *self {
            AlignmentNoise::None => Some(0.0),
            AlignmentNoise::Gaussian { max_m, .. } => max_m,
            AlignmentNoise::Pixel {
                du_max,
                dv_max,
                kx,
                ky,
            } => Some(((du_max * z1_m / kx).powi(2) + (dv_max * z1_m / ky).powi(2)).sqrt()),
        }
    }
}

/// Gross alignment failures: with probability `fraction` a stop's feature point is `offset_m`
/// from the axis (in a uniformly random direction across it) instead of within the alignment
/// noise — an operator who stopped on the wrong blob, a mis-detected feature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outliers {
    /// The probability that a stop is an outlier, in [0, 1].
    pub fraction: f64,
    /// Its distance from the axis (m).
    pub offset_m: f64,
    /// The seed of the outliers' own random stream (with the block and first line id): which
    /// stops fail and in which direction, the same for every simulation seed, so that a
    /// scenario with outliers differs from the one without only at those stops.
    pub seed: u64,
}

/// How to simulate the paper's data collection (section 4.1), in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationSettings {
    /// `[L_min, L_max]` (m).
    pub distance: [f64; 2],
    /// `[α_min, α_max]` (rad): 90° is a plate facing the camera squarely.
    pub plate_angle: [f64; 2],
    /// Alignment error across the axis.
    pub alignment: AlignmentNoise,
    /// Sampling box of the camera robot's joints (rad); its joint limits if `None`.
    pub camera_robot_joints: Option<Vec<[f64; 2]>>,
    /// IK restarts per feature point.
    pub ik_restarts: usize,
    /// Plate orientations tried per feature point.
    pub orientation_tries: usize,
    /// Gross alignment failures mixed in, if any.
    pub outliers: Option<Outliers>,
}

impl RawSimulation {
    pub(crate) fn resolve(&self, units: &Units) -> Result<SimulationSettings, SpecError> {
        let [l0, l1] =
            check::positive_interval("simulation.distance", self.distance, ["L_min", "L_max"])?;
        let [a0, a1] = self.plate_angle;
        let (a0, a1) = (units.angle_to_si(a0), units.angle_to_si(a1));
        if !(a0.is_finite() && a1.is_finite() && a0 > 0.0 && a1 >= a0 && a1 < std::f64::consts::PI)
        {
            return Err(SpecError::at(
                "simulation.plate_angle",
                "expected [α_min, α_max] with 0 < α_min <= α_max < 180°".to_string(),
            ));
        }
        let alignment = match self.alignment {
            RawAlignment::None => AlignmentNoise::None,
            RawAlignment::Gaussian { sigma, max } => {
                if !(sigma.is_finite() && sigma >= 0.0)
                    || max.is_some_and(|m| !(m.is_finite() && m > 0.0))
                {
                    return Err(SpecError::at(
                        "simulation.alignment",
                        "expected sigma >= 0 and max > 0",
                    ));
                }
                AlignmentNoise::Gaussian {
                    sigma_m: units.length_to_si(sigma),
                    max_m: max.map(|m| units.length_to_si(m)),
                }
            }
            RawAlignment::Pixel {
                du_max,
                dv_max,
                kx,
                ky,
            } => {
                let ok = [du_max, dv_max].iter().all(|v| v.is_finite() && *v >= 0.0)
                    && [kx, ky].iter().all(|v| v.is_finite() && *v > 0.0);
                if !ok {
                    return Err(SpecError::at(
                        "simulation.alignment",
                        "expected du_max, dv_max >= 0 (pixels) and kx, ky > 0 (pixels)",
                    ));
                }
                AlignmentNoise::Pixel {
                    du_max,
                    dv_max,
                    kx,
                    ky,
                }
            }
        };
        Ok(SimulationSettings {
            distance: [units.length_to_si(l0), units.length_to_si(l1)],
            plate_angle: [a0, a1],
            alignment,
            camera_robot_joints: self.camera_robot_joints.as_ref().map(|r| {
                r.iter()
                    .map(|[lo, hi]| [units.angle_to_si(*lo), units.angle_to_si(*hi)])
                    .collect()
            }),
            ik_restarts: self.ik_restarts,
            orientation_tries: self.orientation_tries.max(1),
            outliers: match &self.outliers {
                None => None,
                Some(o) => {
                    let valid = (0.0..=1.0).contains(&o.fraction) && o.offset > 0.0;
                    if !(valid && o.offset.is_finite()) {
                        return Err(SpecError::at(
                            "simulation.outliers",
                            "expected fraction in [0, 1] and offset > 0 (length unit)",
                        ));
                    }
                    Some(Outliers {
                        fraction: o.fraction,
                        offset_m: units.length_to_si(o.offset),
                        seed: o.seed,
                    })
                }
            },
        })
    }
}

/// [`ConstraintKind::scale_noise`](armcal_problem::ConstraintKind::scale_noise) for an
/// `optical_axis` block: `sigma` (default [`DEFAULT_SIGMA_M`] written in) and the alignment
/// error of `[constraints.simulation]`: `du_max` and `dv_max` of the `pixel` model (the
/// error's bounds and σ = bound/3 scale with them; `kx`, `ky` are the camera's), `sigma` and
/// `max` of the `gaussian` model; `none` stays exact.
pub(crate) fn scale_noise(
    spec: &toml::Table,
    factor: f64,
    units: &Units,
) -> Result<toml::Table, SpecError> {
    use armcal_problem::noise::{file_length, scale_key};
    let mut spec = spec.clone();
    scale_key(
        &mut spec,
        "sigma",
        factor,
        Some(file_length(units, DEFAULT_SIGMA_M)),
    )?;
    let model = spec
        .get("simulation")
        .and_then(|s| s.as_table())
        .and_then(|s| s.get("alignment"))
        .map(|a| {
            a.as_table()
                .and_then(|a| a.get("model"))
                .and_then(|m| m.as_str())
                .map(str::to_string)
                .ok_or_else(|| {
                    SpecError::at(
                        "simulation.alignment",
                        "expected a table with `model` = \"none\", \"gaussian\" or \"pixel\"",
                    )
                })
        })
        .transpose()?;
    let keys: &[&str] = match model.as_deref() {
        None | Some("none") => &[],
        Some("gaussian") => &["sigma", "max"],
        Some("pixel") => &["du_max", "dv_max"],
        Some(other) => {
            return Err(SpecError::at(
                "simulation.alignment.model",
                format!("unknown variant `{other}`, expected one of `none`, `gaussian`, `pixel`"),
            ));
        }
    };
    for key in keys {
        scale_key(
            &mut spec,
            &format!("simulation.alignment.{key}"),
            factor,
            None,
        )?;
    }
    Ok(spec)
}

pub(crate) fn parse(
    spec: &toml::Table,
    ctx: &BuildContext<'_>,
) -> Result<(RawSpec, Option<SimulationSettings>), SpecError> {
    let raw: RawSpec = armcal_problem::parse_spec(spec)?;
    let sim = raw
        .simulation
        .as_ref()
        .map(|s| s.resolve(&ctx.units))
        .transpose()?;
    Ok((raw, sim))
}
