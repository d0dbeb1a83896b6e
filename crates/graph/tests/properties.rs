//! Property tests of the frame graph (issue 11, item 2): random trees of frames with every kind
//! of link, composition along paths against explicit products, inverse paths, loops, the path's
//! shape, and the derivatives and the inversion (`solve_unknown`, `collapse_runs`) the solvers
//! build on.
//!
//! The reference is written here: each frame's `root_from_frame` as the product of the link
//! values down its parent chain, kept in the test's own parent table (not asked of the graph),
//! as 4×4 matrices. The unit tests in `src/lib.rs` check the same operations on one fixed graph;
//! these draw the trees.
//!
//! armcal-graph has no proptest dev-dependency (and this file is the only one this change may
//! touch in the crate), so the cases come from a seeded SplitMix64 stream: fixed seed, fixed
//! case count, and a failure names its case and the tree it drew. No shrinking.

use armcal_geometry::{Iso3, Matrix4, Vector3, Vector6, se3};
use armcal_graph::{
    FrameGraph, FrameId, GraphError, Link, RobotId, Sample, SeriesId, UnknownId, Values,
};
use armcal_kinematics::{Chain, JointKind, Link as Row};

/// The seed of every property below (change it to explore other cases).
const SEED: u64 = 0x11_0002;

// ---------------------------------------------------------------------------------------
// A small deterministic generator.

/// SplitMix64 (Steele, Lea & Flood 2014): tiny, and every seed gives a good stream.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed)
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in `0..n`.
    fn index(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            v.swap(i, self.index(i + 1));
        }
    }

    /// A rigid transform: rotation up to π about a random axis, translation within ±2 m.
    fn pose(&mut self) -> Iso3 {
        let axis = loop {
            let v = Vector3::new(
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
            );
            if (0.1..1.0).contains(&v.norm()) {
                break v.normalize();
            }
        };
        let angle = self.uniform(0.0, std::f64::consts::PI);
        let t = Vector3::new(
            self.uniform(-2.0, 2.0),
            self.uniform(-2.0, 2.0),
            self.uniform(-2.0, 2.0),
        );
        se3::exp(&se3::join(&(axis * angle), &t))
    }
}

/// Runs `property` on `cases` cases, each from its own stream; a failure names the case.
fn check(cases: u64, mut property: impl FnMut(&mut Rng) -> Result<(), String>) {
    for case in 0..cases {
        let seed = SEED ^ case.wrapping_mul(0xD1B5_4A32_D192_ED03);
        if let Err(message) = property(&mut Rng::new(seed)) {
            panic!("case {case} (stream seed {seed:#x}) failed: {message}");
        }
    }
}

macro_rules! ensure {
    ($cond:expr, $($fmt:tt)+) => {
        let holds: bool = $cond;
        if !holds {
            return Err(format!($($fmt)+));
        }
    };
}

// ---------------------------------------------------------------------------------------
// Random trees.

/// What a drawn frame tree holds, with the test's own record of its structure.
#[derive(Debug)]
struct Tree {
    graph: FrameGraph,
    values: Values,
    sample: Sample,
    /// Frame names, indexed as the test numbers frames (0 is the root).
    names: Vec<String>,
    /// The parent of each frame (none for the root) and the link's value in this sample.
    parent: Vec<Option<(usize, Iso3)>>,
    /// The kind of each frame's parent link.
    kinds: Vec<Option<Kind>>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Fixed,
    Unknown(usize),
    Chain(usize),
    Measured(usize),
}

/// A serial chain of one to three rows of random models and joint kinds.
fn random_chain(rng: &mut Rng) -> (Chain, Vec<f64>) {
    let rows = 1 + rng.index(3);
    let links: Vec<Row> = (0..rows)
        .map(|_| {
            let which = rng.index(3);
            let joint = [JointKind::Revolute, JointKind::Prismatic, JointKind::Fixed][rng.index(3)];
            let (alpha, a, d) = (
                rng.uniform(-3.0, 3.0),
                rng.uniform(-0.5, 0.5),
                rng.uniform(-0.5, 0.5),
            );
            let (theta, beta) = (rng.uniform(-3.0, 3.0), rng.uniform(-0.5, 0.5));
            let mut row = match which {
                0 => Row::dh(alpha, a, d, theta),
                1 => Row::modified_dh(alpha, a, d, theta),
                _ => Row::hayati(alpha, a, theta, beta),
            };
            row.joint = joint;
            row
        })
        .collect();
    let chain = Chain::new(links);
    let q = (0..chain.dof()).map(|_| rng.uniform(-3.0, 3.0)).collect();
    (chain, q)
}

/// A random tree of `n` frames (2 to 13) in which frame `i > 0` hangs below a random earlier
/// frame by a fixed, unknown, chain or measured link. Frames and links are declared in random
/// orders, frame names are random (some with dots, as `<robot>.flange`).
fn random_tree(rng: &mut Rng) -> Tree {
    let n = 2 + rng.index(12);
    let names: Vec<String> = (0..n)
        .map(|i| {
            if rng.index(3) == 0 {
                format!("r{}.f{i}", rng.index(100))
            } else {
                format!("frame{}_{i}", rng.index(1000))
            }
        })
        .collect();
    let mut values = Values::default();
    let mut sample = Sample::default();
    let mut parent = vec![None];
    let mut kinds = vec![None];
    let mut links = Vec::new();
    for i in 1..n {
        let p = rng.index(i);
        let (kind, link, value) = match rng.index(4) {
            0 => {
                let t = rng.pose();
                (Kind::Fixed, Link::Fixed(t), t)
            }
            1 => {
                let id = values.unknowns.len();
                let t = rng.pose();
                values.unknowns.push(t);
                (Kind::Unknown(id), Link::Unknown(UnknownId(id)), t)
            }
            2 => {
                let id = values.chains.len();
                let (chain, q) = random_chain(rng);
                let t = chain.forward(&q).unwrap();
                values.chains.push(chain);
                sample.joints.push(q);
                (Kind::Chain(id), Link::Chain(RobotId(id)), t)
            }
            _ => {
                let id = sample.measured.len();
                let t = rng.pose();
                sample.measured.push(t);
                (Kind::Measured(id), Link::Measured(SeriesId(id)), t)
            }
        };
        parent.push(Some((p, value)));
        kinds.push(Some(kind));
        links.push((names[p].clone(), names[i].clone(), link));
    }
    let mut order: Vec<usize> = (0..n).collect();
    rng.shuffle(&mut order);
    rng.shuffle(&mut links);
    let mut b = FrameGraph::builder();
    for i in order {
        b.frame(names[i].clone());
    }
    for (p, c, link) in links {
        b.link(p, c, link);
    }
    let graph = b
        .build()
        .unwrap_or_else(|e| panic!("a tree must build: {e}"));
    Tree {
        graph,
        values,
        sample,
        names,
        parent,
        kinds,
    }
}

impl Tree {
    fn id(&self, i: usize) -> FrameId {
        self.graph.frame(&self.names[i]).unwrap()
    }

    fn len(&self) -> usize {
        self.names.len()
    }

    /// Frame `i`'s ancestors in the test's numbering, from `i` up to the root.
    fn ancestors(&self, i: usize) -> Vec<usize> {
        let mut out = vec![i];
        let mut at = i;
        while let Some((p, _)) = self.parent[at] {
            out.push(p);
            at = p;
        }
        out
    }

    /// `root_from_i` as the explicit product down the parent chain.
    fn root_from(&self, i: usize) -> Matrix4<f64> {
        self.ancestors(i)
            .iter()
            .rev()
            .filter_map(|f| self.parent[*f].map(|(_, t)| t.to_homogeneous()))
            .fold(Matrix4::identity(), |acc, t| acc * t)
    }

    /// `a_from_b` from the explicit products.
    fn reference(&self, a: usize, b: usize) -> Matrix4<f64> {
        self.root_from(a).try_inverse().unwrap() * self.root_from(b)
    }

    fn transform(&self, a: usize, b: usize) -> Iso3 {
        self.graph
            .transform(self.id(a), self.id(b), &self.values, &self.sample)
            .unwrap()
    }

    /// The number of links between `a` and `b` through their lowest common ancestor.
    fn distance(&self, a: usize, b: usize) -> usize {
        let (up_a, up_b) = (self.ancestors(a), self.ancestors(b));
        let lca = up_a.iter().position(|f| up_b.contains(f)).unwrap();
        lca + up_b.iter().position(|f| *f == up_a[lca]).unwrap()
    }
}

/// The largest entry difference, translations relative to the scale of the tree (every link
/// moves at most ~3.5 m, so a path of k links reaches ~3.5·k m).
fn differs(a: &Matrix4<f64>, b: &Matrix4<f64>, links: usize) -> f64 {
    let r = (a.fixed_view::<3, 3>(0, 0) - b.fixed_view::<3, 3>(0, 0))
        .abs()
        .max();
    let t = (a.fixed_view::<3, 1>(0, 3) - b.fixed_view::<3, 1>(0, 3))
        .abs()
        .max();
    r.max(t / (3.5 * links.max(1) as f64))
}

/// Every pair of frames (all of them for small trees, a sample for larger).
fn pairs(tree: &Tree, rng: &mut Rng) -> Vec<(usize, usize)> {
    let n = tree.len();
    if n <= 7 {
        (0..n).flat_map(|a| (0..n).map(move |b| (a, b))).collect()
    } else {
        (0..40).map(|_| (rng.index(n), rng.index(n))).collect()
    }
}

// ---------------------------------------------------------------------------------------
// Properties.

/// The graph's transform between any two frames is the explicit product through the root,
/// `(root_from_a)⁻¹·root_from_b`; `compose(path)` is the same transform.
#[test]
fn composition_along_paths_is_the_explicit_product() {
    check(200, |rng| {
        let tree = random_tree(rng);
        for (a, b) in pairs(&tree, rng) {
            let got = tree.transform(a, b).to_homogeneous();
            let want = tree.reference(a, b);
            let links = tree.ancestors(a).len() + tree.ancestors(b).len();
            let err = differs(&got, &want, links);
            ensure!(
                err < 1e-12,
                "{} → {}: error {err:e}\n{tree:#?}",
                tree.names[a],
                tree.names[b]
            );
            let path = tree.graph.path(tree.id(a), tree.id(b)).unwrap();
            let composed = tree
                .graph
                .compose(&path, &tree.values, &tree.sample)
                .unwrap();
            ensure!(
                composed.to_homogeneous() == got,
                "compose(path) differs from transform"
            );
        }
        Ok(())
    });
}

/// `a_from_b · b_from_a = identity`, `a_from_a = identity` (exactly), and the path back is the
/// path there reversed, every step walked the other way.
#[test]
fn inverse_paths_give_the_inverse_transform() {
    check(200, |rng| {
        let tree = random_tree(rng);
        for (a, b) in pairs(&tree, rng) {
            let (ab, ba) = (tree.transform(a, b), tree.transform(b, a));
            let links = tree.distance(a, b);
            let err = differs(&(ab * ba).to_homogeneous(), &Matrix4::identity(), links);
            ensure!(err < 1e-12, "a_from_b · b_from_a: error {err:e}");
            let err = differs(&ba.to_homogeneous(), &ab.inverse().to_homogeneous(), links);
            ensure!(err < 1e-12, "b_from_a vs (a_from_b)⁻¹: error {err:e}");
            let there = tree.graph.path(tree.id(a), tree.id(b)).unwrap();
            let back = tree.graph.path(tree.id(b), tree.id(a)).unwrap();
            let reversed: Vec<_> = there
                .steps
                .iter()
                .rev()
                .map(|s| (s.edge, !s.forward))
                .collect();
            let back_steps: Vec<_> = back.steps.iter().map(|s| (s.edge, s.forward)).collect();
            ensure!(
                reversed == back_steps,
                "path back is not the path there reversed"
            );
            if a == b {
                ensure!(ab == Iso3::identity(), "a_from_a = {ab:?}");
                ensure!(
                    there.steps.is_empty(),
                    "a path from a frame to itself has steps"
                );
            }
        }
        Ok(())
    });
}

/// Around any loop of frames the transforms multiply to the identity: `a_from_b · b_from_c =
/// a_from_c`, and a closed walk through k random frames returns to the identity.
#[test]
fn loops_of_frames_compose_to_the_identity() {
    check(200, |rng| {
        let tree = random_tree(rng);
        let n = tree.len();
        for _ in 0..10 {
            let (a, b, c) = (rng.index(n), rng.index(n), rng.index(n));
            let two = (tree.transform(a, b) * tree.transform(b, c)).to_homogeneous();
            let one = tree.transform(a, c).to_homogeneous();
            let links = tree.distance(a, b) + tree.distance(b, c);
            let err = differs(&two, &one, links);
            ensure!(err < 1e-12, "a_from_b·b_from_c vs a_from_c: error {err:e}");
        }
        let k = 2 + rng.index(6);
        let walk: Vec<usize> = (0..k).map(|_| rng.index(n)).collect();
        let mut around = Iso3::identity();
        let mut links = 0;
        for (i, f) in walk.iter().enumerate() {
            let next = walk[(i + 1) % k];
            around *= tree.transform(*f, next);
            links += tree.distance(*f, next);
        }
        let err = differs(&around.to_homogeneous(), &Matrix4::identity(), links);
        ensure!(err < 1e-12, "loop {walk:?}: error {err:e}");
        Ok(())
    });
}

/// The path between two frames is the unique walk through their lowest common ancestor: its
/// length is the tree distance, each step continues where the previous ended, it climbs
/// before it descends, and `ancestors`/`parent` agree with the tree that was drawn.
#[test]
fn paths_go_through_the_lowest_common_ancestor() {
    check(200, |rng| {
        let tree = random_tree(rng);
        let g = &tree.graph;
        for i in 0..tree.len() {
            let want: Vec<FrameId> = tree.ancestors(i).iter().map(|f| tree.id(*f)).collect();
            ensure!(
                g.ancestors(tree.id(i)) == want,
                "ancestors of {}",
                tree.names[i]
            );
            let got = g.parent(tree.id(i)).map(|(p, _)| p);
            ensure!(
                got == tree.parent[i].map(|(p, _)| tree.id(p)),
                "parent of {}",
                tree.names[i]
            );
        }
        for (a, b) in pairs(&tree, rng) {
            let path = g.path(tree.id(a), tree.id(b)).unwrap();
            ensure!(
                path.steps.len() == tree.distance(a, b),
                "{} → {}: {} steps, distance {}",
                tree.names[a],
                tree.names[b],
                path.steps.len(),
                tree.distance(a, b)
            );
            let mut at = tree.id(a);
            let mut descending = false;
            for s in &path.steps {
                let (p, c, _) = g.edge(s.edge);
                let (start, end) = if s.forward { (p, c) } else { (c, p) };
                ensure!(start == at, "step {s:?} does not start where the path is");
                ensure!(
                    !descending || s.forward,
                    "the path climbs again after descending"
                );
                descending |= s.forward;
                at = end;
            }
            ensure!(at == tree.id(b), "the path does not end at its target");
            // The unknowns on the path are those of its steps, in order.
            let on_path: Vec<UnknownId> = path
                .steps
                .iter()
                .filter_map(|s| match g.edge(s.edge).2 {
                    Link::Unknown(id) => Some(*id),
                    _ => None,
                })
                .collect();
            ensure!(
                g.unknowns_on_path(tree.id(a), tree.id(b)).unwrap() == on_path,
                "unknowns_on_path"
            );
        }
        Ok(())
    });
}

/// Any corruption of a valid tree is refused with the frames named: a second parent (another
/// frame, or the same parent twice), a link from a frame to itself, a loop of parent links
/// (the root given a parent in its own tree), a frame linked to nothing, a link to a frame
/// never declared, a name declared twice.
#[test]
fn corrupted_trees_are_refused() {
    check(200, |rng| {
        let tree = random_tree(rng);
        let n = tree.len();
        let rebuild = |extra: &dyn Fn(&mut armcal_graph::GraphBuilder)| {
            let mut b = FrameGraph::builder();
            for name in &tree.names {
                b.frame(name.clone());
            }
            for i in 1..n {
                let (p, t) = tree.parent[i].unwrap();
                b.link(tree.names[p].clone(), tree.names[i].clone(), Link::Fixed(t));
            }
            extra(&mut b);
            b.build()
        };
        ensure!(rebuild(&|_| {}).is_ok(), "the uncorrupted copy must build");
        let child = 1 + rng.index(n - 1);
        let (first, _) = tree.parent[child].unwrap();
        // Any other frame, the child's own parent included (a duplicate link).
        let second = (child + 1 + rng.index(n - 1)) % n;
        let err = rebuild(&|b| {
            b.link(
                tree.names[second].clone(),
                tree.names[child].clone(),
                Link::Fixed(Iso3::identity()),
            );
        })
        .unwrap_err();
        ensure!(
            matches!(&err, GraphError::TwoParents { child: c, first: f, second: s }
                if *c == tree.names[child] && *f == tree.names[first] && *s == tree.names[second]),
            "a second parent: {err}"
        );
        let err = rebuild(&|b| {
            b.link(
                tree.names[child].clone(),
                tree.names[child].clone(),
                Link::Fixed(Iso3::identity()),
            );
        })
        .unwrap_err();
        let itself = &tree.names[child];
        ensure!(
            matches!(&err, GraphError::Cycle { frames } if frames.iter().all(|f| f == itself)),
            "a link from a frame to itself: {err}"
        );
        let below = rng.index(n);
        let err = rebuild(&|b| {
            b.link(
                tree.names[below].clone(),
                tree.names[0].clone(),
                Link::Fixed(Iso3::identity()),
            );
        })
        .unwrap_err();
        ensure!(
            matches!(&err, GraphError::Cycle { frames } if frames.contains(&tree.names[0])),
            "the root below frame {}: {err}",
            tree.names[below]
        );
        let err = rebuild(&|b| {
            b.frame("island");
        })
        .unwrap_err();
        ensure!(
            matches!(&err, GraphError::Disconnected { frames, .. } if frames == &["island"]),
            "an unlinked frame: {err}"
        );
        let err = rebuild(&|b| {
            b.link(
                tree.names[below].clone(),
                "nowhere",
                Link::Fixed(Iso3::identity()),
            );
        })
        .unwrap_err();
        ensure!(
            matches!(&err, GraphError::UnknownFrame { name, .. } if name == "nowhere"),
            "a link to an undeclared frame: {err}"
        );
        let twice = tree.names[rng.index(n)].clone();
        let err = rebuild(&|b| {
            b.frame(twice.clone());
        })
        .unwrap_err();
        ensure!(
            err == GraphError::DuplicateFrame(twice.clone()),
            "a name declared twice: {err}"
        );
        Ok(())
    });
}

/// The path Jacobian's transform is the path's transform, and its columns predict the change
/// of `from_from_to` under a small right perturbation of every unknown and every chain's
/// kinematic parameters on the path (central differences), whatever the mix of forward and
/// backward steps.
#[test]
fn path_jacobians_match_central_differences_on_random_trees() {
    let h = 1e-6;
    check(60, |rng| {
        let tree = random_tree(rng);
        let g = &tree.graph;
        let n = tree.len();
        let (a, b) = (rng.index(n), rng.index(n));
        let (from, to) = (tree.id(a), tree.id(b));
        let jac = g
            .transform_jacobian(from, to, &tree.values, &tree.sample, true)
            .unwrap();
        let base = tree.transform(a, b);
        ensure!(
            differs(&jac.transform.to_homogeneous(), &base.to_homogeneous(), 1) < 1e-13,
            "the Jacobian's transform differs"
        );
        let body = |v: &Values| {
            se3::log(&(base.inverse() * g.transform(from, to, v, &tree.sample).unwrap()))
        };
        let on_path = g.unknowns_on_path(from, to).unwrap();
        ensure!(
            jac.unknowns
                .iter()
                .map(|(id, _)| *id)
                .rev()
                .collect::<Vec<_>>()
                == on_path,
            "one Jacobian per unknown on the path"
        );
        for (id, m) in &jac.unknowns {
            for k in 0..6 {
                let e = Vector6::from_fn(|i, _| if i == k { h } else { 0.0 });
                let (mut plus, mut minus) = (tree.values.clone(), tree.values.clone());
                plus.unknowns[id.0] = se3::plus(&tree.values.unknowns[id.0], &e);
                minus.unknowns[id.0] = se3::plus(&tree.values.unknowns[id.0], &(-e));
                let fd = (body(&plus) - body(&minus)) / (2.0 * h);
                let err = (fd - m.column(k)).norm();
                ensure!(
                    err < 1e-6 * (1.0 + fd.norm()),
                    "unknown {id:?} column {k}: {err:e}"
                );
            }
        }
        for (robot, m) in &jac.chains {
            let kappa = tree.values.chains[robot.0].parameter_values();
            for k in 0..kappa.len() {
                let (mut plus, mut minus) = (tree.values.clone(), tree.values.clone());
                let mut kp = kappa.clone();
                kp[k] += h;
                plus.chains[robot.0].set_parameter_values(&kp).unwrap();
                kp[k] -= 2.0 * h;
                minus.chains[robot.0].set_parameter_values(&kp).unwrap();
                let fd = (body(&plus) - body(&minus)) / (2.0 * h);
                let err = (fd - m.column(k)).norm();
                ensure!(
                    err < 1e-6 * (1.0 + fd.norm()),
                    "robot {robot:?} parameter {k}: {err:e}"
                );
            }
        }
        Ok(())
    });
}

/// Inversion: on a path with exactly one unknown, `solve_unknown` recovers that unknown's
/// value from the composed transform, starting from any other value of it, whichever way the
/// path crosses its link.
#[test]
fn solve_unknown_inverts_composition() {
    let mut solved_one = 0;
    check(200, |rng| {
        let tree = random_tree(rng);
        let g = &tree.graph;
        let n = tree.len();
        let (a, b) = (rng.index(n), rng.index(n));
        let (from, to) = (tree.id(a), tree.id(b));
        let on_path = g.unknowns_on_path(from, to).unwrap();
        let wanted = tree.transform(a, b);
        let mut start = tree.values.clone();
        for t in &mut start.unknowns {
            *t = rng.pose();
        }
        let solved = g
            .solve_unknown(from, to, &start, &tree.sample, &wanted)
            .unwrap();
        let [only] = on_path.as_slice() else {
            ensure!(
                solved.is_none(),
                "{} unknowns on the path, yet one was solved",
                on_path.len()
            );
            return Ok(());
        };
        let Some((id, value)) = solved else {
            return Err("one unknown on the path, none solved".into());
        };
        ensure!(id == *only, "solved {id:?}, the path holds {only:?}");
        let err = differs(
            &value.to_homogeneous(),
            &tree.values.unknowns[id.0].to_homogeneous(),
            tree.distance(a, b),
        );
        ensure!(err < 1e-11, "recovered value: error {err:e}");
        solved_one += 1;
        Ok(())
    });
    assert!(solved_one > 40, "only {solved_one} paths with one unknown");
}

/// Collapsing the rigid runs of a path: each run's frames are rigidly connected (its
/// transform is the same for any sample), the runs cross every fixed and unknown step of the
/// path in order, and the collapsed graph with each run's composite as its unknown gives the
/// original graph's transform between the path's ends.
#[test]
fn collapsed_runs_compose_like_the_original_path() {
    check(200, |rng| {
        let tree = random_tree(rng);
        let g = &tree.graph;
        let n = tree.len();
        let (a, b) = (rng.index(n), rng.index(n));
        let (from, to) = (tree.id(a), tree.id(b));
        let path = g.path(from, to).unwrap();
        let runs = g.runs(&path);
        let rigid: Vec<_> = path
            .steps
            .iter()
            .filter(|s| matches!(g.edge(s.edge).2, Link::Fixed(_) | Link::Unknown(_)))
            .copied()
            .collect();
        let in_runs: Vec<_> = runs.iter().flat_map(|r| r.steps.iter().copied()).collect();
        ensure!(
            in_runs == rigid,
            "the runs do not cover the rigid steps in order"
        );
        // Another sample: every chain and measured link moved.
        let mut other = tree.sample.clone();
        for q in other.joints.iter_mut().flatten() {
            *q += rng.uniform(-1.0, 1.0);
        }
        for t in &mut other.measured {
            *t = rng.pose();
        }
        let mut composites = Vec::new();
        for run in &runs {
            let here = g
                .transform(run.from, run.to, &tree.values, &tree.sample)
                .unwrap();
            let there = g.transform(run.from, run.to, &tree.values, &other).unwrap();
            ensure!(here == there, "a run's transform depends on the sample");
            composites.push(here);
        }
        let (collapsed, links) = g.collapse_runs(&runs, &tree.values).unwrap();
        ensure!(links.len() == runs.len(), "one link per run");
        // Each collapsed link stores parent_from_child of the run's ends.
        let unknowns = runs
            .iter()
            .zip(&links)
            .zip(&composites)
            .map(|((run, (p, _)), t)| if *p == run.from { *t } else { t.inverse() })
            .collect();
        let values = Values {
            unknowns,
            chains: tree.values.chains.clone(),
        };
        let got = collapsed
            .transform(from, to, &values, &tree.sample)
            .unwrap();
        let err = differs(
            &got.to_homogeneous(),
            &tree.transform(a, b).to_homogeneous(),
            tree.distance(a, b),
        );
        ensure!(err < 1e-12, "collapsed path: error {err:e}");
        Ok(())
    });
}

/// The kinds drawn: every link kind appears often, so the properties above see them all.
#[test]
fn the_random_trees_hold_every_link_kind() {
    let mut seen = [0usize; 4];
    check(200, |rng| {
        for kind in random_tree(rng).kinds.iter().flatten() {
            seen[match kind {
                Kind::Fixed => 0,
                Kind::Unknown(_) => 1,
                Kind::Chain(_) => 2,
                Kind::Measured(_) => 3,
            }] += 1;
        }
        Ok(())
    });
    assert!(seen.iter().all(|&k| k > 50), "link kinds drawn: {seen:?}");
}
