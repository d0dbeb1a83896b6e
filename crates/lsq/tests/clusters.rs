//! The cluster-wise null-space analysis and the block-sparse normal equations on a ring of
//! arms: each arm's camera sees points on the next arm, so each edge of the ring is a cluster
//! touching the camera and the two bases.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use armcal_geometry::{Iso3, Vector3, Vector6, se3, skew};
use armcal_lsq::*;
use nalgebra::{DMatrix, Matrix2x3, Matrix3, Point3, Vector2};

/// Normalized image noise.
const SIGMA: f64 = 1e-3;
/// The camera's tangent coordinates that may be held (roll about the optical axis, depth),
/// leaving 4 free.
const CAMERA_FROZEN: [bool; 6] = [false, false, true, false, false, true];

/// xorshift64*, uniform in [−1, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        2.0 * (u as f64 / (1u64 << 53) as f64) - 1.0
    }

    fn tangent(&mut self, rot: f64, pos: f64) -> Vector6<f64> {
        Vector6::from_fn(|i, _| self.next() * if i < 3 { rot } else { pos })
    }
}

/// One image point: arm `edge`'s camera (on its flange at `flange` in its base) sees `point`
/// of the next arm's flange (at `other` in that arm's base) at `seen`.
struct Observation {
    edge: usize,
    flange: Iso3,
    other: Iso3,
    point: Vector3<f64>,
    seen: Vector2<f64>,
}

/// `K` arms on a ring. Block `2i` is arm i's base `X_i` (in the world), block `2i + 1` its
/// camera `C_i` (on its flange). The residual of an observation on edge i → j = i + 1 is the
/// projection of `P = C_i⁻¹·F⁻¹·X_i⁻¹·X_j·G·p` minus the measurement, over σ: 2 rows, 3 blocks.
///
/// Optionally one more block `d ∈ R²` seen only through `d₀ + d₁ + (X_1)ₓ` (one row): a null
/// direction `d₀ − d₁` coupled to a block that the ring determines.
struct Ring {
    arms: usize,
    groups: Vec<GroupSpec>,
    observations: Vec<Observation>,
    /// The target of the extra row, if there is one.
    extra: Option<f64>,
    clusters: Option<Vec<usize>>,
    /// Hold [`CAMERA_FROZEN`]. Steps along the other coordinates of SE(3) do not commute, so
    /// held coordinates make the reachable set depend on the path: only runs that take the
    /// same steps then agree to rounding.
    hold: bool,
    truth: Vec<Iso3>,
    start: Vec<Vec<f64>>,
    /// Time spent in `evaluate`.
    evaluation: Mutex<Duration>,
}

#[derive(Clone, Copy)]
enum Clustering {
    None,
    PerEdge,
    PerGroup,
}

impl Ring {
    fn new(arms: usize, per_edge: usize, extra: bool, seed: u64) -> Ring {
        let mut rng = Rng(seed);
        // Bases around a circle, cameras near their flange; truth and a perturbed start.
        let mut truth = Vec::new();
        for i in 0..arms {
            let angle = std::f64::consts::TAU * i as f64 / arms as f64;
            let base = Iso3::from_parts(
                nalgebra::Translation3::new(2.0 * angle.cos(), 2.0 * angle.sin(), 0.1 * rng.next()),
                nalgebra::UnitQuaternion::from_euler_angles(
                    0.1 * rng.next(),
                    0.1 * rng.next(),
                    angle,
                ),
            );
            truth.push(base);
            truth.push(se3::exp(&rng.tangent(0.3, 0.1)));
        }
        let mut start: Vec<Vec<f64>> = truth
            .iter()
            .enumerate()
            .map(|(b, t)| {
                let mut d = rng.tangent(0.02, 0.02);
                if b % 2 == 1 {
                    (0..6)
                        .filter(|k| CAMERA_FROZEN[*k])
                        .for_each(|k| d[k] = 0.0);
                }
                Se3::store(&se3::plus(t, &d))
            })
            .collect();
        let mut observations = Vec::new();
        let mut groups = Vec::new();
        for edge in 0..arms {
            let j = (edge + 1) % arms;
            for _ in 0..per_edge {
                let flange = se3::exp(&rng.tangent(0.8, 0.4));
                let other = se3::exp(&rng.tangent(0.8, 0.4));
                let z = 0.8 + 0.4 * rng.next();
                let in_camera = Vector3::new(0.3 * z * rng.next(), 0.3 * z * rng.next(), z);
                let to_camera = truth[2 * edge + 1].inverse()
                    * flange.inverse()
                    * truth[2 * edge].inverse()
                    * truth[2 * j]
                    * other;
                let point = (to_camera.inverse() * Point3::from(in_camera)).coords;
                let seen = Vector2::new(
                    in_camera.x / z + SIGMA * rng.next(),
                    in_camera.y / z + SIGMA * rng.next(),
                );
                observations.push(Observation {
                    edge,
                    flange,
                    other,
                    point,
                    seen,
                });
                groups.push(GroupSpec {
                    rows: 2,
                    blocks: vec![2 * edge + 1, 2 * edge, 2 * j],
                    loss: Loss::Trivial,
                });
            }
        }
        let extra = extra.then(|| {
            start.push(vec![0.3, -0.1]);
            groups.push(GroupSpec {
                rows: 1,
                blocks: vec![2 * arms, 2],
                loss: Loss::Trivial,
            });
            truth[2].translation.vector.x + 0.5
        });
        Ring {
            arms,
            groups,
            observations,
            extra,
            clusters: None,
            hold: false,
            truth,
            start,
            evaluation: Mutex::new(Duration::ZERO),
        }
    }

    fn clustered(mut self, clustering: Clustering) -> Ring {
        let edges = self.observations.iter().map(|o| o.edge);
        self.clusters = match clustering {
            Clustering::None => None,
            Clustering::PerEdge => Some(edges.chain(self.extra.map(|_| self.arms)).collect()),
            Clustering::PerGroup => Some((0..self.groups.len()).collect()),
        };
        self
    }

    fn holding(mut self) -> Ring {
        self.hold = true;
        self
    }

    /// The start, with base 0 fixed (at the truth) if `anchored`.
    fn blocks(&self, anchored: bool) -> Vec<ParameterBlock> {
        self.start
            .iter()
            .enumerate()
            .map(|(b, value)| {
                if b == 2 * self.arms {
                    return ParameterBlock::new("d", Arc::new(Euclidean(2)), value.clone());
                }
                let name = if b % 2 == 0 {
                    format!("base{}", b / 2)
                } else {
                    format!("camera{}", b / 2)
                };
                let mut block = ParameterBlock::new(name, Arc::new(Se3), value.clone());
                if b % 2 == 1 && self.hold {
                    block.frozen = CAMERA_FROZEN.to_vec();
                }
                if anchored && b == 0 {
                    block.fixed = true;
                    block.value = Se3::store(&self.truth[0]);
                }
                block
            })
            .collect()
    }

    fn evaluation_time(&self) -> Duration {
        *self.evaluation.lock().unwrap()
    }
}

impl Residuals for Ring {
    fn groups(&self) -> &[GroupSpec] {
        &self.groups
    }

    fn clusters(&self) -> Option<&[usize]> {
        self.clusters.as_deref()
    }

    fn evaluate(
        &self,
        b: &[ParameterBlock],
        r: &mut [f64],
        mut jacobians: Option<&mut [Vec<DMatrix<f64>>]>,
    ) -> Result<(), EvalError> {
        let started = Instant::now();
        let poses: Vec<Iso3> = (0..2 * self.arms).map(|k| Se3::load(&b[k].value)).collect();
        let identity = Matrix3::identity();
        let block = |left: Matrix3<f64>, right: Matrix3<f64>| {
            let mut m = DMatrix::zeros(3, 6);
            m.view_mut((0, 0), (3, 3)).copy_from(&left);
            m.view_mut((0, 3), (3, 3)).copy_from(&right);
            m
        };
        for (g, o) in self.observations.iter().enumerate() {
            let (i, j) = (o.edge, (o.edge + 1) % self.arms);
            let (x_i, x_j, c) = (&poses[2 * i], &poses[2 * j], &poses[2 * i + 1]);
            let w = o.other * Point3::from(o.point);
            let y = x_i.inverse() * x_j * w;
            let m = c.inverse() * o.flange.inverse();
            let p = (m * y).coords;
            r[2 * g] = (p.x / p.z - o.seen.x) / SIGMA;
            r[2 * g + 1] = (p.y / p.z - o.seen.y) / SIGMA;
            if let Some(jac) = jacobians.as_deref_mut() {
                let d = Matrix2x3::new(
                    1.0 / p.z,
                    0.0,
                    -p.x / (p.z * p.z),
                    0.0,
                    1.0 / p.z,
                    -p.y / (p.z * p.z),
                ) / SIGMA;
                let d = DMatrix::from_fn(2, 3, |a, k| d[(a, k)]);
                // C → C·Exp(δ): P → Exp(−δ)·P. X_i likewise behind C⁻¹F⁻¹. X_j → X_j·Exp(δ).
                let r_m = m.rotation.to_rotation_matrix().into_inner();
                let r_j = (m * x_i.inverse() * x_j)
                    .rotation
                    .to_rotation_matrix()
                    .into_inner();
                jac[g][0] = &d * block(skew(&p), -identity);
                jac[g][1] = &d * block(r_m * skew(&y.coords), -r_m);
                jac[g][2] = &d * block(-r_j * skew(&w.coords), r_j);
            }
        }
        if let Some(target) = self.extra {
            let row = 2 * self.observations.len();
            let d = &b[2 * self.arms].value;
            r[row] = (d[0] + d[1] + poses[2].translation.vector.x - target) / SIGMA;
            if let Some(jac) = jacobians {
                let g = self.observations.len();
                jac[g][0] = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]) / SIGMA;
                let rot = poses[2].rotation.to_rotation_matrix().into_inner();
                jac[g][1] =
                    DMatrix::from_fn(
                        1,
                        6,
                        |_, k| {
                            if k < 3 { 0.0 } else { rot[(0, k - 3)] / SIGMA }
                        },
                    );
            }
        }
        *self.evaluation.lock().unwrap() += started.elapsed();
        Ok(())
    }
}

/// Solves to working precision (no relative-decrease test), so that runs that take different
/// steps end at the same point.
fn solve(ring: &Ring, anchored: bool, linear_solver: LinearSolver) -> LmReport {
    LevenbergMarquardt::new(LmSettings {
        linear_solver,
        function_tolerance: 0.0,
        ..LmSettings::default()
    })
    .unwrap()
    .solve(ring, ring.blocks(anchored))
    .unwrap()
}

/// The largest tangent difference between the blocks of two solutions.
fn difference(a: &LmReport, b: &LmReport) -> f64 {
    a.blocks
        .iter()
        .zip(&b.blocks)
        .map(|(x, y)| {
            let mut d = vec![0.0; x.manifold.tangent_dim()];
            x.manifold.minus(&x.value, &y.value, &mut d);
            d.iter().map(|v| v.abs()).fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

fn assert_same(a: &LmReport, b: &LmReport, what: &str) {
    assert_eq!(a.status, LmStatus::Converged, "{what}: {:?}", a.termination);
    assert_eq!(b.status, LmStatus::Converged, "{what}: {:?}", b.termination);
    let d = difference(a, b);
    assert!(d < 1e-9, "{what}: solutions differ by {d:e}");
    let (ca, cb) = (
        a.covariance.as_ref().unwrap(),
        b.covariance.as_ref().unwrap(),
    );
    assert_eq!(ca.names, cb.names);
    let relative = (&ca.matrix - &cb.matrix).norm() / cb.matrix.norm();
    assert!(
        relative < 1e-8,
        "{what}: covariances differ by {relative:e}"
    );
    assert_eq!(a.null_space.len(), b.null_space.len(), "{what}");
    for (x, y) in a.null_space.iter().zip(&b.null_space) {
        assert_eq!(x.weights.len(), y.weights.len(), "{what}: {x:?} vs {y:?}");
        for (u, v) in x.weights.iter().zip(&y.weights) {
            assert!(
                u.0 == v.0 && (u.1 - v.1).abs() < 1e-9,
                "{what}: {x:?} vs {y:?}"
            );
        }
    }
}

#[test]
fn ring_jacobians_match_central_differences() {
    let ring = Ring::new(4, 3, true, 7);
    let blocks = ring.blocks(false);
    let rows: usize = ring.groups.iter().map(|g| g.rows).sum();
    let mut jac: Vec<Vec<DMatrix<f64>>> = ring
        .groups
        .iter()
        .map(|g| {
            g.blocks
                .iter()
                .map(|b| DMatrix::zeros(g.rows, blocks[*b].manifold.tangent_dim()))
                .collect()
        })
        .collect();
    let mut r0 = vec![0.0; rows];
    ring.evaluate(&blocks, &mut r0, Some(&mut jac)).unwrap();
    let h = 1e-6;
    let mut row0 = 0;
    for (g, group) in ring.groups.iter().enumerate() {
        for (slot, &b) in group.blocks.iter().enumerate() {
            for c in 0..blocks[b].manifold.tangent_dim() {
                let shifted = |s: f64| {
                    let mut moved = blocks.clone();
                    let mut d = vec![0.0; blocks[b].manifold.tangent_dim()];
                    d[c] = s;
                    blocks[b]
                        .manifold
                        .plus(&blocks[b].value, &d, &mut moved[b].value);
                    let mut r = vec![0.0; rows];
                    ring.evaluate(&moved, &mut r, None).unwrap();
                    r
                };
                let (plus, minus) = (shifted(h), shifted(-h));
                for i in 0..group.rows {
                    let fd = (plus[row0 + i] - minus[row0 + i]) / (2.0 * h);
                    let an = jac[g][slot][(i, c)];
                    assert!(
                        (fd - an).abs() < 1e-5 * (1.0 + fd.abs()),
                        "group {g} block {b} coordinate {c}: {fd} vs {an}"
                    );
                }
            }
        }
        row0 += group.rows;
    }
}

/// (a) Dense and sparse Cholesky give one solution, covariance and (empty) null space.
#[test]
fn dense_and_sparse_agree_on_an_anchored_ring() {
    let ring = Ring::new(8, 12, false, 1).clustered(Clustering::PerEdge);
    let dense = solve(&ring, true, LinearSolver::Dense);
    let sparse = solve(&ring, true, LinearSolver::Sparse);
    assert_same(&dense, &sparse, "dense vs sparse");
    assert!(dense.null_space.is_empty(), "{:?}", dense.null_space);
    // Close to the truth (noise-limited).
    let base = Se3::load(&dense.blocks[6].value);
    assert!(se3::minus(&base, &ring.truth[6]).norm() < 1e-2);
}

/// (b) Without the anchor, the 6-d gauge (moving every base by one world motion) is found in
/// both modes and the steps stay clear of it.
#[test]
fn without_an_anchor_the_gauge_is_found_and_held() {
    let ring = Ring::new(6, 12, false, 2)
        .clustered(Clustering::PerEdge)
        .holding();
    let start = ring.blocks(false);
    // Column norms of the data Jacobian at the start, in the engine's column order.
    let rows: usize = ring.groups.iter().map(|g| g.rows).sum();
    let mut jac: Vec<Vec<DMatrix<f64>>> = ring
        .groups
        .iter()
        .map(|g| g.blocks.iter().map(|_| DMatrix::zeros(g.rows, 6)).collect())
        .collect();
    ring.evaluate(&start, &mut vec![0.0; rows], Some(&mut jac))
        .unwrap();
    let mut norm2 = vec![[0.0; 6]; start.len()];
    for (group, j) in ring.groups.iter().zip(&jac) {
        for (slot, &b) in group.blocks.iter().enumerate() {
            for (c, n2) in norm2[b].iter_mut().enumerate() {
                *n2 += j[slot].column(c).norm_squared();
            }
        }
    }
    let free: Vec<Vec<usize>> = start
        .iter()
        .map(|b| (0..6).filter(|c| b.is_free(*c)).collect())
        .collect();
    let scale: Vec<f64> = (0..start.len())
        .flat_map(|b| free[b].iter().map(move |c| (b, *c)))
        .map(|(b, c)| norm2[b][c].sqrt())
        .collect();
    // The generators of the gauge in tangent coordinates: X_i·Exp(δ_i) = Exp(ξ)·X_i.
    let generators: Vec<Vec<f64>> = (0..6)
        .map(|k| {
            let xi = Vector6::from_fn(|i, _| if i == k { 1e-6 } else { 0.0 });
            (0..start.len())
                .flat_map(|b| {
                    let x = Se3::load(&start[b].value);
                    let d = se3::minus(&(se3::exp(&xi) * x), &x) / 1e-6;
                    free[b]
                        .iter()
                        .map(move |c| if b % 2 == 0 { d[*c] } else { 0.0 })
                })
                .collect()
        })
        .collect();
    for mode in [LinearSolver::Dense, LinearSolver::Sparse] {
        let report = solve(&ring, false, mode);
        assert_eq!(
            report.status,
            LmStatus::Converged,
            "{:?}",
            report.termination
        );
        assert_eq!(
            report.null_space.len(),
            6,
            "{mode:?}: {:?}",
            report.null_space
        );
        // The scaled total step, orthogonal to every scaled gauge generator (to first order:
        // the steps are in different tangent spaces).
        let step: Vec<f64> = (0..start.len())
            .flat_map(|b| {
                let mut d = vec![0.0; 6];
                Se3.minus(&report.blocks[b].value, &start[b].value, &mut d);
                free[b].iter().map(move |c| d[*c])
            })
            .zip(&scale)
            .map(|(d, s)| d * s)
            .collect();
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        for g in &generators {
            let scaled: Vec<f64> = g.iter().zip(&scale).map(|(v, s)| v * s).collect();
            let cosine = scaled.iter().zip(&step).map(|(a, b)| a * b).sum::<f64>()
                / (norm(&scaled) * norm(&step));
            assert!(
                cosine.abs() < 1e-3,
                "{mode:?}: the step moves along the gauge ({cosine:e})"
            );
        }
        // Everything else is determined: the relative base poses.
        let relative =
            |bl: &[ParameterBlock]| Se3::load(&bl[0].value).inverse() * Se3::load(&bl[4].value);
        let truth = ring.truth[0].inverse() * ring.truth[4];
        assert!(se3::minus(&relative(&report.blocks), &truth).norm() < 1e-2);
    }
    let (dense, sparse) = (
        solve(&ring, false, LinearSolver::Dense),
        solve(&ring, false, LinearSolver::Sparse),
    );
    assert_same(&dense, &sparse, "gauge, dense vs sparse");
}

/// (c) One cluster per 2-row group: no cluster determines its 10 to 16 columns, yet the ring
/// does; the analysis falls through to the dense SVD and finds nothing.
#[test]
fn clusters_deficient_alone_but_full_rank_together_find_no_null_direction() {
    let ring = Ring::new(6, 10, false, 3).clustered(Clustering::PerGroup);
    let report = solve(&ring, true, LinearSolver::Sparse);
    assert_eq!(
        report.status,
        LmStatus::Converged,
        "{:?}",
        report.termination
    );
    assert!(report.null_space.is_empty(), "{:?}", report.null_space);
    let per_edge = solve(
        &ring.clustered(Clustering::PerEdge),
        true,
        LinearSolver::Sparse,
    );
    assert_same(&report, &per_edge, "per group vs per edge");
}

/// (d) The clustering changes the cost of the analysis, not its answer: here the ring pins
/// everything but `d`, whose null direction `d₀ − d₁` comes from the SVD of its columns alone,
/// coupled to base 1 in the reduced normal equations.
#[test]
fn clustering_does_not_change_the_answer() {
    for mode in [LinearSolver::Dense, LinearSolver::Sparse] {
        let whole = Ring::new(6, 12, true, 4).clustered(Clustering::None);
        let one = solve(&whole, true, mode);
        let per_edge = solve(&whole.clustered(Clustering::PerEdge), true, mode);
        assert_same(
            &one,
            &per_edge,
            &format!("{mode:?}: one cluster vs per edge"),
        );
        assert_eq!(one.null_space.len(), 1);
        let names: Vec<&str> = one.null_space[0]
            .weights
            .iter()
            .map(|w| w.0.as_str())
            .collect();
        assert_eq!(names, ["d.0", "d.1"], "{:?}", one.null_space);
        let d = &per_edge.blocks.last().unwrap().value;
        assert!((d[0] - d[1] - 0.4).abs() < 1e-9, "d₀ − d₁ is held: {d:?}");
    }
}

/// Times the engine (the solve less the residual evaluation) on rings of 8, 16 and 32 arms
/// with 28 two-row groups per edge (32 arms: 896 groups, 314 free coordinates). Run with
/// `cargo test -p armcal-lsq --release -- --nocapture engine_time`.
#[test]
fn engine_time_on_rings() {
    for arms in [8, 16, 32] {
        for clustering in [Clustering::PerEdge, Clustering::None] {
            let ring = Ring::new(arms, 28, false, 5)
                .clustered(clustering)
                .holding();
            let started = Instant::now();
            let report = solve(&ring, true, LinearSolver::Auto);
            let total = started.elapsed();
            assert_eq!(
                report.status,
                LmStatus::Converged,
                "{:?}",
                report.termination
            );
            assert!(report.null_space.is_empty());
            let engine = total - ring.evaluation_time();
            let n = report.covariance.as_ref().map_or(0, |c| c.names.len());
            eprintln!(
                "{arms:>2} arms, {:>8}: {} groups, {n} coordinates, {} iterations: solve {:.2} ms, \
                 evaluation {:.2} ms, engine {:.2} ms ({:.3} ms per iteration)",
                match clustering {
                    Clustering::PerEdge => "per edge",
                    _ => "one",
                },
                ring.groups.len(),
                report.iterations,
                total.as_secs_f64() * 1e3,
                ring.evaluation_time().as_secs_f64() * 1e3,
                engine.as_secs_f64() * 1e3,
                engine.as_secs_f64() * 1e3 / report.iterations as f64,
            );
        }
    }
}
