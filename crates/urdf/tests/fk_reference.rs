//! Forward kinematics of real robot descriptions against an independent implementation.
//!
//! `tests/data/fk_reference.csv` holds `base_from_tip` of the vendored UR5 (6 revolute joints
//! and a fixed tool joint) and Franka Panda (7 revolute joints and three fixed joints) at 20
//! joint vectors each, computed by Pinocchio from the same files with its own URDF parser
//! (`tests/data/fk_reference.py` says how). Both are double precision products of a handful of
//! rotations of O(1) entries and translations under 1.2 m, so they agree to rounding (~1e-15):
//! 1e-9 leaves room for nothing but a wrong convention (rpy order, axis frame, joint order).

use std::path::PathBuf;

use armcal_kinematics::Chain;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn chain(robot: &str) -> Chain {
    let (file, base, tip) = match robot {
        "ur5" => ("ur5.urdf", "base_link", "tool0"),
        "panda" => ("panda.urdf", "panda_link0", "panda_hand_tcp"),
        other => panic!("no robot {other}"),
    };
    armcal_urdf::load_chain(&root().join("scenarios/robots").join(file), base, tip).unwrap()
}

#[test]
fn forward_kinematics_equals_pinocchio_on_ur5_and_panda() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/fk_reference.csv");
    let mut reader = csv::Reader::from_path(path).unwrap();
    let (ur5, panda) = (chain("ur5"), chain("panda"));
    assert_eq!((ur5.dof(), ur5.links.len()), (6, 7));
    assert_eq!((panda.dof(), panda.links.len()), (7, 10));
    let mut counts = [0, 0];
    let mut worst: f64 = 0.0;
    for record in reader.records() {
        let record = record.unwrap();
        let (robot, counter) = match &record[0] {
            "ur5" => (&ur5, 0),
            "panda" => (&panda, 1),
            other => panic!("unknown robot {other}"),
        };
        let q: Vec<f64> = (1..=robot.dof())
            .map(|j| record[j].parse().unwrap())
            .collect();
        let want: Vec<f64> = (8..20).map(|k| record[k].parse().unwrap()).collect();
        let got = robot.forward(&q).unwrap().to_homogeneous();
        for r in 0..3 {
            for c in 0..4 {
                let err = (got[(r, c)] - want[4 * r + c]).abs();
                worst = worst.max(err);
                assert!(
                    err < 1e-9,
                    "{} q {q:?}: entry ({r},{c}) {} vs {}",
                    &record[0],
                    got[(r, c)],
                    want[4 * r + c]
                );
            }
        }
        counts[counter] += 1;
    }
    assert_eq!(counts, [20, 20]);
    println!("worst entry difference {worst:e}");
}

#[test]
fn limits_come_from_the_file() {
    let panda = chain("panda");
    let limits = panda.joint_limits();
    // panda_joint4: lower -3.0718, upper -0.0698.
    let [lo, hi] = limits[3].unwrap();
    assert!(
        (lo + 3.0718).abs() < 1e-12 && (hi + 0.0698).abs() < 1e-12,
        "{lo} {hi}"
    );
    let names: Vec<&str> = panda.links.iter().filter_map(|l| l.model.label()).collect();
    assert_eq!(names[0], "panda_joint1");
    assert_eq!(names.last(), Some(&"panda_hand_tcp_joint"));
}

#[test]
fn bad_links_and_chains_are_errors_naming_them() {
    let path = root().join("scenarios/robots/ur5.urdf");
    let e = armcal_urdf::load_chain(&path, "base_link", "nowhere").unwrap_err();
    assert!(e.to_string().contains("no link `nowhere`"), "{e}");
    let e = armcal_urdf::load_chain(&path, "tool0", "base_link").unwrap_err();
    assert!(e.to_string().contains("not below link `tool0`"), "{e}");
    let e =
        armcal_urdf::load_chain(&root().join("scenarios/robots/none.urdf"), "a", "b").unwrap_err();
    assert!(e.to_string().contains("cannot read"), "{e}");
    let e = armcal_urdf::chain_from_str("<robot", "a", "b").unwrap_err();
    assert!(e.to_string().contains("not a valid URDF"), "{e}");
}

#[test]
fn urdf_joint_corrections_are_identified_and_named() {
    // The UR5's chain alone: 6 moving joints × 7 + 6 for the tool joint = 48 parameters.
    let ur5 = chain("ur5");
    let all: Vec<usize> = (0..ur5.parameters().len()).collect();
    let reduction = ur5.reduce_parameters(&all);
    assert_eq!(all.len(), 48);
    assert_eq!(reduction.kept.len() + reduction.removed.len(), 48);
    // 4 per revolute joint plus 6 for the base pose = 30 (Everett's count for all-revolute arms).
    assert_eq!(
        reduction.kept.len(),
        30,
        "{:#?}",
        reduction
            .removed
            .iter()
            .map(|r| &r.description)
            .collect::<Vec<_>>()
    );
    // Every offset is kept (listed first); the yaw about each joint's own axis is removed.
    for r in &reduction.removed {
        assert!(!r.name.ends_with(".offset"), "{}", r.description);
    }
}
