//! A measured rigid transform as a residual: the building block of the pose-loop constraints
//! (AX = XB, AX = YB, AXB = YCZ), which differ in what the data fix and which closed forms
//! apply, not in how a camera-measured pose is compared with the graph's prediction.
//!
//! - [`PoseSpec`]: the keys such a constraint block shares (`camera`, `target`, `measured`,
//!   `sigma_rotation`, `sigma_position`, `loss`, and a plugin's own `simulation` table),
//!   resolved by [`PoseSpec::frames`] and [`PoseSpec::weighting`] ([`PoseWeighting`]);
//! - [`MeasuredPose`]: the camera → target relation of one constraint, with the row's
//!   measured pose decoded ([`MeasuredPose::measured`]), its residual, analytic linearization
//!   and mismatch;
//! - the free functions [`pose_columns`], [`decode`], [`encode`], [`residual`] and
//!   [`linearize`] underneath.

use armcal_geometry::{Iso3, Vector6, pose, se3};
use armcal_graph::{FrameId, GraphError, Sample, Values};
use nalgebra::DMatrix;
use serde::Deserialize;

use crate::{
    Column, DataError, Dataset, Linearization, Loss, Quantity, Row, SpecError, System, Units,
    Weighting, check,
};

/// The prefix of a camera-measured pose's columns: `camera.x … camera.qz` hold
/// `camera_from_target`.
pub const CAMERA_PREFIX: &str = "camera";

/// The default `sigma_rotation`: 0.05°, the rotation error of a PnP pose of a checkerboard at
/// 0.3–0.6 m (corner noise of about 0.1 px).
pub const DEFAULT_SIGMA_ROTATION_RAD: f64 = 0.05 * std::f64::consts::PI / 180.0;

/// The default `sigma_position`: 0.3 mm, the same pose's position error (depth-dominated).
pub const DEFAULT_SIGMA_POSITION_M: f64 = 3e-4;

/// The components of a measured pose's columns, in order: position (m), then a Hamilton
/// quaternion `w, x, y, z`.
pub const POSE_COMPONENTS: [&str; 7] = ["x", "y", "z", "qw", "qx", "qy", "qz"];

/// Largest accepted `|‖q‖ − 1|` of a measured quaternion: a logged pose is normalised to far
/// better than this, so anything worse is a wrong column, not rounding.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Which way round a block's measured pose is written in its `camera.*` columns: the
/// `measured` key (`camera_from_target`, the default, or `target_from_camera`).
///
/// Residuals, mismatches and closed forms all work on `camera_from_target`; a
/// `target_from_camera` row is inverted as it is read ([`MeasuredPose::measured`]) and written
/// inverted by a simulation ([`MeasuredPose::record`]), so a cell gives the same answer
/// whichever way its poses were logged.
///
/// ```
/// use armcal_problem::measured_pose::MeasuredDirection;
/// let d: MeasuredDirection = serde::Deserialize::deserialize(
///     toml::Value::String("target_from_camera".into()),
/// )
/// .unwrap();
/// assert_eq!(d, MeasuredDirection::TargetFromCamera);
/// assert_eq!(d.name(), "target_from_camera");
/// assert_eq!(MeasuredDirection::default(), MeasuredDirection::CameraFromTarget);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeasuredDirection {
    /// The target's pose in the camera: what a PnP solve (OpenCV's `rvec, tvec`) returns.
    #[default]
    CameraFromTarget,
    /// The camera's pose in the target's frame.
    TargetFromCamera,
}

impl MeasuredDirection {
    /// The key's value: `camera_from_target` or `target_from_camera`.
    pub fn name(self) -> &'static str {
        match self {
            MeasuredDirection::CameraFromTarget => "camera_from_target",
            MeasuredDirection::TargetFromCamera => "target_from_camera",
        }
    }

    /// The pose as written in the columns, from `camera_from_target` (an involution: the same
    /// map reads a written pose back).
    pub fn apply(self, camera_from_target: &Iso3) -> Iso3 {
        match self {
            MeasuredDirection::CameraFromTarget => *camera_from_target,
            MeasuredDirection::TargetFromCamera => camera_from_target.inverse(),
        }
    }
}

/// The seven columns `<prefix>.x … <prefix>.qz` of a measured pose.
pub fn pose_columns(prefix: &str) -> Vec<Column> {
    POSE_COMPONENTS
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let quantity = if i < 3 {
                Quantity::Length
            } else {
                Quantity::Unitless
            };
            Column::new(format!("{prefix}.{c}"), quantity)
        })
        .collect()
}

/// A pose from its seven column values (`x, y, z` in metres, `qw, qx, qy, qz`), normalising
/// the quaternion; a quaternion whose norm is off by more than
/// [`QUATERNION_NORM_TOLERANCE`] is an error naming it.
///
/// ```
/// let t = armcal_problem::measured_pose::decode(&[0.1, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]).unwrap();
/// assert_eq!(t.translation.vector.x, 0.1);
/// assert!(armcal_problem::measured_pose::decode(&[0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0]).is_err());
/// ```
pub fn decode(values: &[f64]) -> Result<Iso3, String> {
    let [x, y, z, w, qx, qy, qz] = <[f64; 7]>::try_from(values)
        .map_err(|_| format!("expected 7 pose values, got {}", values.len()))?;
    let norm = (w * w + qx * qx + qy * qy + qz * qz).sqrt();
    if !norm.is_finite() || (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(format!(
            "the quaternion (qw, qx, qy, qz) = ({w}, {qx}, {qy}, {qz}) has norm {norm}, expected 1 \
             (Hamilton order, w first)"
        ));
    }
    pose::from_xyz_quat_wxyz([x, y, z], [w, qx, qy, qz]).map_err(|e| e.to_string())
}

/// The seven column values of a pose (the quaternion with `qw ≥ 0`).
pub fn encode(t: &Iso3) -> [f64; 7] {
    let p = t.translation.vector;
    let mut q = t.rotation.into_inner().coords; // (x, y, z, w)
    if q.w < 0.0 {
        q = -q;
    }
    [p.x, p.y, p.z, q.w, q.x, q.y, q.z]
}

/// `r = Log(measured⁻¹ · from_from_to)` in tangent order `[θ; ρ]`, with the rotation rows
/// scaled by `rotation_scale` (metres per radian: `σ_position / σ_rotation`, so that one
/// weighting σ serves all six rows), and its Jacobians through the graph.
///
/// With right perturbations the predicted transform moves as `T·Exp(M·ε)`, so
/// `∂r/∂ε = S·J_r⁻¹(r)·M` with `S = diag(rotation_scale·I₃, I₃)`.
#[allow(clippy::too_many_arguments)]
pub fn linearize(
    system: &System,
    values: &Values,
    sample: &Sample,
    from: FrameId,
    to: FrameId,
    measured: &Iso3,
    rotation_scale: f64,
    kinematics: bool,
) -> Result<Linearization, GraphError> {
    let path = system
        .graph
        .transform_jacobian(from, to, values, sample, kinematics)?;
    let r = se3::log(&(measured.inverse() * path.transform));
    let mut d = se3::right_jacobian_inverse(&r);
    for i in 0..3 {
        for j in 0..6 {
            d[(i, j)] *= rotation_scale;
        }
    }
    let d = DMatrix::from_column_slice(6, 6, d.as_slice());
    Ok(Linearization::through(
        scaled(&r, rotation_scale).as_slice().to_vec(),
        &d,
        &path,
    ))
}

/// The residual of [`linearize`] alone, written to `out` (6 entries).
#[allow(clippy::too_many_arguments)]
pub fn residual(
    system: &System,
    values: &Values,
    sample: &Sample,
    from: FrameId,
    to: FrameId,
    measured: &Iso3,
    rotation_scale: f64,
    out: &mut [f64],
) -> Result<(), GraphError> {
    let predicted = system.graph.transform(from, to, values, sample)?;
    let r = scaled(&se3::log(&(measured.inverse() * predicted)), rotation_scale);
    out[..6].copy_from_slice(r.as_slice());
    Ok(())
}

/// The keys of a `[[constraints]]` block whose rows are camera-measured poses of a target;
/// `S` is the plugin's own `[constraints.simulation]` table. Deserialise it with
/// [`parse_spec`](crate::parse_spec): unknown keys are refused with their path.
///
/// ```
/// use armcal_problem::measured_pose::PoseSpec;
/// #[derive(Debug, serde::Deserialize)]
/// #[serde(deny_unknown_fields)]
/// struct Simulation { distance: [f64; 2] }
/// let table: toml::Table = toml::from_str(
///     "camera = \"camera\"\ntarget = \"target\"\n[simulation]\ndistance = [300, 600]",
/// )
/// .unwrap();
/// let spec: PoseSpec<Simulation> = armcal_problem::parse_spec(&table).unwrap();
/// assert!(spec.sigma_rotation.is_none()); // PoseSpec::weighting gives the default, 0.05°
/// assert_eq!(spec.simulation.unwrap().distance, [300.0, 600.0]);
/// let table: toml::Table = toml::from_str("camera = \"c\"\ntarget = \"t\"\nsigma = 1").unwrap();
/// let err = armcal_problem::parse_spec::<PoseSpec<Simulation>>(&table).unwrap_err();
/// assert_eq!(err.key.as_deref(), Some("sigma"));
/// ```
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec<S> {
    /// The frame that measures (the camera).
    pub camera: String,
    /// The frame it measures (the target, e.g. a checkerboard; its z axis the plate normal).
    pub target: String,
    /// Which way round the `camera.*` columns hold the measured pose.
    #[serde(default)]
    pub measured: MeasuredDirection,
    /// The robot that moves between stops, where the camera and the target both ride on
    /// robots (a constraint's own default otherwise; one whose robots all move refuses it).
    #[serde(default)]
    pub moving_robot: Option<String>,
    /// σ of each measured rotation coordinate (angle unit).
    #[serde(default)]
    pub sigma_rotation: Option<f64>,
    /// σ of each measured position coordinate (length unit).
    #[serde(default)]
    pub sigma_position: Option<f64>,
    /// The robust loss of each row's whitened 6-vector for least-squares solvers (scale in
    /// units of σ).
    #[serde(default)]
    pub loss: Loss,
    /// `[constraints.simulation]`: how to simulate the data collection.
    pub simulation: Option<S>,
}

impl<S> PoseSpec<S> {
    /// The camera and the target frames; an unknown name is an error at its key.
    pub fn frames(&self, system: &System) -> Result<(FrameId, FrameId), SpecError> {
        let frame = |key: &str, name: &str| {
            system
                .graph
                .frame(name)
                .map_err(|e| SpecError::at(key, e.to_string()))
        };
        Ok((
            frame("camera", &self.camera)?,
            frame("target", &self.target)?,
        ))
    }

    /// The weighting keys in SI: [`DEFAULT_SIGMA_ROTATION_RAD`] and
    /// [`DEFAULT_SIGMA_POSITION_M`] where absent, each given σ positive, the loss scale
    /// positive.
    pub fn weighting(&self, units: &Units) -> Result<PoseWeighting, SpecError> {
        let sigma_rotation = match self.sigma_rotation {
            None => DEFAULT_SIGMA_ROTATION_RAD,
            Some(v) => units.angle_to_si(check::positive("sigma_rotation", v, "angle")?),
        };
        let sigma_position = match self.sigma_position {
            None => DEFAULT_SIGMA_POSITION_M,
            Some(v) => units.length_to_si(check::positive("sigma_position", v, "length")?),
        };
        Ok(PoseWeighting {
            sigma_rotation,
            sigma_position,
            loss: check::loss(self.loss)?,
        })
    }
}

/// The weighting keys of a pose block scaled for
/// [`ConstraintKind::scale_noise`](crate::ConstraintKind::scale_noise): `sigma_rotation` and
/// `sigma_position` multiplied by `factor`, written in as `factor` times
/// [`DEFAULT_SIGMA_ROTATION_RAD`] and [`DEFAULT_SIGMA_POSITION_M`] (in the file's `units`)
/// where absent. The simulation's own noise keys are the plugin's (for a PnP camera,
/// `armcal_sim::viewpoint::PnpKeys::scale_noise`).
///
/// ```
/// use armcal_problem::measured_pose::scale_weighting;
/// let units = armcal_problem::Units::default(); // mm, deg
/// let mut block: toml::Table = toml::from_str("camera = \"c\"\nsigma_position = 0.3").unwrap();
/// scale_weighting(&mut block, 2.0, &units).unwrap();
/// assert_eq!(block["sigma_position"].as_float(), Some(0.6));
/// assert!((block["sigma_rotation"].as_float().unwrap() - 0.1).abs() < 1e-15); // 2 × 0.05°
/// ```
pub fn scale_weighting(
    block: &mut toml::Table,
    factor: f64,
    units: &Units,
) -> Result<(), SpecError> {
    use crate::noise::{file_angle, file_length, scale_key};
    scale_key(
        block,
        "sigma_rotation",
        factor,
        Some(file_angle(units, DEFAULT_SIGMA_ROTATION_RAD)),
    )?;
    scale_key(
        block,
        "sigma_position",
        factor,
        Some(file_length(units, DEFAULT_SIGMA_POSITION_M)),
    )
}

/// How a camera-measured pose is weighed, in SI units.
///
/// ```
/// use armcal_problem::{Loss, Weighting, measured_pose::PoseWeighting};
/// let w = PoseWeighting { sigma_rotation: 1e-3, sigma_position: 3e-4, loss: Loss::Trivial };
/// assert!((w.rotation_scale() - 0.3).abs() < 1e-15);
/// assert_eq!(Weighting::from(w).sigma, 3e-4);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseWeighting {
    /// One standard deviation of each measured rotation coordinate (rad).
    pub sigma_rotation: f64,
    /// One standard deviation of each measured position coordinate (m).
    pub sigma_position: f64,
    /// The robust loss of each row's whitened residual.
    pub loss: Loss,
}

impl PoseWeighting {
    /// Metres per radian between the rotation and the position rows:
    /// `σ_position/σ_rotation`, so that one σ = σ_position whitens all six.
    pub fn rotation_scale(&self) -> f64 {
        self.sigma_position / self.sigma_rotation
    }
}

impl From<PoseWeighting> for Weighting {
    /// σ = σ_position for all six rows (the rotation rows are scaled by
    /// [`PoseWeighting::rotation_scale`]), and the loss.
    fn from(w: PoseWeighting) -> Self {
        Weighting {
            sigma: w.sigma_position,
            loss: w.loss,
        }
    }
}

/// A camera frame that measures the pose `camera_from_target` of a target frame: each row's
/// columns `camera.x … camera.qz` ([`CAMERA_PREFIX`]) hold the measurement (as
/// `camera_from_target`, or inverted: [`MeasuredDirection`]), compared with the graph's
/// prediction as `r = Log(measured⁻¹·camera_from_target)` (rotation rows scaled by
/// `rotation_scale`; see [`linearize`]).
///
/// A constraint keeps the frames, names and weighting and hands out this view of them.
///
/// ```
/// use armcal_graph::{FrameGraph, Link, Sample, Values};
/// use armcal_problem::measured_pose::{MeasuredDirection, MeasuredPose, encode};
/// use armcal_problem::{Row, System};
///
/// let t = armcal_geometry::Iso3::translation(0.0, 0.0, 0.4);
/// let mut b = FrameGraph::builder();
/// b.frame("camera").frame("target").link("camera", "target", Link::Fixed(t));
/// let graph = b.build().unwrap();
/// let (camera, target) = (graph.frame("camera").unwrap(), graph.frame("target").unwrap());
/// let values = Values { unknowns: vec![], chains: vec![] };
/// let system = System {
///     graph,
///     robots: vec![],
///     unknowns: vec![],
///     nominal: values.clone(),
///     kinematic_unknowns: vec![],
/// };
/// let pose = MeasuredPose::new(camera, target, ["camera", "target"], 0.3);
/// let mut row = Row {
///     block: 0,
///     line: 0,
///     sample: Sample { joints: vec![], measured: vec![] },
///     measurement: encode(&armcal_geometry::Iso3::translation(0.0, 0.001, 0.4)).to_vec(),
///     source_line: 0,
/// };
/// assert!((pose.mismatch(&system, &values, &row).unwrap() - 0.001).abs() < 1e-12);
/// // The same row logged the other way round: the same mismatch.
/// let inverted = pose.with_direction(MeasuredDirection::TargetFromCamera);
/// let logged = armcal_geometry::Iso3::translation(0.0, 0.001, 0.4);
/// row.measurement = inverted.record(&logged);
/// assert!((row.measurement[2] + 0.4).abs() < 1e-15);
/// assert!((inverted.mismatch(&system, &values, &row).unwrap() - 0.001).abs() < 1e-12);
/// row.measurement[3] = 2.0; // qw: not a unit quaternion
/// assert!(inverted.measured(&row).unwrap_err().contains("(T_target_camera)"));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredPose<'a> {
    /// The camera frame.
    pub camera: FrameId,
    /// The target frame.
    pub target: FrameId,
    /// The camera frame's name, for messages.
    pub camera_name: &'a str,
    /// The target frame's name, for messages.
    pub target_name: &'a str,
    /// `σ_position/σ_rotation` (m per rad): the scale of the residual's rotation rows.
    pub rotation_scale: f64,
    /// Which way round the columns hold the pose ([`MeasuredPose::with_direction`]).
    pub direction: MeasuredDirection,
}

impl<'a> MeasuredPose<'a> {
    /// What [`MeasuredPose::mismatch`] measures, for reports.
    pub const MISMATCH_MEANING: &'static str =
        "distance between the measured and the predicted target origin in the camera frame";

    /// The view of `camera` (named `names[0]`) measuring `target` (`names[1]`).
    pub fn new(
        camera: FrameId,
        target: FrameId,
        [camera_name, target_name]: [&'a str; 2],
        rotation_scale: f64,
    ) -> Self {
        MeasuredPose {
            camera,
            target,
            camera_name,
            target_name,
            rotation_scale,
            direction: MeasuredDirection::CameraFromTarget,
        }
    }

    /// The same view with its columns holding the pose the other way round if `direction`
    /// says so (the block's `measured` key).
    pub fn with_direction(self, direction: MeasuredDirection) -> Self {
        MeasuredPose { direction, ..self }
    }

    /// The columns' values of a row measuring `camera_from_target`, written the way round the
    /// block declares: what a simulation logs.
    pub fn record(&self, camera_from_target: &Iso3) -> Vec<f64> {
        encode(&self.direction.apply(camera_from_target)).to_vec()
    }

    /// `T_camera_target` or `T_target_camera`: what the columns hold, in messages.
    fn written(&self) -> String {
        match self.direction {
            MeasuredDirection::CameraFromTarget => {
                format!("T_{}_{}", self.camera_name, self.target_name)
            }
            MeasuredDirection::TargetFromCamera => {
                format!("T_{}_{}", self.target_name, self.camera_name)
            }
        }
    }

    /// The measurement columns `camera.x … camera.qz`.
    pub fn columns() -> Vec<Column> {
        pose_columns(CAMERA_PREFIX)
    }

    /// The measured `camera_from_target` of a row (the columns inverted if they hold
    /// `target_from_camera`); a message naming the columns if they do not hold a pose.
    pub fn measured(&self, row: &Row) -> Result<Iso3, String> {
        decode(&row.measurement)
            .map(|written| self.direction.apply(&written))
            .map_err(|e| {
                format!(
                    "columns {p}.x … {p}.qz ({}): {e}",
                    self.written(),
                    p = CAMERA_PREFIX,
                )
            })
    }

    /// The measured pose of row `i` of `data`, or the bad row with its location.
    pub fn measured_at(&self, data: &Dataset, i: usize) -> Result<Iso3, DataError> {
        self.measured(&data.rows[i])
            .map_err(|message| DataError::BadRow {
                location: data.locate(i),
                message,
            })
    }

    /// [`MeasuredPose::measured`] as a graph error, for the residual's signature: a row that
    /// `Constraint::check` refuses still gets a message, not NaN.
    fn measured_or_missing(&self, row: &Row) -> Result<Iso3, GraphError> {
        self.measured(row).map_err(|e| GraphError::MissingValue {
            parent: self.camera_name.to_string(),
            child: self.target_name.to_string(),
            what: format!("a valid measured pose ({e})"),
        })
    }

    /// The row's residual (6 entries of `out`), as [`residual`].
    pub fn residual(
        &self,
        system: &System,
        values: &Values,
        row: &Row,
        out: &mut [f64],
    ) -> Result<(), GraphError> {
        let measured = self.measured_or_missing(row)?;
        residual(
            system,
            values,
            &row.sample,
            self.camera,
            self.target,
            &measured,
            self.rotation_scale,
            out,
        )
    }

    /// The row's residual with its analytic Jacobians, as [`linearize`]:
    /// `∂r/∂ε = S·J_r⁻¹(r)·M` with `M` the graph's path Jacobian of `camera_from_target`.
    pub fn linearize(
        &self,
        system: &System,
        values: &Values,
        row: &Row,
        kinematics: bool,
    ) -> Result<Linearization, GraphError> {
        let measured = self.measured_or_missing(row)?;
        linearize(
            system,
            values,
            &row.sample,
            self.camera,
            self.target,
            &measured,
            self.rotation_scale,
            kinematics,
        )
    }

    /// The distance (m) between the measured and the predicted target origin in the camera
    /// frame ([`MeasuredPose::MISMATCH_MEANING`]): a rotation error of the camera's mount
    /// shows up in it through the target's distance.
    pub fn mismatch(&self, system: &System, values: &Values, row: &Row) -> Result<f64, GraphError> {
        let measured = self.measured_or_missing(row)?;
        let predicted = system
            .graph
            .transform(self.camera, self.target, values, &row.sample)?;
        Ok((predicted.translation.vector - measured.translation.vector).norm())
    }
}

fn scaled(r: &Vector6<f64>, rotation_scale: f64) -> Vector6<f64> {
    let mut r = *r;
    for i in 0..3 {
        r[i] *= rotation_scale;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encode_decode_round_trip() {
        let t = se3::exp(&Vector6::new(0.3, -2.9, 0.4, 0.1, -0.2, 0.3));
        let back = decode(&encode(&t)).unwrap();
        assert!((back.to_homogeneous() - t.to_homogeneous()).norm() < 1e-15);
        assert!(encode(&t)[3] >= 0.0);
    }

    const NAMES: [&str; 2] = ["camera", "target"];

    /// camera ← (unknown) ← base → (fixed) → target, with the unknown's true value `truth`,
    /// the view of the camera measuring the target (σ_rot = 1 mrad, σ_pos = 0.3 mm), and a
    /// row measuring `camera_from_target` at the truth.
    fn camera_on_unknown_mount(truth: Iso3) -> (System, MeasuredPose<'static>, Row) {
        use armcal_graph::{FrameGraph, Link, UnknownId};
        let mut b = FrameGraph::builder();
        b.frame("base").frame("camera").frame("target");
        b.link("base", "camera", Link::Unknown(UnknownId(0))).link(
            "base",
            "target",
            Link::Fixed(se3::exp(&Vector6::new(0.2, -0.1, 0.3, 0.5, 0.1, 0.4))),
        );
        let graph = b.build().unwrap();
        let (camera, target) = (
            graph.frame("camera").unwrap(),
            graph.frame("target").unwrap(),
        );
        let values = Values {
            unknowns: vec![truth],
            chains: vec![],
        };
        let sample = Sample {
            joints: vec![],
            measured: vec![],
        };
        let measured = graph.transform(camera, target, &values, &sample).unwrap();
        let system = System {
            graph,
            robots: vec![],
            unknowns: vec![],
            nominal: values,
            kinematic_unknowns: vec![],
        };
        let row = Row {
            block: 0,
            line: 0,
            sample,
            measurement: encode(&measured).to_vec(),
            source_line: 0,
        };
        (system, MeasuredPose::new(camera, target, NAMES, 0.3), row)
    }

    #[test]
    fn the_view_is_zero_at_the_truth_and_its_jacobian_predicts_its_change() {
        let truth = se3::exp(&Vector6::new(-0.4, 0.9, 0.2, 0.05, -0.02, 0.1));
        let (system, pose, row) = camera_on_unknown_mount(truth);
        let at_truth = &system.nominal;
        assert!(pose.mismatch(&system, at_truth, &row).unwrap() < 1e-12);
        let residual_at = |v: &Values| {
            let mut r = [1.0; 6];
            pose.residual(&system, v, &row, &mut r).unwrap();
            Vector6::from_column_slice(&r)
        };
        assert!(residual_at(at_truth).amax() < 1e-12);

        // Away from the truth, a central difference along a generic tangent δ of the unknown
        // matches ∂r/∂ε·δ to O(|δ|³).
        let mut off = at_truth.clone();
        off.unknowns[0] = se3::plus(&truth, &Vector6::new(0.01, -0.02, 0.03, 0.004, 0.0, -0.002));
        let l = pose.linearize(&system, &off, &row, true).unwrap();
        assert_eq!(l.residual.as_slice(), residual_at(&off).as_slice());
        assert_eq!(l.unknowns.len(), 1);
        let delta = Vector6::new(0.3, -0.5, 0.2, 0.7, 0.1, -0.4) * 1e-5;
        let moved = |sign: f64| {
            let mut v = off.clone();
            v.unknowns[0] = se3::plus(&off.unknowns[0], &(delta * sign));
            residual_at(&v)
        };
        let numeric = (moved(1.0) - moved(-1.0)) / 2.0;
        let predicted = &l.unknowns[0].1 * DMatrix::from_column_slice(6, 1, delta.as_slice());
        let err = (DMatrix::from_column_slice(6, 1, numeric.as_slice()) - predicted).amax();
        assert!(err < 1e-12 * delta.norm().max(1.0), "{err}");

        // The mismatch is the distance between the target origins (m), not the residual norm.
        let predicted = system
            .graph
            .transform(pose.camera, pose.target, &off, &row.sample)
            .unwrap();
        let measured = pose.measured(&row).unwrap();
        let distance = (predicted.translation.vector - measured.translation.vector).norm();
        assert!((pose.mismatch(&system, &off, &row).unwrap() - distance).abs() < 1e-15);
    }

    #[test]
    fn a_bad_row_is_named_by_the_view() {
        let (system, pose, mut row) = camera_on_unknown_mount(Iso3::identity());
        row.measurement[3] = 0.5;
        let data = Dataset {
            rows: vec![row.clone()],
            source: None,
        };
        let e = pose.measured_at(&data, 0).unwrap_err().to_string();
        assert!(
            e.starts_with("simulated row 1: columns camera.x … camera.qz (T_camera_target): ")
                && e.contains("norm 0.5"),
            "{e}"
        );
        let mut r = [0.0; 6];
        let e = pose
            .residual(&system, &system.nominal, &row, &mut r)
            .unwrap_err();
        assert!(matches!(e, GraphError::MissingValue { .. }), "{e}");
        assert!(pose.mismatch(&system, &system.nominal, &row).is_err());
    }

    #[test]
    fn the_spec_resolves_frames_and_weighting_naming_bad_keys() {
        let (system, ..) = camera_on_unknown_mount(Iso3::identity());
        let parse = |text: &str| -> PoseSpec<toml::Table> {
            crate::parse_spec(&toml::from_str(text).unwrap()).unwrap()
        };
        let spec = parse("camera = \"camera\"\ntarget = \"target\"\nsigma_rotation = 0.1");
        let (camera, target) = spec.frames(&system).unwrap();
        assert_eq!(system.graph.name(camera), "camera");
        assert_eq!(system.graph.name(target), "target");
        let units = Units::default();
        let w = spec.weighting(&units).unwrap();
        assert!((w.sigma_rotation - 0.1f64.to_radians()).abs() < 1e-15);
        assert_eq!(w.sigma_position, DEFAULT_SIGMA_POSITION_M);
        let e = parse("camera = \"camera\"\ntarget = \"nowhere\"")
            .frames(&system)
            .unwrap_err();
        assert_eq!(e.key.as_deref(), Some("target"));
        let e = parse("camera = \"c\"\ntarget = \"t\"\nsigma_position = 0")
            .weighting(&units)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "key `sigma_position`: expected a positive length, got 0"
        );
        assert_eq!(spec.measured, MeasuredDirection::CameraFromTarget);
        let spec = parse("camera = \"c\"\ntarget = \"t\"\nmeasured = \"target_from_camera\"");
        assert_eq!(spec.measured, MeasuredDirection::TargetFromCamera);
        let e = crate::parse_spec::<PoseSpec<toml::Table>>(
            &toml::from_str("camera = \"c\"\ntarget = \"t\"\nmeasured = \"camera_to_target\"")
                .unwrap(),
        )
        .unwrap_err();
        assert_eq!(e.key.as_deref(), Some("measured"));
        assert!(
            e.to_string()
                .contains("expected `camera_from_target` or `target_from_camera`"),
            "{e}"
        );
        let e = parse("camera = \"c\"\ntarget = \"t\"\nloss = { type = \"huber\", scale = -1 }")
            .weighting(&units)
            .unwrap_err();
        assert_eq!(e.key.as_deref(), Some("loss.scale"));
    }

    #[test]
    fn bad_quaternions_are_named() {
        let e = decode(&[0.0, 0.0, 0.0, 0.9, 0.0, 0.0, 0.0]).unwrap_err();
        assert!(e.contains("norm 0.9"), "{e}");
        assert!(decode(&[0.0; 7]).is_err());
        assert!(decode(&[0.0; 6]).unwrap_err().contains("7 pose values"));
    }
}
