//! Property tests of the forward kinematics (issue 11, item 2).
//!
//! The reference is written here, independently of the crate: 4×4 homogeneous matrices of the
//! elementary motions `Rz`, `Rx`, `Ry`, `Tx`, `Tz` built from `sin`/`cos`, multiplied in the
//! order each [`LinkModel`] documents. The crate computes the same poses through half-angle
//! quaternions in closed form, so agreement checks the model definitions, the joint/offset
//! bookkeeping of a chain (revolute joints add to `θ`, prismatic ones to `d`, fixed rows take
//! no joint value) and the composition order.
//!
//! Already covered elsewhere and not repeated: one link against its closed-form matrix
//! (`src/lib.rs`), and the joint and parameter Jacobians against central differences for
//! random chains of every model and joint kind (`src/jacobian.rs`).
//!
//! Deterministic: a fixed ChaCha seed and case count, no regression files.

use std::f64::consts::PI;

use armcal_kinematics::testing::{reinovo_table1, reinovo_table2};
use armcal_kinematics::{Chain, JointKind, KinematicsError, Link, Param};
use nalgebra::Matrix4;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, RngSeed};

/// The seed of every property below (change it to explore other cases).
const SEED: u64 = 0x11_0002;

fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(SEED),
        failure_persistence: None,
        ..Config::default()
    }
}

// ---------------------------------------------------------------------------------------
// The independent reference.

fn rot_z(t: f64) -> Matrix4<f64> {
    let (s, c) = t.sin_cos();
    #[rustfmt::skip]
    let m = Matrix4::new(
          c,  -s, 0.0, 0.0,
          s,   c, 0.0, 0.0,
        0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
    );
    m
}

fn rot_x(t: f64) -> Matrix4<f64> {
    let (s, c) = t.sin_cos();
    #[rustfmt::skip]
    let m = Matrix4::new(
        1.0, 0.0, 0.0, 0.0,
        0.0,   c,  -s, 0.0,
        0.0,   s,   c, 0.0,
        0.0, 0.0, 0.0, 1.0,
    );
    m
}

fn rot_y(t: f64) -> Matrix4<f64> {
    let (s, c) = t.sin_cos();
    #[rustfmt::skip]
    let m = Matrix4::new(
          c, 0.0,   s, 0.0,
        0.0, 1.0, 0.0, 0.0,
         -s, 0.0,   c, 0.0,
        0.0, 0.0, 0.0, 1.0,
    );
    m
}

fn trans_x(a: f64) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    m[(0, 3)] = a;
    m
}

fn trans_z(d: f64) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    m[(2, 3)] = d;
    m
}

/// `parent_from_child` of one row at joint value `q`, as `docs/scenario-format.md` defines it.
fn reference_link(link: &Link, q: f64) -> Matrix4<f64> {
    let v = |p: Param| link.get(p).unwrap_or(0.0);
    let (alpha, a, beta) = (v(Param::ALPHA), v(Param::A), v(Param::BETA));
    let (theta, d) = match link.joint {
        JointKind::Revolute => (v(Param::THETA) + q, v(Param::D)),
        JointKind::Prismatic => (v(Param::THETA), v(Param::D) + q),
        JointKind::Fixed => (v(Param::THETA), v(Param::D)),
    };
    match link.model.name() {
        "dh" => rot_z(theta) * trans_z(d) * trans_x(a) * rot_x(alpha),
        "modified_dh" => rot_x(alpha) * trans_x(a) * rot_z(theta) * trans_z(d),
        // Hayati rows have no `d`: a prismatic joint on one has nothing to move.
        "hayati" => rot_z(theta) * trans_x(a) * rot_x(alpha) * rot_y(beta),
        other => panic!("no reference for model {other}"),
    }
}

/// A row of model `which` (0 DH, 1 modified DH, 2 Hayati) with every parameter given; a
/// Hayati row ignores `d`.
fn make_link(
    which: usize,
    joint: JointKind,
    [alpha, a, d, theta, beta]: [f64; 5],
    limits: Option<[f64; 2]>,
) -> Link {
    let mut link = match which {
        0 => Link::dh(alpha, a, d, theta),
        1 => Link::modified_dh(alpha, a, d, theta),
        _ => Link::hayati(alpha, a, theta, beta),
    };
    link.joint = joint;
    link.limits = limits;
    link
}

/// The product of the rows' reference matrices, the joint values consumed in order by the
/// rows that have a joint.
fn reference_chain(chain: &Chain, q: &[f64]) -> Matrix4<f64> {
    let mut joints = q.iter();
    chain.links.iter().fold(Matrix4::identity(), |acc, link| {
        let qi = if link.joint == JointKind::Fixed {
            0.0
        } else {
            *joints.next().expect("one joint value per joint")
        };
        acc * reference_link(link, qi)
    })
}

/// The largest entry difference, relative to the chain's length scale for the translation
/// column (rotation entries are O(1)).
fn pose_error(got: &Matrix4<f64>, want: &Matrix4<f64>, scale: f64) -> f64 {
    let r = (got.fixed_view::<3, 3>(0, 0) - want.fixed_view::<3, 3>(0, 0))
        .abs()
        .max();
    let t = (got.fixed_view::<3, 1>(0, 3) - want.fixed_view::<3, 1>(0, 3))
        .abs()
        .max();
    r.max(t / scale.max(1.0))
}

/// The sum of the chain's absolute lengths: a bound on the flange's distance from the base.
fn length_scale(chain: &Chain, q: &[f64]) -> f64 {
    let prismatic: f64 = chain
        .links
        .iter()
        .filter(|l| l.is_joint())
        .zip(q)
        .filter(|(l, _)| l.joint == JointKind::Prismatic)
        .map(|(_, q)| q.abs())
        .sum();
    chain
        .links
        .iter()
        .map(|l| l.get(Param::A).unwrap_or(0.0).abs() + l.get(Param::D).unwrap_or(0.0).abs())
        .sum::<f64>()
        + prismatic
}

// ---------------------------------------------------------------------------------------
// Strategies.

fn model() -> impl Strategy<Value = usize> {
    0..3usize
}

fn joint_kind() -> impl Strategy<Value = JointKind> {
    prop_oneof![
        3 => Just(JointKind::Revolute),
        1 => Just(JointKind::Prismatic),
        1 => Just(JointKind::Fixed)
    ]
}

/// Joint limits `[lo, hi]` for a joint kind (none for a fixed row), sometimes absent: a
/// revolute joint within ±2π, a prismatic one within ±1.5 m, `lo ≤ hi` (possibly equal).
fn limits(kind: JointKind) -> BoxedStrategy<Option<[f64; 2]>> {
    let span = match kind {
        JointKind::Revolute => 2.0 * PI,
        JointKind::Prismatic => 1.5,
        JointKind::Fixed => return Just(None).boxed(),
    };
    prop_oneof![
        1 => Just(None),
        3 => (-span..span, -span..span).prop_map(|(a, b): (f64, f64)| Some([a.min(b), a.max(b)])),
    ]
    .boxed()
}

/// One row with offsets: every parameter drawn, `θ` and `d` included (a Hayati row keeps a
/// `d` too, which its model must ignore), plus joint limits.
fn link() -> impl Strategy<Value = Link> {
    let angle = -PI..PI;
    let length = -0.8..0.8f64;
    (
        model(),
        joint_kind(),
        (angle.clone(), length.clone(), length, angle.clone(), angle),
    )
        .prop_flat_map(|(model, joint, (alpha, a, d, theta, beta))| {
            limits(joint)
                .prop_map(move |limits| make_link(model, joint, [alpha, a, d, theta, beta], limits))
        })
}

/// Joint values within the joints' limits (uniform between them; the ends included with some
/// probability); without limits, ±2π for a revolute joint (beyond one turn, where the
/// half-angle quaternions change sign) and ±1.5 m for a prismatic one.
fn joints_within_limits(chain: &Chain) -> BoxedStrategy<Vec<f64>> {
    let ranges: Vec<(f64, f64)> = chain
        .links
        .iter()
        .filter(|l| l.is_joint())
        .map(|l| match (l.limits, l.joint) {
            (Some([lo, hi]), _) => (lo, hi),
            (None, JointKind::Prismatic) => (-1.5, 1.5),
            (None, _) => (-2.0 * PI, 2.0 * PI),
        })
        .collect();
    let fractions = prop::collection::vec(
        prop_oneof![1 => Just(0.0), 1 => Just(1.0), 6 => 0.0..=1.0f64],
        ranges.len(),
    );
    fractions
        .prop_map(move |u| {
            ranges
                .iter()
                .zip(u)
                .map(|((lo, hi), u)| (lo + u * (hi - lo)).clamp(*lo, *hi))
                .collect()
        })
        .boxed()
}

fn chain_and_joints(max_links: usize) -> impl Strategy<Value = (Chain, Vec<f64>)> {
    prop::collection::vec(link(), 1..=max_links).prop_flat_map(|links| {
        let chain = Chain::new(links);
        let q = joints_within_limits(&chain);
        (Just(chain), q)
    })
}

/// A paper robot with joints within its limits.
fn paper_robot_and_joints() -> impl Strategy<Value = (Chain, Vec<f64>)> {
    prop_oneof![Just(reinovo_table1()), Just(reinovo_table2())].prop_flat_map(|chain| {
        let q = joints_within_limits(&chain);
        (Just(chain), q)
    })
}

// ---------------------------------------------------------------------------------------
// Properties.

proptest! {
    #![proptest_config(config(256))]

    /// FK of a random chain (every model, revolute, prismatic and fixed rows, offsets, joints
    /// within limits) is the product of the elementary transforms of its rows.
    #[test]
    fn forward_kinematics_is_the_product_of_elementary_transforms((chain, q) in chain_and_joints(8)) {
        let got = chain.forward(&q).unwrap().to_homogeneous();
        let want = reference_chain(&chain, &q);
        let err = pose_error(&got, &want, length_scale(&chain, &q));
        prop_assert!(err < 1e-12, "error {err:e}\nchain {chain:?}\nq {q:?}\ngot {got}\nwant {want}");
        // The pose is a rigid transform (the rotation block orthonormal, det +1).
        let r = got.fixed_view::<3, 3>(0, 0).into_owned();
        prop_assert!((r.transpose() * r - nalgebra::Matrix3::identity()).abs().max() < 1e-12);
        prop_assert!((r.determinant() - 1.0).abs() < 1e-12);
    }

    /// The paper's robots (Tables 1 and 2: DH and Hayati rows, a fixed seventh row, joint
    /// limits) at joints within their limits.
    #[test]
    fn paper_robots_are_the_product_of_elementary_transforms((chain, q) in paper_robot_and_joints()) {
        let got = chain.forward(&q).unwrap().to_homogeneous();
        let want = reference_chain(&chain, &q);
        let err = pose_error(&got, &want, length_scale(&chain, &q));
        prop_assert!(err < 1e-12, "error {err:e}, q {q:?}");
    }

    /// `link_frames` gives the prefix products, its last frame the flange.
    #[test]
    fn link_frames_are_the_prefix_products((chain, q) in chain_and_joints(8)) {
        let frames = chain.link_frames(&q);
        prop_assert_eq!(frames.len(), chain.links.len());
        let scale = length_scale(&chain, &q);
        let mut joints = q.iter();
        let mut prefix = Matrix4::identity();
        for (i, (link, frame)) in chain.links.iter().zip(&frames).enumerate() {
            let qi = if link.is_joint() { *joints.next().unwrap() } else { 0.0 };
            prefix *= reference_link(link, qi);
            let err = pose_error(&frame.to_homogeneous(), &prefix, scale);
            prop_assert!(err < 1e-12, "frame {i}: error {err:e}");
        }
        let flange = chain.forward(&q).unwrap();
        let last = frames.last().unwrap().to_homogeneous();
        prop_assert!(pose_error(&last, &flange.to_homogeneous(), scale) < 1e-13);
    }

    /// Splitting a chain anywhere: base_from_flange = base_from_middle · middle_from_flange,
    /// each part evaluated as a chain of its own with its share of the joint values.
    #[test]
    fn chains_compose_when_split((chain, q) in chain_and_joints(8), cut in 0.0..=1.0f64) {
        let k = ((chain.links.len() as f64) * cut).round() as usize;
        let head = Chain::new(chain.links[..k].to_vec());
        let tail = Chain::new(chain.links[k..].to_vec());
        let (qh, qt) = q.split_at(head.dof());
        let whole = chain.forward(&q).unwrap().to_homogeneous();
        let parts = (head.forward(qh).unwrap() * tail.forward(qt).unwrap()).to_homogeneous();
        prop_assert!(pose_error(&whole, &parts, length_scale(&chain, &q)) < 1e-12);
    }

    /// A revolute joint's value and its row's θ offset are interchangeable, as are a prismatic
    /// joint's value and its row's d (Hayati: no d, so the prismatic value changes nothing),
    /// and a whole turn of a revolute joint returns the same pose.
    #[test]
    fn joint_values_and_offsets_are_interchangeable(
        (chain, q) in chain_and_joints(6),
        j in any::<prop::sample::Index>(),
        delta in -1.0..1.0f64,
    ) {
        prop_assume!(!q.is_empty());
        let j = j.index(q.len());
        let rows: Vec<usize> = (0..chain.links.len()).filter(|&i| chain.links[i].is_joint()).collect();
        let row = rows[j];
        let scale = length_scale(&chain, &q) + delta.abs();
        let mut shifted_q = q.clone();
        shifted_q[j] += delta;
        let mut shifted_offset = chain.clone();
        let link = &mut shifted_offset.links[row];
        if let Some(p) = link.joint_parameter() {
            link.values[p] += delta;
        }
        let by_q = chain.forward(&shifted_q).unwrap().to_homogeneous();
        let by_offset = shifted_offset.forward(&q).unwrap().to_homogeneous();
        prop_assert!(pose_error(&by_q, &by_offset, scale) < 1e-12);
        let link = &chain.links[row];
        if link.joint == JointKind::Prismatic && link.model.name() == "hayati" {
            let unmoved = chain.forward(&q).unwrap().to_homogeneous();
            prop_assert!(pose_error(&by_q, &unmoved, scale) < 1e-12);
        }
        if link.joint == JointKind::Revolute {
            let mut turned = q.clone();
            turned[j] += 2.0 * PI;
            let turned = chain.forward(&turned).unwrap().to_homogeneous();
            let here = chain.forward(&q).unwrap().to_homogeneous();
            prop_assert!(pose_error(&turned, &here, scale) < 1e-12);
        }
    }

    /// The joint count and limits follow the rows with a joint, in order, and a joint vector of
    /// the wrong length or with a non-finite value is an error, not a pose.
    #[test]
    fn joints_follow_the_rows_that_have_one((chain, q) in chain_and_joints(8)) {
        let with_joint: Vec<&Link> =
            chain.links.iter().filter(|l| l.joint != JointKind::Fixed).collect();
        prop_assert_eq!(chain.dof(), with_joint.len());
        let limits: Vec<_> = with_joint.iter().map(|l| l.limits).collect();
        prop_assert_eq!(chain.joint_limits(), limits);
        for (qi, limits) in q.iter().zip(chain.joint_limits()) {
            if let Some([lo, hi]) = limits {
                prop_assert!(lo <= *qi && *qi <= hi);
            }
        }
        let mut longer = q.clone();
        longer.push(0.0);
        prop_assert_eq!(
            chain.forward(&longer),
            Err(KinematicsError::WrongJointCount { expected: q.len(), got: q.len() + 1 })
        );
        if !q.is_empty() {
            let mut bad = q.clone();
            let last = bad.len() - 1;
            bad[last] = f64::NAN;
            let refused = matches!(
                chain.forward(&bad),
                Err(KinematicsError::NonFiniteJoint { joint, .. }) if joint == q.len()
            );
            prop_assert!(refused, "a NaN joint value must be an error");
        }
    }
}

/// Every model × joint kind appears, whatever the random draws: each combination between two
/// other rows, at joint values spread over ±2π (ends of limits included).
#[test]
fn every_model_and_joint_kind_is_the_product_of_elementary_transforms() {
    let kinds = [JointKind::Revolute, JointKind::Prismatic, JointKind::Fixed];
    for model in 0..3 {
        for joint in kinds {
            let limits = match joint {
                JointKind::Fixed => None,
                _ => Some([-1.2, 2.5]),
            };
            let link = make_link(model, joint, [0.7, 0.3, -0.2, 0.4, -0.15], limits);
            let chain = Chain::new(vec![
                Link::modified_dh(-0.4, 0.1, 0.2, 0.3),
                link,
                Link::hayati(0.05, 0.25, -0.3, 0.02),
            ]);
            for step in 0..=8 {
                let v = -1.2 + 3.7 * f64::from(step) / 8.0;
                let q: Vec<f64> = (0..chain.dof()).map(|i| v - 0.5 * i as f64).collect();
                let got = chain.forward(&q).unwrap().to_homogeneous();
                let want = reference_chain(&chain, &q);
                let err = pose_error(&got, &want, 2.0);
                assert!(err < 1e-12, "{model:?} {joint:?} q {q:?}: error {err:e}");
            }
        }
    }
}
