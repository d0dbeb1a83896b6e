//! Serial chains from URDF robot descriptions.
//!
//! [`chain_from_str`] and [`load_chain`] parse a URDF with `urdf-rs` and return the joints from
//! a base link to a tip link as an [`armcal_kinematics::Chain`] of
//! [`armcal_kinematics::UrdfJoint`] links: each joint's `<origin xyz rpy>`, its
//! `<axis>`, its kind (`revolute`, `continuous`, `prismatic`, `fixed`) and its `<limit>`
//! (revolute and prismatic; a continuous joint has none). The chain's joints are the moving
//! joints in order from the base, so a CSV's `<robot>.q<j>` are those joints' values, in
//! radians (or metres) as the URDF defines them.
//!
//! ```
//! let urdf = r#"<robot name="arm">
//!   <link name="base"/><link name="l1"/><link name="tip"/>
//!   <joint name="j1" type="revolute">
//!     <parent link="base"/><child link="l1"/>
//!     <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
//!     <limit lower="-3" upper="3" effort="1" velocity="1"/>
//!   </joint>
//!   <joint name="tool" type="fixed">
//!     <parent link="l1"/><child link="tip"/><origin xyz="0.5 0 0"/>
//!   </joint>
//! </robot>"#;
//! let chain = armcal_urdf::chain_from_str(urdf, "base", "tip")?;
//! assert_eq!(chain.dof(), 1);
//! let tip = chain.forward(&[std::f64::consts::FRAC_PI_2])?;
//! assert!((tip.translation.vector - nalgebra::Vector3::new(0.0, 0.5, 0.3)).norm() < 1e-12);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use armcal_geometry::Iso3;
use armcal_kinematics::{Chain, JointKind, Link, UrdfJoint};
use nalgebra::{Translation3, UnitQuaternion, Vector3};

/// Errors reading a URDF chain.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum UrdfError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The text is not a URDF urdf-rs can parse.
    #[error("not a valid URDF: {0}")]
    Parse(String),
    /// A link named as base or tip is not in the file.
    #[error("the URDF has no link `{name}` (its links: {known})")]
    NoSuchLink {
        /// The missing link.
        name: String,
        /// The links the file has.
        known: String,
    },
    /// The tip is not below the base.
    #[error("link `{tip}` is not below link `{base}`: the joints above it reach `{top}`")]
    NotBelow {
        /// The base link.
        base: String,
        /// The tip link.
        tip: String,
        /// The root the tip's ancestors reach.
        top: String,
    },
    /// A joint the chain cannot hold.
    #[error(
        "joint `{joint}` is `{kind}`: a serial chain takes revolute, continuous, prismatic and fixed joints"
    )]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// A value that is not finite, or an axis of zero length.
    #[error("joint `{joint}`: {message}")]
    BadJoint {
        /// The joint.
        joint: String,
        /// What is wrong.
        message: String,
    },
    /// Two joints have the same child link (not a tree).
    #[error("link `{link}` is the child of two joints, `{first}` and `{second}`")]
    TwoParents {
        /// The link.
        link: String,
        /// One joint.
        first: String,
        /// The other.
        second: String,
    },
}

/// Reads the chain `base_link → tip_link` from a URDF file.
///
/// # Errors
/// [`UrdfError`] for an unreadable or invalid file, unknown links, a tip not below the base,
/// or a joint a serial chain cannot hold.
pub fn load_chain(path: &Path, base_link: &str, tip_link: &str) -> Result<Chain, UrdfError> {
    let text = std::fs::read_to_string(path).map_err(|source| UrdfError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    chain_from_str(&text, base_link, tip_link)
}

/// Reads the chain `base_link → tip_link` from URDF text; see [`load_chain`].
///
/// # Errors
/// As [`load_chain`], but for the file.
pub fn chain_from_str(text: &str, base_link: &str, tip_link: &str) -> Result<Chain, UrdfError> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Parse(e.to_string()))?;
    let known = || {
        let names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        names.join(", ")
    };
    for name in [base_link, tip_link] {
        if !robot.links.iter().any(|l| l.name == name) {
            return Err(UrdfError::NoSuchLink {
                name: name.into(),
                known: known(),
            });
        }
    }
    let mut parent_joint: BTreeMap<&str, &urdf_rs::Joint> = BTreeMap::new();
    for joint in &robot.joints {
        if let Some(first) = parent_joint.insert(joint.child.link.as_str(), joint) {
            return Err(UrdfError::TwoParents {
                link: joint.child.link.clone(),
                first: first.name.clone(),
                second: joint.name.clone(),
            });
        }
    }
    // Up from the tip to the base.
    let mut joints = Vec::new();
    let mut at = tip_link;
    while at != base_link {
        let Some(joint) = parent_joint.get(at) else {
            return Err(UrdfError::NotBelow {
                base: base_link.into(),
                tip: tip_link.into(),
                top: at.into(),
            });
        };
        if joints.len() > robot.joints.len() {
            // A cycle: a URDF is a tree, so this file is not one.
            return Err(UrdfError::Parse(format!(
                "the joints above link `{tip_link}` form a cycle"
            )));
        }
        joints.push(*joint);
        at = joint.parent.link.as_str();
    }
    joints.reverse();
    let links = joints
        .into_iter()
        .map(link)
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Chain::new(links))
}

/// One URDF joint as a link.
fn link(joint: &urdf_rs::Joint) -> Result<Link, UrdfError> {
    let bad = |message: String| UrdfError::BadJoint {
        joint: joint.name.clone(),
        message,
    };
    let kind = match joint.joint_type {
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointKind::Revolute,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        urdf_rs::JointType::Fixed => JointKind::Fixed,
        ref other => {
            return Err(UrdfError::UnsupportedJoint {
                joint: joint.name.clone(),
                kind: format!("{other:?}").to_lowercase(),
            });
        }
    };
    let xyz = Vector3::from(*joint.origin.xyz);
    let rpy = Vector3::from(*joint.origin.rpy);
    let axis = Vector3::from(*joint.axis.xyz);
    if !(xyz.iter().chain(rpy.iter()).chain(axis.iter())).all(|v| v.is_finite()) {
        return Err(bad("its origin or axis is not finite".into()));
    }
    if kind != JointKind::Fixed && axis.norm() == 0.0 {
        return Err(bad("its axis has zero length".into()));
    }
    let origin = Iso3::from_parts(Translation3::from(xyz), rpy_rotation(&rpy));
    let model = UrdfJoint::new(&joint.name, origin, axis, kind)
        .with_links(&joint.parent.link, &joint.child.link);
    let mut link = Link::urdf(model, kind);
    if matches!(
        joint.joint_type,
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic
    ) {
        let (lo, hi) = (joint.limit.lower, joint.limit.upper);
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(bad(format!("its limits [{lo}, {hi}] are not finite")));
        }
        // URDF leaves both at 0 when `<limit>` gives none: no limits, not a locked joint.
        if lo < hi {
            link.limits = Some([lo, hi]);
        } else if lo > hi {
            return Err(bad(format!("its limits [{lo}, {hi}] have lower > upper")));
        }
    }
    Ok(link)
}

/// URDF's `rpy`: fixed-axis roll, pitch, yaw, `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.
pub fn rpy_rotation(rpy: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rpy.z)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), rpy.y)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), rpy.x)
}
