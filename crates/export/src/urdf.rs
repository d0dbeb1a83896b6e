//! The URDF output: one fixed joint per calibrated transform.

use std::fmt::Write;

use crate::{CalibrationResult, Sigma, rpy};

/// A URDF `<robot>` document: a `<link>` for every frame the transforms name and, per
/// transform, a `<joint type="fixed">` named `<parent>_from_<child>` with its `<origin xyz rpy>`
/// in metres and radians (URDF's fixed-axis rpy, [`rpy`]), preceded by a comment with its
/// standard deviations when known. A header comment names the source, the solver, the status
/// and the units, and the [notes](CalibrationResult::notes). The document parses on its own;
/// to merge the calibration into an existing description, copy the joints.
///
/// ```
/// let value = serde_json::json!({
///     "units": { "length": "mm" },
///     "transforms": { "camera": { "parent": "tool0", "matrix":
///         [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 100], [0, 0, 0, 1]] } },
/// });
/// let urdf = armcal_export::to_urdf(&armcal_export::from_json("r.json", &value)?);
/// assert!(urdf.contains(r#"<joint name="tool0_from_camera" type="fixed">"#));
/// assert!(urdf.contains(r#"<origin xyz="0 0 0.1" rpy="0 0 0"/>"#), "{urdf}");
/// # Ok::<(), armcal_export::ExportError>(())
/// ```
pub fn to_urdf(result: &CalibrationResult) -> String {
    let mut s = String::from("<?xml version=\"1.0\"?>\n");
    let mut header = format!("armcal export of {}", result.file);
    if let Some(solver) = &result.solver {
        let _ = write!(header, ": solver {solver}");
    }
    if let Some(status) = &result.status {
        let _ = write!(header, ", status {status}");
    }
    let _ = write!(
        header,
        ". Lengths in metres (the result's were in {}), angles in radians; origin rpy is fixed-axis roll, pitch, yaw: R = Rz(yaw)·Ry(pitch)·Rx(roll).",
        result.source_unit
    );
    let _ = writeln!(s, "<!-- {} -->", comment(&header));
    for note in &result.notes {
        let _ = writeln!(s, "<!-- not exported: {} -->", comment(note));
    }
    s.push_str("<robot name=\"armcal_calibration\">\n");
    let mut links: Vec<&str> = Vec::new();
    let frames = result
        .transforms
        .iter()
        .flat_map(|t| [t.parent.as_str(), t.child.as_str()])
        .chain(
            result
                .joints
                .iter()
                .flat_map(|j| [j.parent_link.as_str(), j.child_link.as_str()]),
        );
    for frame in frames {
        if !links.contains(&frame) {
            links.push(frame);
        }
    }
    for link in links {
        let _ = writeln!(s, "  <link name=\"{}\"/>", attribute(link));
    }
    for t in &result.transforms {
        // `+ 0.0` turns −0 into 0, which reads better and means the same.
        let v = t.pose.translation.vector.map(|x| x + 0.0);
        let [roll, pitch, yaw] = rpy(&t.pose.rotation).map(|x| x + 0.0);
        if let Some(sigma) = &t.sigma {
            let _ = writeln!(s, "  <!-- {} -->", comment(&sigma_text(sigma)));
        }
        let _ = writeln!(
            s,
            "  <joint name=\"{}\" type=\"fixed\">\n    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n    <origin xyz=\"{} {} {}\" rpy=\"{roll} {pitch} {yaw}\"/>\n  </joint>",
            attribute(&t.name()),
            attribute(&t.parent),
            attribute(&t.child),
            v.x,
            v.y,
            v.z,
        );
    }
    for j in &result.joints {
        let v = j.origin.translation.vector.map(|x| x + 0.0);
        let [roll, pitch, yaw] = rpy(&j.origin.rotation).map(|x| x + 0.0);
        let _ = writeln!(
            s,
            "  <!-- robot {}: calibrated joint (origin corrected, the joint offset folded in); copy the <origin> into your description -->",
            comment(&j.robot)
        );
        let _ = writeln!(
            s,
            "  <joint name=\"{}\" type=\"{}\">\n    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n    <origin xyz=\"{} {} {}\" rpy=\"{roll} {pitch} {yaw}\"/>",
            attribute(&j.name),
            attribute(&j.kind),
            attribute(&j.parent_link),
            attribute(&j.child_link),
            v.x,
            v.y,
            v.z,
        );
        if let Some([x, y, z]) = j.axis {
            let _ = writeln!(s, "    <axis xyz=\"{x} {y} {z}\"/>");
        }
        if let Some([lo, hi]) = j.limits {
            // Effort and velocity are not armcal's: 0 here, keep the description's own.
            let _ = writeln!(
                s,
                "    <limit lower=\"{lo}\" upper=\"{hi}\" effort=\"0\" velocity=\"0\"/>"
            );
        }
        s.push_str("  </joint>\n");
    }
    s.push_str("</robot>\n");
    s
}

fn sigma_text(sigma: &Sigma) -> String {
    let list = |v: &[Option<f64>; 3]| {
        v.iter()
            .map(|x| x.map_or("not estimated".to_string(), |x| format!("{x:.3e}")))
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!(
        "standard deviations in the child frame's axes: rotation [{}] rad, translation [{}] m",
        list(&sigma.rotation_rad),
        list(&sigma.translation_m)
    )
}

/// XML attribute text.
fn attribute(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Comment text: XML forbids `--` inside a comment.
fn comment(text: &str) -> String {
    let mut out = text.replace("--", "- -");
    while out.contains("--") {
        out = out.replace("--", "- -");
    }
    if out.ends_with('-') {
        out.push(' ');
    }
    out
}
