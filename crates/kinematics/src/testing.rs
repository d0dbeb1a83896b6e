//! Reference robots for tests in this and other crates.

use crate::{Chain, Link};

/// Joint limit of the reference robots, ±170°.
const LIMIT_DEG: f64 = 170.0;

/// A link row from the paper's units (degrees, millimetres).
fn dh_deg_mm(alpha: f64, a: f64, d: f64, theta: f64) -> Link {
    Link::dh(
        alpha.to_radians(),
        a / 1000.0,
        d / 1000.0,
        theta.to_radians(),
    )
}

fn hayati_deg_mm(alpha: f64, a: f64, theta: f64, beta: f64) -> Link {
    Link::hayati(
        alpha.to_radians(),
        a / 1000.0,
        theta.to_radians(),
        beta.to_radians(),
    )
}

/// The first Reinovo robot of Zhu et al. 2019, Table 1 (the calibrated values).
///
/// Rows 1 and 3–6 are standard DH, row 2 is Hayati (`d` unused), row 7 is a fixed link (the
/// flange offset). Six revolute joints with limits ±170°. SI units: metres and radians.
///
/// ```
/// use armcal_kinematics::testing::reinovo_table1;
///
/// let robot = reinovo_table1();
/// assert_eq!(robot.dof(), 6);
/// assert_eq!(robot.parameters().len(), 28);
/// assert!(robot.forward(&[0.0; 6]).is_ok());
/// ```
pub fn reinovo_table1() -> Chain {
    let limit = LIMIT_DEG.to_radians();
    let joints = [
        dh_deg_mm(89.97, 105.9, 136.5, -0.15),
        hayati_deg_mm(0.26, 287.8, 89.89, 0.05),
        dh_deg_mm(89.66, 121.4, 4.7, 0.37),
        dh_deg_mm(-90.59, -0.2, 312.3, -0.49),
        dh_deg_mm(89.63, -2.1, -1.2, -90.33),
        dh_deg_mm(0.0, 60.0, 123.7, -0.14),
    ];
    let mut links: Vec<Link> = joints
        .into_iter()
        .map(|l| l.with_limits(-limit, limit))
        .collect();
    links.push(dh_deg_mm(0.0, 0.1, 2.2, -90.0).fixed());
    Chain::new(links)
}

/// The second Reinovo robot of Zhu et al. 2019, Table 2, in the layout of [`reinovo_table1`].
pub fn reinovo_table2() -> Chain {
    let limit = LIMIT_DEG.to_radians();
    let joints = [
        dh_deg_mm(90.35, 105.7, 136.5, -1.37),
        hayati_deg_mm(-0.53, 289.0, 89.90, 0.52),
        dh_deg_mm(90.58, 124.5, -3.6, -0.29),
        dh_deg_mm(-91.10, -0.1, 313.6, -1.51),
        dh_deg_mm(91.21, 1.0, 0.7, -91.35),
        dh_deg_mm(0.0, 60.4, 133.8, -0.48),
    ];
    let mut links: Vec<Link> = joints
        .into_iter()
        .map(|l| l.with_limits(-limit, limit))
        .collect();
    links.push(dh_deg_mm(0.0, 0.5, 2.8, -90.0).fixed());
    Chain::new(links)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{JointKind, Param};

    #[test]
    fn table1_is_converted_to_si() {
        let robot = reinovo_table1();
        assert_eq!(robot.links.len(), 7);
        let l2 = &robot.links[1];
        assert_eq!(l2.model.name(), "hayati");
        assert!((l2.get(Param::A).unwrap() - 0.2878).abs() < 1e-15);
        assert!((l2.get(Param::BETA).unwrap() - 0.05f64.to_radians()).abs() < 1e-15);
        assert!((robot.links[3].get(Param::D).unwrap() - 0.3123).abs() < 1e-15);
        assert!((robot.links[0].get(Param::ALPHA).unwrap() - 89.97f64.to_radians()).abs() < 1e-15);
        assert_eq!(robot.links[6].joint, JointKind::Fixed);
        assert!(
            (robot.links[6].get(Param::THETA).unwrap() + std::f64::consts::FRAC_PI_2).abs() < 1e-15
        );
        assert!(
            robot
                .links
                .iter()
                .take(6)
                .all(|l| l.model.name() != "modified_dh")
        );
        let limit = 170f64.to_radians();
        assert_eq!(robot.joint_limits(), vec![Some([-limit, limit]); 6]);
        assert!(robot.parameter_names().contains(&"link2.beta".to_string()));
        assert!(robot.parameter_names().contains(&"link7.theta".to_string()));
    }

    #[test]
    fn flange_is_at_arm_scale() {
        // The arm spans roughly 0.3–1 m; a unit slip (mm as m) would put it hundreds of metres out.
        for q in [[0.0; 6], [0.5, -0.3, 0.8, -1.0, 0.7, 2.0]] {
            let r = reinovo_table1()
                .forward(&q)
                .unwrap()
                .translation
                .vector
                .norm();
            assert!((0.2..1.2).contains(&r), "flange at {r} m");
        }
    }
}
