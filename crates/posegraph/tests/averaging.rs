//! Rotation and translation averaging on rings, stars and random graphs of arms.

use armcal_posegraph::averaging::{
    AveragingError, RelativeRotation, RelativeTranslation, average_rotations, average_translations,
    certify_rotations, refine_rotations,
};
use nalgebra::{DMatrix, Matrix3, Rotation3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

type Edges = Vec<(usize, usize)>;

fn ring(n: usize) -> Edges {
    (0..n).map(|k| (k, (k + 1) % n)).collect()
}

fn star(n: usize) -> Edges {
    (1..n).map(|k| (0, k)).collect()
}

/// A random spanning tree plus `chords` random extra edges, some reversed or duplicated.
fn random_graph(n: usize, chords: usize, rng: &mut ChaCha8Rng) -> Edges {
    let mut edges: Edges = (1..n).map(|k| (rng.random_range(0..k), k)).collect();
    while edges.len() < n - 1 + chords {
        let (i, j) = (rng.random_range(0..n), rng.random_range(0..n));
        if i != j {
            edges.push((i, j));
        }
    }
    edges
}

fn random_rotation(rng: &mut ChaCha8Rng) -> Rotation3<f64> {
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    ));
    q.to_rotation_matrix()
}

/// A rotation by a Gaussian rotation vector of `sigma` rad per axis.
fn noise(sigma: f64, rng: &mut ChaCha8Rng) -> Rotation3<f64> {
    let v: Vector3<f64> = Vector3::from_fn(|_, _| StandardNormal.sample(rng));
    Rotation3::from_scaled_axis(v * sigma)
}

struct Truth {
    rotations: Vec<Rotation3<f64>>,
    positions: Vec<Vector3<f64>>,
}

fn truth(n: usize, rng: &mut ChaCha8Rng) -> Truth {
    Truth {
        rotations: (0..n).map(|_| random_rotation(rng)).collect(),
        positions: (0..n)
            .map(|_| Vector3::from_fn(|_, _| rng.random_range(-2.0..2.0)))
            .collect(),
    }
}

fn rotation_edges(
    truth: &Truth,
    edges: &Edges,
    sigma: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<RelativeRotation> {
    let r = &truth.rotations;
    edges
        .iter()
        .map(|&(i, j)| RelativeRotation {
            i,
            j,
            r_ij: r[i].inverse() * r[j] * noise(sigma, rng),
            weight: 1.0,
        })
        .collect()
}

fn translation_edges(truth: &Truth, edges: &Edges) -> Vec<RelativeTranslation> {
    let (r, t) = (&truth.rotations, &truth.positions);
    edges
        .iter()
        .map(|&(i, j)| RelativeTranslation {
            i,
            j,
            t_ij: r[i].inverse() * (t[j] - t[i]),
            information: Matrix3::identity(),
        })
        .collect()
}

/// The angle of `a·bᵀ` (through the quaternion: accurate near zero and π).
fn angle(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    UnitQuaternion::from_rotation_matrix(&(a * b.inverse())).angle()
}

fn max_error(estimate: &[Rotation3<f64>], truth: &[Rotation3<f64>]) -> f64 {
    estimate
        .iter()
        .zip(truth)
        .map(|(a, b)| angle(a, b))
        .fold(0.0, f64::max)
}

fn rms_error(estimate: &[Rotation3<f64>], truth: &[Rotation3<f64>]) -> f64 {
    let sum: f64 = estimate
        .iter()
        .zip(truth)
        .map(|(a, b)| angle(a, b).powi(2))
        .sum();
    (sum / estimate.len() as f64).sqrt()
}

/// The rotations chained along a breadth-first spanning tree from the anchor.
fn chain(
    nodes: usize,
    anchor: usize,
    anchor_rotation: Rotation3<f64>,
    edges: &[RelativeRotation],
) -> Vec<Rotation3<f64>> {
    let mut rotations: Vec<Option<Rotation3<f64>>> = vec![None; nodes];
    rotations[anchor] = Some(anchor_rotation);
    let mut queue = std::collections::VecDeque::from([anchor]);
    while let Some(k) = queue.pop_front() {
        let rk = rotations[k].expect("queued nodes are placed");
        for e in edges {
            let next = if e.i == k {
                Some((e.j, rk * e.r_ij))
            } else if e.j == k {
                Some((e.i, rk * e.r_ij.inverse()))
            } else {
                None
            };
            if let Some((l, rl)) = next.filter(|&(l, _)| rotations[l].is_none()) {
                rotations[l] = Some(rl);
                queue.push_back(l);
            }
        }
    }
    rotations
        .into_iter()
        .map(|r| r.expect("connected"))
        .collect()
}

#[test]
fn noise_free_graphs_recover_the_truth_and_certify() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut graphs: Vec<(&str, usize, Edges)> = vec![
        ("3-ring", 3, ring(3)),
        ("4-ring", 4, ring(4)),
        ("4-star", 4, star(4)),
        ("32-ring", 32, ring(32)),
    ];
    for n in [5, 12, 40] {
        graphs.push(("random", n, random_graph(n, n, &mut rng)));
    }
    for (name, n, graph) in &graphs {
        let truth = truth(*n, &mut rng);
        let anchor = n / 2;
        let edges = rotation_edges(&truth, graph, 0.0, &mut rng);
        let result = average_rotations(*n, anchor, truth.rotations[anchor], &edges)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            max_error(&result.rotations, &truth.rotations) < 1e-9,
            "{name}"
        );
        assert!(result.cost < 1e-18, "{name}: cost {}", result.cost);
        assert!(
            result.certificate.optimal,
            "{name}: {:?}",
            result.certificate
        );
        assert!(result.certificate.min_eigenvalue.abs() <= result.certificate.tolerance);

        let translations = translation_edges(&truth, graph);
        let positions = average_translations(
            *n,
            anchor,
            truth.positions[anchor],
            &result.rotations,
            &translations,
        )
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        for (p, t) in positions.iter().zip(&truth.positions) {
            assert!((p - t).norm() < 1e-9, "{name}: {p} vs {t}");
        }
    }
}

#[test]
fn noisy_graphs_certify_and_rings_beat_chaining() {
    let sigma = 3f64.to_radians();
    for n in [3, 4, 8, 32] {
        let (mut averaged, mut chained) = (0.0, 0.0);
        let seeds = 10;
        for seed in 0..seeds {
            let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
            let truth = truth(n, &mut rng);
            let edges = rotation_edges(&truth, &ring(n), sigma, &mut rng);
            let result = average_rotations(n, 0, truth.rotations[0], &edges).expect("valid ring");
            assert!(
                result.certificate.optimal,
                "ring {n}, seed {seed}: {:?}",
                result.certificate
            );
            assert!(
                result.iterations < 20,
                "ring {n}, seed {seed}: {} steps",
                result.iterations
            );
            averaged += rms_error(&result.rotations, &truth.rotations) / seeds as f64;
            chained += rms_error(&chain(n, 0, truth.rotations[0], &edges), &truth.rotations)
                / seeds as f64;
        }
        assert!(
            averaged < chained,
            "ring {n}: averaged {averaged} vs chained {chained}"
        );
    }
    for seed in 0..10 {
        let mut rng = ChaCha8Rng::seed_from_u64(200 + seed);
        let n = rng.random_range(4..30);
        let truth = truth(n, &mut rng);
        let edges = rotation_edges(&truth, &random_graph(n, n / 2, &mut rng), sigma, &mut rng);
        let result = average_rotations(n, 0, truth.rotations[0], &edges).expect("valid graph");
        assert!(
            result.certificate.optimal,
            "seed {seed}: {:?}",
            result.certificate
        );
    }
}

/// A 32-ring of consistent measurements (all identity) has the global minimum "all equal"
/// (cost 0) and a stationary "winding" state: node k turned by 2πk/32 about z, every edge off
/// by 11.25°. Newton started there stays there; the certificate rejects it.
#[test]
fn a_winding_state_is_stationary_and_fails_the_certificate() {
    let n = 32;
    let edges: Vec<_> = ring(n)
        .into_iter()
        .map(|(i, j)| RelativeRotation {
            i,
            j,
            r_ij: Rotation3::identity(),
            weight: 1.0,
        })
        .collect();
    let step = 2.0 * std::f64::consts::PI / n as f64;
    let winding: Vec<_> = (0..n)
        .map(|k| Rotation3::from_axis_angle(&Vector3::z_axis(), step * k as f64))
        .collect();

    let stuck = refine_rotations(0, &edges, &winding).expect("valid ring");
    let edge_cost = 4.0 * (1.0 - step.cos());
    assert!((stuck.cost - n as f64 * edge_cost).abs() < 1e-9);
    assert!(max_error(&stuck.rotations, &winding) < 1e-9);
    assert!(!stuck.certificate.optimal);
    assert!(
        stuck.certificate.min_eigenvalue < -1e-3,
        "{:?}",
        stuck.certificate
    );

    // Slightly off the winding state Newton still does not unwind: a local minimum.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let nudged: Vec<_> = winding.iter().map(|r| r * noise(0.01, &mut rng)).collect();
    let local = refine_rotations(0, &edges, &nudged).expect("valid ring");
    assert!(local.cost > 0.5 * stuck.cost, "cost {}", local.cost);
    assert!(!local.certificate.optimal);

    let global = average_rotations(n, 0, Rotation3::identity(), &edges).expect("valid ring");
    assert!(global.cost < 1e-18);
    assert!(max_error(&global.rotations, &vec![Rotation3::identity(); n]) < 1e-9);
    assert!(global.certificate.optimal);
}

/// Large noise (30° and 40° per axis) on 16-rings with chords. Strong duality fails for
/// many draws, some of them because the spectral start led Newton into a local minimum that
/// random restarts beat. The certificate fails for all of those, and a certified solution is
/// never beaten.
#[test]
fn large_noise_fails_the_certificate_which_is_never_wrong() {
    let n = 16;
    let (mut certified, mut uncertified, mut beaten) = (0, 0, 0);
    for (sigma_deg, seed) in [30.0, 40.0]
        .into_iter()
        .flat_map(|s| (0..12).map(move |k| (s, k)))
    {
        let mut rng = ChaCha8Rng::seed_from_u64(300 + seed);
        let truth = truth(n, &mut rng);
        let mut graph = ring(n);
        graph.extend((0..n / 2).map(|k| (2 * k, (2 * k + n / 2 - 1) % n)));
        let edges = rotation_edges(&truth, &graph, f64::to_radians(sigma_deg), &mut rng);
        let result = average_rotations(n, 0, truth.rotations[0], &edges).expect("valid graph");
        let best_restart = (0..8)
            .map(|_| {
                let mut start: Vec<_> = (0..n).map(|_| random_rotation(&mut rng)).collect();
                start[0] = truth.rotations[0];
                refine_rotations(0, &edges, &start)
                    .expect("valid graph")
                    .cost
            })
            .fold(f64::INFINITY, f64::min);
        let is_beaten = best_restart < result.cost * (1.0 - 1e-9);
        if result.certificate.optimal {
            assert!(
                !is_beaten,
                "{sigma_deg}°, seed {seed}: certified but beaten"
            );
            certified += 1;
        } else {
            uncertified += 1;
            beaten += usize::from(is_beaten);
        }
    }
    assert!(
        certified >= 5 && uncertified >= 8 && beaten >= 2,
        "{certified} {uncertified} {beaten}"
    );
}

/// `λ_min(Λ − R̃)` against Λ and R̃ built here from the definitions and nalgebra's symmetric
/// eigendecomposition, at the optimum and at arbitrary (non-stationary) rotations.
#[test]
fn certificate_eigenvalue_matches_an_independent_computation() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let n = 5;
    let graph = vec![
        (0, 1),
        (1, 2),
        (2, 3),
        (3, 4),
        (4, 0),
        (0, 2),
        (3, 1),
        (1, 3),
    ];
    let truth = truth(n, &mut rng);
    let mut edges = rotation_edges(&truth, &graph, 0.2, &mut rng);
    for (k, e) in edges.iter_mut().enumerate() {
        e.weight = 0.5 + k as f64;
    }
    let optimum = average_rotations(n, 0, truth.rotations[0], &edges).expect("valid graph");
    let arbitrary: Vec<_> = (0..n).map(|_| random_rotation(&mut rng)).collect();
    for rotations in [&optimum.rotations, &arbitrary] {
        let mut data = DMatrix::<f64>::zeros(3 * n, 3 * n);
        for e in &edges {
            let b = e.r_ij.matrix() * e.weight;
            let mut block = data.fixed_view_mut::<3, 3>(3 * e.i, 3 * e.j);
            block += b;
            let mut block = data.fixed_view_mut::<3, 3>(3 * e.j, 3 * e.i);
            block += b.transpose();
        }
        // Y stacks R_iᵀ; Λ_i = sym((R̃·Y·Yᵀ)_ii).
        let mut y = DMatrix::<f64>::zeros(3 * n, 3);
        for (k, r) in rotations.iter().enumerate() {
            y.fixed_view_mut::<3, 3>(3 * k, 0)
                .copy_from(&r.matrix().transpose());
        }
        let s = &data * &y * y.transpose();
        let mut m = -data.clone();
        for k in 0..n {
            let sk = s.fixed_view::<3, 3>(3 * k, 3 * k);
            let mut block = m.fixed_view_mut::<3, 3>(3 * k, 3 * k);
            block += (sk + sk.transpose()) * 0.5;
        }
        let expected = m.symmetric_eigen().eigenvalues.min();
        let certificate = certify_rotations(&edges, rotations).expect("valid input");
        assert!(
            (certificate.min_eigenvalue - expected).abs() < 1e-12 * data.norm(),
            "{} vs {expected}",
            certificate.min_eigenvalue
        );
        assert!((certificate.tolerance - 1e-9 * data.norm()).abs() < 1e-20 * data.norm());
    }
    let certificate = certify_rotations(&edges, &optimum.rotations).expect("valid input");
    assert_eq!(certificate, optimum.certificate);
    assert!(certificate.optimal);
    assert!(
        !certify_rotations(&edges, &arbitrary)
            .expect("valid input")
            .optimal
    );
}

#[test]
fn reversed_and_split_edges_average_the_same() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n = 6;
    let truth = truth(n, &mut rng);
    let edges = rotation_edges(&truth, &random_graph(n, 4, &mut rng), 0.05, &mut rng);
    let base = average_rotations(n, 2, truth.rotations[2], &edges).expect("valid graph");
    // (i, j, R, w) ≡ (j, i, Rᵀ, w) ≡ two copies (i, j, R, w/2).
    let reversed: Vec<_> = edges
        .iter()
        .map(|e| RelativeRotation {
            i: e.j,
            j: e.i,
            r_ij: e.r_ij.inverse(),
            weight: e.weight,
        })
        .collect();
    let split: Vec<_> = edges
        .iter()
        .flat_map(|e| {
            [RelativeRotation {
                weight: e.weight / 2.0,
                ..*e
            }; 2]
        })
        .collect();
    for other in [reversed, split] {
        let result = average_rotations(n, 2, truth.rotations[2], &other).expect("valid graph");
        assert!(max_error(&result.rotations, &base.rotations) < 1e-9);
        assert!((result.cost - base.cost).abs() < 1e-9);
    }
}

#[test]
fn noisy_translations_satisfy_the_normal_equations() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let n = 7;
    let truth = truth(n, &mut rng);
    let graph = random_graph(n, 5, &mut rng);
    let mut edges = translation_edges(&truth, &graph);
    for e in &mut edges {
        e.t_ij += Vector3::from_fn(|_, _| rng.random_range(-0.01..0.01));
        let l = Matrix3::from_fn(|_, _| rng.random_range(-1.0..1.0));
        e.information = l * l.transpose() + Matrix3::identity() * 0.1;
    }
    let anchor = 3;
    let t = average_translations(n, anchor, truth.positions[anchor], &truth.rotations, &edges)
        .expect("valid graph");
    assert_eq!(t[anchor], truth.positions[anchor]);
    // The gradient of Σ rᵀ·W·r with respect to every free position vanishes.
    let mut gradient = vec![Vector3::zeros(); n];
    for e in &edges {
        let ri = truth.rotations[e.i];
        let r = ri.inverse() * (t[e.j] - t[e.i]) - e.t_ij;
        let g = ri * (e.information * r);
        gradient[e.j] += g;
        gradient[e.i] -= g;
    }
    for (k, g) in gradient.iter().enumerate().filter(|&(k, _)| k != anchor) {
        assert!(g.norm() < 1e-10, "node {k}: {g}");
    }
}

/// Rank-2 information per edge (nothing along node i's z axis, say a depth the pairwise
/// calibration did not see): enough edges still pin every node, a leaf on such an edge does
/// not.
#[test]
fn rank_deficient_information() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let n = 4;
    let truth = truth(n, &mut rng);
    let flat = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0));
    // Two constraints per edge: a 4-ring (8 for 9 unknowns) needs a chord.
    let mut edges = translation_edges(&truth, &ring(n));
    edges.iter_mut().for_each(|e| e.information = flat);
    let err = average_translations(n, 0, truth.positions[0], &truth.rotations, &edges);
    assert_eq!(
        err,
        Err(AveragingError::Undetermined {
            nodes: vec![1, 2, 3]
        })
    );
    let mut edges = translation_edges(&truth, &[ring(n), vec![(0, 2)]].concat());
    edges.iter_mut().for_each(|e| e.information = flat);
    let t = average_translations(n, 0, truth.positions[0], &truth.rotations, &edges)
        .expect("the ring and a chord determine every node");
    for (p, q) in t.iter().zip(&truth.positions) {
        assert!((p - q).norm() < 1e-9);
    }

    let (n, graph) = (3, vec![(0, 1), (1, 2)]);
    let truth = self::truth(n, &mut rng);
    let mut edges = translation_edges(&truth, &graph);
    edges[1].information = flat;
    let err = average_translations(n, 0, truth.positions[0], &truth.rotations, &edges);
    assert_eq!(err, Err(AveragingError::Undetermined { nodes: vec![2] }));
    edges[0].information = Matrix3::zeros();
    let err = average_translations(n, 0, truth.positions[0], &truth.rotations, &edges);
    assert_eq!(err, Err(AveragingError::Undetermined { nodes: vec![1, 2] }));
}

#[test]
fn bad_rotation_input_is_an_error() {
    let id = Rotation3::identity();
    let edge = |i, j| RelativeRotation {
        i,
        j,
        r_ij: id,
        weight: 1.0,
    };
    let err = |nodes, anchor, edges: &[RelativeRotation]| {
        average_rotations(nodes, anchor, id, edges).expect_err("bad input")
    };
    assert_eq!(err(0, 0, &[]), AveragingError::NoNodes);
    assert_eq!(err(3, 0, &[]), AveragingError::NoEdges { nodes: 3 });
    assert_eq!(
        err(2, 2, &[edge(0, 1)]),
        AveragingError::AnchorOutOfRange {
            anchor: 2,
            nodes: 2
        }
    );
    assert_eq!(
        err(2, 0, &[edge(0, 1), edge(1, 5)]),
        AveragingError::NodeOutOfRange {
            edge: 1,
            node: 5,
            nodes: 2
        }
    );
    assert_eq!(
        err(2, 0, &[edge(1, 1)]),
        AveragingError::SelfLoop { edge: 0, node: 1 }
    );
    assert_eq!(
        err(5, 1, &[edge(0, 1), edge(3, 4)]),
        AveragingError::Disconnected {
            nodes: vec![2, 3, 4]
        }
    );
    for weight in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = RelativeRotation {
            weight,
            ..edge(0, 1)
        };
        assert!(matches!(
            err(2, 0, &[e]),
            AveragingError::InvalidWeight { edge: 0, .. }
        ));
    }
    let nan = Rotation3::from_matrix_unchecked(Matrix3::from_element(f64::NAN));
    let e = RelativeRotation {
        r_ij: nan,
        ..edge(0, 1)
    };
    assert_eq!(
        err(2, 0, &[edge(0, 1), e]),
        AveragingError::NonFiniteEdgeRotation { edge: 1 }
    );
    assert_eq!(
        average_rotations(2, 1, nan, &[edge(0, 1)]),
        Err(AveragingError::NonFiniteRotation { node: 1 })
    );
    assert_eq!(
        refine_rotations(0, &[edge(0, 1)], &[id, nan]),
        Err(AveragingError::NonFiniteRotation { node: 1 })
    );
    // Finite weights too large for the data matrix's norm.
    let huge = RelativeRotation {
        weight: 1e300,
        ..edge(0, 1)
    };
    assert!(matches!(err(2, 0, &[huge]), AveragingError::Numerical(_)));
    // Large but representable weights are fine, as is a mix of scales.
    let large = RelativeRotation {
        weight: 1e120,
        ..edge(0, 1)
    };
    let small = RelativeRotation {
        weight: 1e-120,
        ..edge(1, 2)
    };
    let result = average_rotations(3, 0, id, &[large, small]).expect("valid weights");
    assert!(result.certificate.optimal);
    assert_eq!(certify_rotations(&[], &[]), Err(AveragingError::NoNodes));
    assert!(matches!(
        certify_rotations(&[edge(0, 3)], &[id, id]),
        Err(AveragingError::NodeOutOfRange { .. })
    ));
    // The anchor alone is a graph: nothing to average.
    let alone = average_rotations(1, 0, id, &[]).expect("one node");
    assert_eq!(alone.rotations, vec![id]);
    assert!(alone.certificate.optimal);
}

#[test]
fn bad_translation_input_is_an_error() {
    let id = Rotation3::identity();
    let edge = |i, j| RelativeTranslation {
        i,
        j,
        t_ij: Vector3::x(),
        information: Matrix3::identity(),
    };
    let rotations = [id, id, id];
    let solve = |edges: &[RelativeTranslation]| {
        average_translations(3, 0, Vector3::zeros(), &rotations, edges)
    };
    assert_eq!(
        average_translations(3, 0, Vector3::zeros(), &rotations[..2], &[edge(0, 1)]),
        Err(AveragingError::RotationCount { nodes: 3, found: 2 })
    );
    assert_eq!(
        average_translations(
            2,
            0,
            Vector3::repeat(f64::NAN),
            &rotations[..2],
            &[edge(0, 1)]
        ),
        Err(AveragingError::NonFiniteAnchorTranslation)
    );
    assert_eq!(
        solve(&[edge(0, 1)]),
        Err(AveragingError::Disconnected { nodes: vec![2] })
    );
    assert_eq!(
        solve(&[edge(0, 1), edge(2, 3)]).map(|_| ()).unwrap_err(),
        AveragingError::NodeOutOfRange {
            edge: 1,
            node: 3,
            nodes: 3
        }
    );
    let nan_t = RelativeTranslation {
        t_ij: Vector3::repeat(f64::NAN),
        ..edge(1, 2)
    };
    assert_eq!(
        solve(&[edge(0, 1), nan_t]),
        Err(AveragingError::NonFiniteEdgeTranslation { edge: 1 })
    );
    let asymmetric = Matrix3::new(1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
    let indefinite = Matrix3::from_diagonal(&Vector3::new(1.0, -1e-3, 1.0));
    for information in [asymmetric, indefinite, Matrix3::from_element(f64::INFINITY)] {
        let e = RelativeTranslation {
            information,
            ..edge(1, 2)
        };
        assert_eq!(
            solve(&[edge(0, 1), e]),
            Err(AveragingError::InvalidInformation { edge: 1 })
        );
    }
    // Each finite, their sum not.
    let huge = RelativeTranslation {
        information: Matrix3::identity() * f64::MAX,
        ..edge(1, 2)
    };
    let r = solve(&[edge(0, 1), huge, huge]);
    assert!(matches!(r, Err(AveragingError::Numerical(_))), "{r:?}");
}

/// A graph, its anchor and noisy measurements, drawn from a seed.
fn problem(seed: u64) -> (usize, usize, Vec<RelativeRotation>, Rotation3<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = rng.random_range(3..12);
    let truth = truth(n, &mut rng);
    let graph = random_graph(n, rng.random_range(1..n), &mut rng);
    let edges = rotation_edges(&truth, &graph, 2f64.to_radians(), &mut rng);
    let anchor = rng.random_range(0..n);
    (n, anchor, edges, truth.rotations[anchor])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Every node's frame turned by Q (`R_i → R_i·Qᵀ`, so `R_ij → Q·R_ij·Qᵀ`) turns the
    /// solution the same way; another anchor rotation `G·R_a` moves the whole solution by G.
    #[test]
    fn invariant_under_a_change_of_frames_and_of_gauge(
        seed in 0u64..1000,
        q in prop::array::uniform3(-3.0f64..3.0),
        g in prop::array::uniform3(-3.0f64..3.0),
    ) {
        let (n, anchor, edges, anchor_rotation) = problem(seed);
        let (q, g) = (Rotation3::from_scaled_axis(q.into()), Rotation3::from_scaled_axis(g.into()));
        let base = average_rotations(n, anchor, anchor_rotation, &edges).expect("valid graph");
        prop_assert!(base.certificate.optimal);

        let turned: Vec<_> = edges
            .iter()
            .map(|e| RelativeRotation { r_ij: q * e.r_ij * q.inverse(), ..*e })
            .collect();
        let result = average_rotations(n, anchor, anchor_rotation * q.inverse(), &turned)
            .expect("valid graph");
        let expected: Vec<_> = base.rotations.iter().map(|r| r * q.inverse()).collect();
        prop_assert!(max_error(&result.rotations, &expected) < 1e-8);
        prop_assert!((result.cost - base.cost).abs() < 1e-9 * (1.0 + base.cost));

        let result = average_rotations(n, anchor, g * anchor_rotation, &edges).expect("valid graph");
        let expected: Vec<_> = base.rotations.iter().map(|r| g * r).collect();
        prop_assert!(max_error(&result.rotations, &expected) < 1e-8);
    }

    /// Renumbering the nodes renumbers the solution.
    #[test]
    fn invariant_under_relabelling(seed in 0u64..1000, shuffle in any::<u64>()) {
        let (n, anchor, edges, anchor_rotation) = problem(seed);
        let mut label: Vec<usize> = (0..n).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(shuffle);
        for k in (1..n).rev() {
            label.swap(k, rng.random_range(0..=k));
        }
        let base = average_rotations(n, anchor, anchor_rotation, &edges).expect("valid graph");
        let relabelled: Vec<_> = edges
            .iter()
            .map(|e| RelativeRotation { i: label[e.i], j: label[e.j], ..*e })
            .collect();
        let result = average_rotations(n, label[anchor], anchor_rotation, &relabelled)
            .expect("valid graph");
        let expected: Vec<_> = (0..n).map(|k| base.rotations[k]).collect();
        let found: Vec<_> = (0..n).map(|k| result.rotations[label[k]]).collect();
        prop_assert!(max_error(&found, &expected) < 1e-8);
        prop_assert!(result.certificate.optimal);
    }
}
