//! The `[[constraints]] type = "laser_line"` block.
//!
//! Every key is documented in `docs/constraints/laser_line.md`; a bad value is a
//! [`SpecError`] naming its key (`simulation.tilt`), an unknown key is rejected by serde with
//! its path.

use serde::Deserialize;

use armcal_problem::{BuildContext, Loss, SpecError, Units, check};

/// The default `sigma` (m): the paper's section 7 quotes a laser spot smaller than 0.2 mm at
/// 0.5 m and sets it against the camera's 0.087 mm detection error, which armcal's optical
/// axis treats as a bound with σ = bound/3 (the pixel model of eqs. 17–18). Taking the spot
/// size as the same kind of bound gives σ = 0.2 mm / 3 per detector axis.
pub const DEFAULT_SIGMA_M: f64 = 0.2e-3 / 3.0;

/// The default half-size of the detector (m): a 10 mm × 10 mm duo-lateral PSD.
pub const DEFAULT_HALF_SIZE_M: f64 = 5e-3;

/// The default largest angle between the beam and the detector normal that `check` accepts at
/// the nominal values (rad): 80°, far beyond the tilts used in practice, so that nominal errors
/// of several degrees do not reject good data, yet short of grazing incidence, where
/// `1/cos` amplifies every error (a spot stretched 5.8-fold).
pub const DEFAULT_MAX_INCIDENCE_RAD: f64 = 80.0 * std::f64::consts::PI / 180.0;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSpec {
    /// The laser frame: its z axis is the beam, its origin a point on the beam.
    pub laser: String,
    /// The detector frame: its x-y plane is the PSD surface, its origin the PSD centre.
    pub detector: String,
    /// One standard deviation of each offset reading (length unit).
    #[serde(default)]
    pub sigma: Option<f64>,
    /// Robust loss for least-squares solvers, in units of sigma.
    #[serde(default)]
    pub loss: Loss,
    /// Half the side of the square sensitive area (length unit).
    #[serde(default)]
    pub half_size: Option<f64>,
    /// Largest angle between beam and detector normal accepted by `check` (angle unit).
    #[serde(default)]
    pub max_incidence: Option<f64>,
    /// How to simulate the data collection.
    #[serde(default)]
    pub simulation: Option<RawSimulation>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSimulation {
    /// `[L_min, L_max]`: distance along the beam from the laser origin to the hit (length).
    distance: [f64; 2],
    /// `[τ_min, τ_max]`: angle between the beam and the detector normal (angle unit).
    #[serde(default = "default_tilt")]
    tilt: [f64; 2],
    /// The true hit is drawn uniformly in `[−offset, offset]²` of the detector (length).
    #[serde(default)]
    offset: Option<f64>,
    /// Standard deviation of the spot-centre reading per axis (length); `sigma` by default.
    #[serde(default)]
    spot_noise: Option<f64>,
    /// Sampling box of the laser robot's joints (angle unit); its joint limits by default.
    #[serde(default)]
    laser_robot_joints: Option<Vec<[f64; 2]>>,
    /// IK restarts per detector pose.
    #[serde(default = "default_restarts")]
    ik_restarts: usize,
    /// Detector poses (orientation, offset) tried per beam point before the laser pose is
    /// rejected.
    #[serde(default = "default_orientation_tries")]
    orientation_tries: usize,
}

/// The paper's plate angles of section 6.2, α ∈ [45°, 135°], are tilts |α − 90°| ≤ 45°.
fn default_tilt() -> [f64; 2] {
    [0.0, 45.0]
}
fn default_restarts() -> usize {
    4
}
fn default_orientation_tries() -> usize {
    3
}

/// How to simulate the data collection, in SI units (see `docs/constraints/laser_line.md`).
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationSettings {
    /// `[L_min, L_max]` (m) along the beam from the laser origin.
    pub distance: [f64; 2],
    /// `[τ_min, τ_max]` (rad) between the beam and the detector normal.
    pub tilt: [f64; 2],
    /// Half-width of the square in which the true hit is drawn (m).
    pub offset: f64,
    /// Standard deviation of the reading per axis (m).
    pub spot_noise: f64,
    /// Sampling box of the laser robot's joints (rad); its joint limits if `None`.
    pub laser_robot_joints: Option<Vec<[f64; 2]>>,
    /// IK restarts per detector pose.
    pub ik_restarts: usize,
    /// Detector poses tried per beam point.
    pub orientation_tries: usize,
}

/// The constraint's settings in SI units.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Parsed {
    pub laser: String,
    pub detector: String,
    pub sigma: f64,
    pub loss: Loss,
    pub half_size: f64,
    pub max_incidence: f64,
    pub simulation: Option<SimulationSettings>,
}

/// `v` (positive) in SI, `default` if absent.
fn positive(key: &str, v: Option<f64>, default: f64, to_si: f64) -> Result<f64, SpecError> {
    match v {
        None => Ok(default),
        Some(x) => Ok(check::positive(key, x, "number")? * to_si),
    }
}

impl RawSimulation {
    fn resolve(
        &self,
        units: &Units,
        sigma: f64,
        half_size: f64,
        max_incidence: f64,
    ) -> Result<SimulationSettings, SpecError> {
        let (m, rad) = (units.metres_per_length(), units.radians_per_angle());
        let [l0, l1] =
            check::positive_interval("simulation.distance", self.distance, ["L_min", "L_max"])?;
        let [t0, t1] = self.tilt.map(|t| t * rad);
        if !(t0.is_finite() && t1.is_finite() && t0 >= 0.0 && t1 >= t0 && t1 <= max_incidence) {
            return Err(SpecError::at(
                "simulation.tilt",
                format!(
                    "expected [τ_min, τ_max] with 0 <= τ_min <= τ_max <= max_incidence ({} in the \
                     angle unit), got [{}, {}]",
                    max_incidence / rad,
                    self.tilt[0],
                    self.tilt[1]
                ),
            ));
        }
        let offset = match self.offset {
            None => 0.5 * half_size,
            Some(o) if o.is_finite() && o >= 0.0 && o * m <= half_size => o * m,
            Some(o) => {
                return Err(SpecError::at(
                    "simulation.offset",
                    format!(
                        "expected 0 <= offset <= half_size ({}), got {o}",
                        half_size / m
                    ),
                ));
            }
        };
        let spot_noise = match self.spot_noise {
            None => sigma,
            Some(s) if s.is_finite() && s >= 0.0 => s * m,
            Some(s) => {
                return Err(SpecError::at(
                    "simulation.spot_noise",
                    format!("expected a length >= 0, got {s}"),
                ));
            }
        };
        if self.orientation_tries == 0 {
            return Err(SpecError::at(
                "simulation.orientation_tries",
                "expected at least 1 detector pose per beam point",
            ));
        }
        Ok(SimulationSettings {
            distance: [l0 * m, l1 * m],
            tilt: [t0, t1],
            offset,
            spot_noise,
            laser_robot_joints: self
                .laser_robot_joints
                .as_ref()
                .map(|r| r.iter().map(|b| b.map(|x| x * rad)).collect()),
            ik_restarts: self.ik_restarts,
            orientation_tries: self.orientation_tries,
        })
    }
}

/// [`ConstraintKind::scale_noise`](armcal_problem::ConstraintKind::scale_noise) for a
/// `laser_line` block: `sigma` (default [`DEFAULT_SIGMA_M`] written in) and
/// `simulation.spot_noise` (when absent it is `sigma`, scaled with it).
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
    scale_key(&mut spec, "simulation.spot_noise", factor, None)?;
    Ok(spec)
}

/// Parses and validates a block; frame names are resolved by the caller.
pub(crate) fn parse(spec: &toml::Table, ctx: &BuildContext<'_>) -> Result<Parsed, SpecError> {
    let raw: RawSpec = armcal_problem::parse_spec(spec)?;
    let units = &ctx.units;
    let sigma = positive(
        "sigma",
        raw.sigma,
        DEFAULT_SIGMA_M,
        units.metres_per_length(),
    )?;
    check::loss(raw.loss)?;
    let half_size = positive(
        "half_size",
        raw.half_size,
        DEFAULT_HALF_SIZE_M,
        units.metres_per_length(),
    )?;
    let max_incidence = positive(
        "max_incidence",
        raw.max_incidence,
        DEFAULT_MAX_INCIDENCE_RAD,
        units.radians_per_angle(),
    )?;
    if max_incidence >= std::f64::consts::FRAC_PI_2 {
        return Err(SpecError::at(
            "max_incidence",
            format!(
                "expected an angle below 90° (a beam parallel to the detector plane has no hit), \
                 got {}",
                raw.max_incidence.unwrap_or_default()
            ),
        ));
    }
    let simulation = raw
        .simulation
        .as_ref()
        .map(|s| s.resolve(units, sigma, half_size, max_incidence))
        .transpose()?;
    Ok(Parsed {
        laser: raw.laser,
        detector: raw.detector,
        sigma,
        loss: raw.loss,
        half_size,
        max_incidence,
        simulation,
    })
}
