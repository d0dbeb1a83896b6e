//! Plain pose pairs, for hand-eye users without a scenario: one row per stop with the robot's
//! pose `T_base_gripper` and the camera-measured target pose `T_camera_target`.

use std::path::Path;

use armcal_geometry::Iso3;
use armcal_problem::measured_pose::{self, QUATERNION_NORM_TOLERANCE};

use crate::data::{DataFileError, parse_finite, read_file, read_table};

/// The column prefixes: `robot.x … robot.qz`, `camera.x … camera.qz`.
pub const POSE_PREFIXES: [&str; 2] = ["robot", "camera"];

/// The components of a pose's columns: position in millimetres, Hamilton quaternion.
pub const POSE_COMPONENTS: [&str; 7] = ["x", "y", "z", "qw", "qx", "qy", "qz"];

/// One stop: the gripper in the robot base and the target in the camera (metres).
#[derive(Debug, Clone, PartialEq)]
pub struct PosePair {
    /// `T_base_gripper`.
    pub robot: Iso3,
    /// `T_camera_target`.
    pub camera: Iso3,
    /// The 1-based line of the file.
    pub line: usize,
}

/// The columns a pose-pair file must have.
pub fn pose_columns() -> Vec<String> {
    columns_of(&POSE_PREFIXES)
}

/// Reads a pose-pair CSV (`docs/data-format.md`): positions in mm, quaternions `[w, x, y, z]`
/// of unit norm (to [`QUATERNION_NORM_TOLERANCE`] = 1e-3, as every measured pose; they are
/// normalised). Other columns are ignored. A quaternion off unit norm is an error naming the
/// file, the line and its four columns: a norm far from 1 is a wrong column or order, not
/// rounding.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("poses.csv");
/// let header = armcal_scenario::pose_columns().join(",");
/// std::fs::write(&path, format!("{header}\n100,0,0,1,0,0,0,0,0,500,1,0,0,0\n")).unwrap();
/// let pairs = armcal_scenario::read_pose_pairs(&path).unwrap();
/// assert_eq!(pairs[0].robot.translation.vector.x, 0.1);
/// assert_eq!(pairs[0].camera.translation.vector.z, 0.5);
/// ```
pub fn read_pose_pairs(path: &Path) -> Result<Vec<PosePair>, DataFileError> {
    let bytes = read_file(path)?;
    pose_pairs_from_bytes(&bytes, path)
}

/// [`read_pose_pairs`] of a file's contents: `bytes` are read as the file `path` would be, and
/// `path` is named in errors; the file itself is not read.
///
/// ```
/// use std::path::Path;
///
/// let err = armcal_scenario::pose_pairs_from_bytes(b"robot.x\n1\n", Path::new("p.csv"))
///     .unwrap_err();
/// assert!(err.to_string().starts_with("p.csv:1: missing columns `robot.y`"));
/// ```
pub fn pose_pairs_from_bytes(bytes: &[u8], path: &Path) -> Result<Vec<PosePair>, DataFileError> {
    Ok(read_poses(bytes, path, &POSE_PREFIXES)?
        .into_iter()
        .map(|(line, p)| PosePair {
            robot: p[0],
            camera: p[1],
            line,
        })
        .collect())
}

/// The column prefixes of a pose-triple file (`armcal handeye --problem axbycz`):
/// `a.*` = `A` (the first arm's flange in its base), `b.*` = `B` (the target in the camera),
/// `c.*` = `C` (the second arm's flange in its base).
pub const TRIPLE_PREFIXES: [&str; 3] = ["a", "b", "c"];

/// One stop of an AXB = YCZ cell: both arms' poses and the camera-measured target (metres).
#[derive(Debug, Clone, PartialEq)]
pub struct PoseTriple {
    /// `A = active.base_from_active.flange`.
    pub active: Iso3,
    /// `B = camera_from_target`.
    pub camera: Iso3,
    /// `C = passive.base_from_passive.flange`.
    pub passive: Iso3,
    /// The 1-based line of the file.
    pub line: usize,
}

/// The columns a pose-triple file must have: `a.x … a.qz`, `b.x … b.qz`, `c.x … c.qz`.
pub fn triple_columns() -> Vec<String> {
    columns_of(&TRIPLE_PREFIXES)
}

/// Reads a pose-triple CSV (`docs/data-format.md`): the pose-pair format with the three
/// prefixes of [`TRIPLE_PREFIXES`], positions in mm, Hamilton quaternions `[w, x, y, z]` of
/// unit norm (to [`QUATERNION_NORM_TOLERANCE`]; normalised). Errors name the file, the line
/// and the column, as [`read_pose_pairs`]'s.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("triples.csv");
/// let header = armcal_scenario::triple_columns().join(",");
/// let row = "100,0,0,1,0,0,0, 0,0,500,1,0,0,0, 0,-20,0,1,0,0,0";
/// std::fs::write(&path, format!("{header}\n{row}\n")).unwrap();
/// let stops = armcal_scenario::read_pose_triples(&path).unwrap();
/// assert_eq!(stops[0].active.translation.vector.x, 0.1);
/// assert_eq!(stops[0].passive.translation.vector.y, -0.02);
/// assert_eq!(stops[0].line, 2);
/// ```
pub fn read_pose_triples(path: &Path) -> Result<Vec<PoseTriple>, DataFileError> {
    let bytes = read_file(path)?;
    pose_triples_from_bytes(&bytes, path)
}

/// [`read_pose_triples`] of a file's contents (`path` is only named in errors).
///
/// ```
/// use std::path::Path;
///
/// let header = armcal_scenario::triple_columns().join(",");
/// let text = format!("{header}\n1,2,3,1,0,0,0,4,5,6,1,0,0,0,7,8,x,1,0,0,0\n");
/// let err = armcal_scenario::pose_triples_from_bytes(text.as_bytes(), Path::new("t.csv"))
///     .unwrap_err();
/// assert!(err.to_string().starts_with("t.csv:2: column `c.z`"), "{err}");
/// ```
pub fn pose_triples_from_bytes(
    bytes: &[u8],
    path: &Path,
) -> Result<Vec<PoseTriple>, DataFileError> {
    Ok(read_poses(bytes, path, &TRIPLE_PREFIXES)?
        .into_iter()
        .map(|(line, p)| PoseTriple {
            active: p[0],
            camera: p[1],
            passive: p[2],
            line,
        })
        .collect())
}

fn columns_of<const N: usize>(prefixes: &[&str; N]) -> Vec<String> {
    prefixes
        .iter()
        .flat_map(|p| POSE_COMPONENTS.iter().map(move |c| format!("{p}.{c}")))
        .collect()
}

/// Each row's line and its `N` poses, one per prefix (seven columns each, mm and `[w, x, y, z]`).
fn read_poses<const N: usize>(
    bytes: &[u8],
    path: &Path,
    prefixes: &[&str; N],
) -> Result<Vec<(usize, [Iso3; N])>, DataFileError> {
    let columns = columns_of(prefixes);
    let mut out = Vec::new();
    for (line, cells, _) in read_table(bytes, path, &columns, &[])? {
        let mut values = vec![0.0; 7 * N];
        for (k, text) in cells.iter().enumerate() {
            values[k] = parse_finite(text).map_err(|e| DataFileError::BadCell {
                path: path.into(),
                line,
                column: columns[k].clone(),
                text: text.clone(),
                expected: e.unwrap_or_else(|| {
                    if k % 7 < 3 {
                        "expected a position in millimetres".into()
                    } else {
                        "expected a quaternion component".into()
                    }
                }),
            })?;
        }
        let make = |k: usize| {
            let v = &values[7 * k..7 * k + 7];
            let si = [
                v[0] * 1e-3,
                v[1] * 1e-3,
                v[2] * 1e-3,
                v[3],
                v[4],
                v[5],
                v[6],
            ];
            measured_pose::decode(&si).map_err(|e| DataFileError::BadCell {
                path: path.into(),
                line,
                column: ["qw", "qx", "qy", "qz"]
                    .map(|c| format!("{}.{c}", prefixes[k]))
                    .join("`, `"),
                text: format!("[{}, {}, {}, {}]", v[3], v[4], v[5], v[6]),
                expected: format!(
                    "expected a unit quaternion [w, x, y, z] (norm within {QUATERNION_NORM_TOLERANCE:.0e} of 1): {e}"
                ),
            })
        };
        let mut poses = [Iso3::identity(); N];
        for (k, pose) in poses.iter_mut().enumerate() {
            *pose = make(k)?;
        }
        out.push((line, poses));
    }
    Ok(out)
}
