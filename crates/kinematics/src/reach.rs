//! A necessary condition for reaching a flange pose, cheap enough to test before IK.
//!
//! A simulation draws candidate poses and keeps those the robot reaches; most candidates are
//! out of reach, and proving that by IK (a local method with restarts) costs hundreds of
//! iterations each. [`ReachBound`] rejects most of them in a few flops, and never rejects a
//! reachable pose:
//!
//! - the **wrist point** `w` is the origin of the frame the last joint's link starts from; for
//!   a revolute last joint of a DH or Hayati link it does not move when that joint turns, so it
//!   is fixed in the flange frame and a flange pose fixes it in the base;
//! - the **shoulder circle** is where the first joint's link ends as that joint turns;
//! - the links in between keep the wrist within a distance `r_max` of the shoulder point: the
//!   sum, over the links taken singly or in adjacent pairs (whichever is smaller), of each
//!   group's longest span. A pair matters: a link length along `x_i` and the next link's offset
//!   along `z_i` are always perpendicular, so their span is `hypot(a, d)`, not `a + d`.
//!
//! A flange pose whose wrist point lies further than `r_max` from the shoulder circle is out of
//! reach. Joint limits and self-collision are not considered (the test is necessary, not
//! sufficient).

use armcal_geometry::{Iso3, Vector3};

use crate::{Chain, JointKind, Link, Motion};

/// Samples per full turn when a pair's longest span is found by scanning one joint.
const SCAN_STEPS: usize = 720;

/// See the [module documentation](self).
#[derive(Debug, Clone, PartialEq)]
pub struct ReachBound {
    /// The wrist point in the flange frame.
    wrist_in_flange: Vector3<f64>,
    /// The shoulder circle: centre, unit normal and radius (0 for a point).
    centre: Vector3<f64>,
    normal: Vector3<f64>,
    radius: f64,
    /// Longest distance from the shoulder circle to the wrist point.
    max_distance: f64,
}

impl ReachBound {
    /// The wrist point in the flange frame.
    pub fn wrist_in_flange(&self) -> Vector3<f64> {
        self.wrist_in_flange
    }

    /// The longest distance from the shoulder circle to the wrist point (m).
    pub fn max_distance(&self) -> f64 {
        self.max_distance
    }

    /// The distance of a point (base frame) from the shoulder circle.
    pub fn distance_from_shoulder(&self, p: &Vector3<f64>) -> f64 {
        let v = p - self.centre;
        let along = v.dot(&self.normal);
        let across = (v - self.normal * along).norm();
        along.hypot(across - self.radius)
    }

    /// Whether the flange might reach `base_from_flange`: `false` proves it cannot.
    pub fn may_reach(&self, base_from_flange: &Iso3) -> bool {
        let wrist = base_from_flange * nalgebra::Point3::from(self.wrist_in_flange);
        self.within(self.distance_from_shoulder(&wrist.coords))
    }

    /// Whether some flange pose might put a point at `p` (base frame) that lies `offset` from
    /// the wrist point, in any orientation: `false` proves no pose can.
    pub fn may_reach_point(&self, p: &Vector3<f64>, offset: f64) -> bool {
        self.within(self.distance_from_shoulder(p) - offset)
    }

    fn within(&self, distance: f64) -> bool {
        // Rounding slack only: the bound itself is already conservative.
        distance <= self.max_distance * (1.0 + 1e-9) + 1e-12
    }
}

impl Chain {
    /// The [`ReachBound`] of this chain (see [`crate::reach`]).
    ///
    /// ```
    /// use armcal_kinematics::testing::reinovo_table1;
    ///
    /// let robot = reinovo_table1();
    /// let bound = robot.reach_bound();
    /// let reachable = robot.forward(&[0.3, 0.8, -0.4, 1.1, 0.6, -0.9])?;
    /// assert!(bound.may_reach(&reachable));
    /// let far = armcal_geometry::Iso3::translation(1.5, 0.0, 0.2);
    /// assert!(!bound.may_reach(&far));
    /// # Ok::<(), armcal_kinematics::KinematicsError>(())
    /// ```
    pub fn reach_bound(&self) -> ReachBound {
        let joints: Vec<usize> = (0..self.links.len())
            .filter(|&i| self.links[i].is_joint())
            .collect();
        let compose = |range: std::ops::Range<usize>| {
            self.links[range]
                .iter()
                .fold(Iso3::identity(), |t, l| t * l.transform(0.0))
        };
        let n = self.links.len();
        // Without two joints there is nothing in between to bound: the flange itself is the
        // wrist and its distance from the base origin is bounded by every link's span.
        let (Some(&first), Some(&last)) = (joints.first(), joints.last()) else {
            return self.whole_chain_bound();
        };
        if first == last {
            return self.whole_chain_bound();
        }
        let before_first = compose(0..first);
        let after_last = compose(last + 1..n);

        // The wrist point, if the last joint leaves it fixed in the flange.
        let wrist_at = |q: f64| {
            (self.links[last].transform(q) * after_last)
                .inverse()
                .translation
                .vector
        };
        let (mut wrist_in_flange, mut inner_end) = (wrist_at(0.0), last);
        if self.links[last].joint != JointKind::Revolute
            || (wrist_at(1.0) - wrist_in_flange).norm() > 1e-12
        {
            wrist_in_flange = Vector3::zeros();
            inner_end = n;
        }

        // The shoulder circle through three positions of the first joint.
        let (centre, normal, radius, inner_start) =
            if self.links[first].joint == JointKind::Revolute {
                let at = |q: f64| {
                    (before_first * self.links[first].transform(q))
                        .translation
                        .vector
                };
                let third = 2.0 * std::f64::consts::PI / 3.0;
                let (p0, p1, p2) = (at(0.0), at(third), at(2.0 * third));
                let centre = (p0 + p1 + p2) / 3.0;
                let normal = (p1 - p0).cross(&(p2 - p0));
                let radius = (p0 - centre).norm();
                if normal.norm() > 1e-12 * (1.0 + radius * radius) {
                    (centre, normal.normalize(), radius, first + 1)
                } else {
                    (centre, Vector3::z(), 0.0, first + 1)
                }
            } else {
                let origin = before_first.translation.vector;
                (origin, Vector3::z(), 0.0, first)
            };

        ReachBound {
            wrist_in_flange,
            centre,
            normal,
            radius,
            max_distance: span_bound(&self.links[inner_start..inner_end]),
        }
    }

    /// The bound that treats the whole chain as the span between base origin and flange.
    fn whole_chain_bound(&self) -> ReachBound {
        ReachBound {
            wrist_in_flange: Vector3::zeros(),
            centre: Vector3::zeros(),
            normal: Vector3::z(),
            radius: 0.0,
            max_distance: span_bound(&self.links),
        }
    }
}

/// An upper bound of the distance between the first link's parent origin and the last link's
/// child origin, over all joint values: links grouped singly or in adjacent pairs, the
/// grouping that gives the smallest sum (dynamic programming over the chain).
fn span_bound(links: &[Link]) -> f64 {
    let mut best = vec![0.0; links.len() + 1];
    for i in 1..=links.len() {
        best[i] = best[i - 1] + single_span(&links[i - 1]);
        if i >= 2 {
            let pair = best[i - 2] + pair_span(&links[i - 2], &links[i - 1]);
            best[i] = best[i].min(pair);
        }
    }
    best[links.len()]
}

/// The longest translation of one link over its joint's range.
fn single_span(link: &Link) -> f64 {
    match link.joint {
        // A rotation about the link's joint axis leaves the translation's length unchanged.
        JointKind::Revolute | JointKind::Fixed => link.transform(0.0).translation.vector.norm(),
        // |t(q)| is convex in q: the longest is at a limit.
        JointKind::Prismatic => match link.limits {
            Some([lo, hi]) => link
                .transform(lo)
                .translation
                .vector
                .norm()
                .max(link.transform(hi).translation.vector.norm()),
            None => f64::INFINITY,
        },
    }
}

impl Link {
    /// Whether the joint's rotation is about an axis through the parent's origin: the origin
    /// does not translate and only rotations come before the joint's factor (DH and Hayati).
    fn joint_turns_about_parent_origin(&self) -> bool {
        let Some(p) = self.joint_parameter() else {
            return false;
        };
        let factors = self.model.factors();
        let Some(at) = factors.iter().position(|f| f.parameter == p) else {
            return false;
        };
        self.model.origin().translation.vector == Vector3::zeros()
            && factors[..=at].iter().all(|f| f.motion == Motion::Rotation)
    }
}

/// The longest span of two adjacent links, `max |L₁(q₁)·L₂(q₂)·0|`, when it can be found by
/// scanning the second joint alone; otherwise the sum of the single spans.
fn pair_span(first: &Link, second: &Link) -> f64 {
    let singles = single_span(first) + single_span(second);
    // The first link's own joint turns everything after it about its z axis, which keeps
    // lengths measured from its parent origin, when that rotation comes first in the link.
    let leading_rotation = match first.joint {
        JointKind::Fixed => true,
        JointKind::Revolute => first.joint_turns_about_parent_origin(),
        JointKind::Prismatic => false,
    };
    if !leading_rotation {
        return singles;
    }
    let head = first.transform(0.0);
    let span = |q: f64| (head * second.transform(q)).translation.vector.norm();
    let scanned = match second.joint {
        JointKind::Fixed => return span(0.0).min(singles),
        JointKind::Prismatic => return singles,
        JointKind::Revolute => {
            let [lo, hi] = second
                .limits
                .filter(|[lo, hi]| hi - lo < 2.0 * std::f64::consts::PI)
                .unwrap_or([-std::f64::consts::PI, std::f64::consts::PI]);
            let step = (hi - lo) / SCAN_STEPS as f64;
            let best = (0..=SCAN_STEPS)
                .map(|k| span(lo + step * k as f64))
                .fold(0.0, f64::max);
            // Between samples the span changes no faster than the turning point moves:
            // at most |t₂|·step/2 above the best sample.
            best + single_span(second) * step / 2.0
        }
    };
    scanned.min(singles)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::reinovo_table1;
    use proptest::prelude::*;

    fn random_chain(models: &[u8], values: &[f64]) -> Chain {
        let links = models
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let v = &values[4 * i..4 * i + 4];
                let link = match m % 3 {
                    0 => Link::dh(v[0], v[1], v[2], v[3]),
                    1 => Link::modified_dh(v[0], v[1], v[2], v[3]),
                    _ => Link::hayati(v[0], v[1], v[3], v[2]),
                };
                match m / 3 {
                    0 => link,
                    1 => link.with_limits(-1.5, 2.0),
                    2 => link.fixed(),
                    _ => {
                        let mut slider = link.with_limits(-0.3, 0.4);
                        slider.joint = JointKind::Prismatic;
                        slider
                    }
                }
            })
            .collect();
        Chain::new(links)
    }

    proptest! {
        // The bound is a necessary condition: every pose the chain takes passes it.
        #[test]
        fn every_reached_pose_passes(
            models in proptest::collection::vec(0u8..12, 1..8),
            values in proptest::collection::vec(-1.0f64..1.0, 32),
            q in proptest::collection::vec(-1.5f64..2.0, 8),
        ) {
            let mut chain = random_chain(&models, &values);
            // Prismatic joints within their limits.
            let mut qs = q.clone();
            for (k, link) in chain.links.iter_mut().filter(|l| l.is_joint()).enumerate() {
                if link.joint == JointKind::Prismatic {
                    qs[k] = qs[k].clamp(-0.3, 0.4);
                }
            }
            let bound = chain.reach_bound();
            let pose = chain.forward(&qs[..chain.dof()]).unwrap();
            prop_assert!(bound.may_reach(&pose), "{:?}", bound);
        }
    }

    #[test]
    fn the_reinovo_wrist_bound_is_tight() {
        let robot = reinovo_table1();
        let bound = robot.reach_bound();
        // Upper arm 287.8 mm, forearm hypot(121.4, 312.3) = 335.1 mm, wrist offsets ~3 mm.
        assert!(
            (0.622..0.632).contains(&bound.max_distance()),
            "{}",
            bound.max_distance()
        );
        // The wrist point sits behind the flange along the last joint axis and off it by a6.
        let w = bound.wrist_in_flange();
        assert!(
            (w.norm() - 0.06_f64.hypot(0.1237 + 0.0022)).abs() < 0.002,
            "{w}"
        );
        // Reached poses pass; a pose with its wrist 5 mm beyond the bound fails.
        let mut worst: f64 = 0.0;
        let mut state = 7_u64;
        for _ in 0..2000 {
            let q: Vec<f64> = (0..6)
                .map(|_| {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
                    ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 5.9
                })
                .collect();
            let pose = robot.forward(&q).unwrap();
            assert!(bound.may_reach(&pose));
            let wrist = pose * nalgebra::Point3::from(w);
            worst = worst.max(bound.distance_from_shoulder(&wrist.coords));
        }
        assert!(bound.max_distance() - worst < 0.01, "{worst}");
        let stretched = Iso3::translation(0.0, 0.0, 0.1365 + bound.max_distance() + 0.005)
            * Iso3::translation(-w.x, -w.y, -w.z);
        assert!(!bound.may_reach(&stretched));
    }

    #[test]
    fn point_check_allows_for_the_offset() {
        let robot = reinovo_table1();
        let bound = robot.reach_bound();
        let p = Vector3::new(0.0, 0.0, 0.1365 + bound.max_distance() + 0.05);
        assert!(!bound.may_reach_point(&p, 0.0));
        assert!(bound.may_reach_point(&p, 0.06));
    }

    #[test]
    fn unlimited_prismatic_joints_bound_nothing() {
        let mut slider = Link::dh(0.0, 0.0, 0.1, 0.0);
        slider.joint = JointKind::Prismatic;
        let chain = Chain::new(vec![
            Link::dh(0.0, 0.2, 0.0, 0.0),
            slider,
            Link::dh(0.0, 0.1, 0.0, 0.0),
        ]);
        let bound = chain.reach_bound();
        assert!(bound.may_reach(&Iso3::translation(100.0, 0.0, 0.0)));
    }
}
