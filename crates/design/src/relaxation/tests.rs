use super::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn gram(factors: &[DMatrix<f64>], fixed: Option<&DMatrix<f64>>, idx: &[usize]) -> DMatrix<f64> {
    let n = factors[0].ncols();
    let mut m = fixed.map_or_else(|| DMatrix::zeros(n, n), |a| a.tr_mul(a));
    for &i in idx {
        m += factors[i].tr_mul(&factors[i]);
    }
    m
}

fn weighted(factors: &[DMatrix<f64>], fixed: Option<&DMatrix<f64>>, w: &[f64]) -> DMatrix<f64> {
    let n = factors[0].ncols();
    let mut m = fixed.map_or_else(|| DMatrix::zeros(n, n), |a| a.tr_mul(a));
    for (a, &wi) in factors.iter().zip(w) {
        m += a.tr_mul(a) * wi;
    }
    m
}

fn logdet(m: &DMatrix<f64>) -> f64 {
    m.clone().cholesky().map_or(f64::NEG_INFINITY, |c| {
        c.l().diagonal().iter().map(|v| 2.0 * v.ln()).sum()
    })
}

fn lin_crit(m: &DMatrix<f64>, k: &DMatrix<f64>) -> f64 {
    m.clone()
        .cholesky()
        .map_or(f64::INFINITY, |c| k.dot(&c.solve(k)))
}

fn subsets(n: usize, k: usize) -> Vec<Vec<usize>> {
    fn rec(start: usize, n: usize, k: usize, cur: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if cur.len() == k {
            out.push(cur.clone());
            return;
        }
        for i in start..n {
            cur.push(i);
            rec(i + 1, n, k, cur, out);
            cur.pop();
        }
    }
    let mut out = Vec::new();
    rec(0, n, k, &mut Vec::new(), &mut out);
    out
}

fn random_factors(rng: &mut ChaCha8Rng, big: usize, r: usize, n: usize) -> Vec<DMatrix<f64>> {
    // Columns in wildly different units, as whitened calibration Jacobians are.
    let colscale: Vec<f64> = (0..n).map(|j| 10f64.powi(j as i32 + 2)).collect();
    (0..big)
        .map(|_| DMatrix::from_fn(r, n, |_, j| rng.random_range(-1.0..1.0) * colscale[j]))
        .collect()
}

fn rel_close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs()).max(1.0)
}

/// First-order optimality with box constraints: max d_i over w_i < 1 must not exceed
/// min d_i over w_i > 0 (interior candidates share d_i = λ).
fn check_kkt(w: &[f64], d: &[f64]) {
    let eps = 1e-3;
    let lo = w
        .iter()
        .zip(d)
        .filter(|(wi, _)| **wi < 1.0 - eps)
        .map(|(_, di)| *di)
        .fold(f64::NEG_INFINITY, f64::max);
    let hi = w
        .iter()
        .zip(d)
        .filter(|(wi, _)| **wi > eps)
        .map(|(_, di)| *di)
        .fold(f64::INFINITY, f64::min);
    assert!(
        lo <= hi + 1e-3 * hi.abs().max(lo.abs()),
        "KKT violated: max d over w<1 = {lo}, min d over w>0 = {hi}; w = {w:?}, d = {d:?}"
    );
}

fn poly_factors(deg: usize) -> Vec<DMatrix<f64>> {
    (0..=10)
        .map(|s| {
            let x = -1.0 + 0.2 * s as f64;
            DMatrix::from_fn(1, deg + 1, |_, p| x.powi(p as i32))
        })
        .collect()
}

#[test]
fn linear_regression_d_optimum_is_the_endpoints() {
    let f = poly_factors(1);
    let r = relax(&f, None, 2.0, &Objective::D).unwrap();
    assert!((r.weights[0] - 1.0).abs() < 1e-5 && (r.weights[10] - 1.0).abs() < 1e-5);
    assert!(
        r.weights[1..10].iter().all(|w| *w < 1e-5),
        "{:?}",
        r.weights
    );
    let best = subsets(11, 2)
        .iter()
        .map(|s| logdet(&gram(&f, None, s)))
        .fold(f64::NEG_INFINITY, f64::max);
    assert!((r.value - best).abs() < 1e-6, "{} vs {best}", r.value);
    assert!((r.value - 4f64.ln()).abs() < 1e-6);
    assert!(rel_close(r.value, r.solver_value, 1e-6));
}

#[test]
fn quadratic_regression_d_support() {
    let f = poly_factors(2);
    let r = relax(&f, None, 3.0, &Objective::D).unwrap();
    assert_eq!(round(&r.weights, 3), vec![0, 5, 10], "{:?}", r.weights);
    for i in [0, 5, 10] {
        assert!((r.weights[i] - 1.0).abs() < 1e-4, "{:?}", r.weights);
    }
    let best = subsets(11, 3)
        .iter()
        .map(|s| logdet(&gram(&f, None, s)))
        .fold(f64::NEG_INFINITY, f64::max);
    assert!((r.value - best).abs() < 1e-6);
    assert!(rel_close(r.value, r.solver_value, 1e-6));
}

#[test]
fn relaxation_bounds_every_exact_design() {
    for seed in 0..5 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let f = random_factors(&mut rng, 12, 2, 4);
        let subs = subsets(12, 4);
        let c = DMatrix::from_fn(4, 1, |_, _| rng.random_range(-1.0..1.0));
        let eye = DMatrix::identity(4, 4);

        let rd = relax(&f, None, 4.0, &Objective::D).unwrap();
        let best_d = subs
            .iter()
            .map(|s| logdet(&gram(&f, None, s)))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            rd.value >= best_d - 1e-7 * best_d.abs(),
            "seed {seed}: {} < {best_d}",
            rd.value
        );
        assert!(
            rel_close(rd.value, rd.solver_value, 1e-6),
            "{} vs {}",
            rd.value,
            rd.solver_value
        );
        assert!((rd.weights.iter().sum::<f64>() - 4.0).abs() < 1e-6);
        assert!(
            (rd.value - logdet(&weighted(&f, None, &rd.weights))).abs() < 1e-9 * rd.value.abs()
        );

        for k in [eye, c] {
            let rl = relax(&f, None, 4.0, &Objective::Linear(k.clone())).unwrap();
            let best = subs
                .iter()
                .map(|s| lin_crit(&gram(&f, None, s), &k))
                .fold(f64::INFINITY, f64::min);
            assert!(
                rl.value <= best * (1.0 + 1e-7),
                "seed {seed}: {} > {best}",
                rl.value
            );
            assert!(
                rel_close(rl.value, rl.solver_value, 1e-6),
                "{} vs {}",
                rl.value,
                rl.solver_value
            );
            assert!(rel_close(
                rl.value,
                lin_crit(&weighted(&f, None, &rl.weights), &k),
                1e-9
            ));
        }
    }
}

/// Sensitivities of the caller's unscaled problem at `w`.
fn sens(f: &[DMatrix<f64>], prior: Option<&DMatrix<f64>>, w: &[f64], obj: &Objective) -> Vec<f64> {
    let m = weighted(f, prior, w);
    match obj {
        Objective::D => {
            let minv = m.try_inverse().unwrap();
            f.iter()
                .map(|a| (a * &minv * a.transpose()).trace())
                .collect()
        }
        Objective::Linear(k) => {
            let g = m.cholesky().unwrap().solve(k); // M⁻¹K
            f.iter().map(|a| (a * &g).norm_squared()).collect()
        }
    }
}

#[test]
fn optimality_conditions_hold() {
    for seed in 10..14 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let f = random_factors(&mut rng, 30, 2, 5);
        let prior = (seed % 2 == 0).then(|| {
            DMatrix::from_fn(5, 5, |i, j| {
                if i == j {
                    30.0 * 10f64.powi(j as i32 + 2)
                } else {
                    0.0
                }
            })
        });
        let kmat = DMatrix::from_fn(5, 2, |_, j| {
            rng.random_range(-1.0..1.0) * 10f64.powi(-(j as i32))
        });
        for obj in [Objective::D, Objective::Linear(kmat)] {
            let r = relax(&f, prior.as_ref(), 6.0, &obj).unwrap();
            check_kkt(&r.weights, &sens(&f, prior.as_ref(), &r.weights, &obj));
        }
    }
}

#[test]
fn working_set_matches_full_solve() {
    let n_cand = 200;
    for seed in 30..34 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let f = random_factors(&mut rng, n_cand, 2, 5);
        let prior = (seed % 2 == 1).then(|| {
            DMatrix::from_fn(2, 5, |_, j| {
                rng.random_range(-1.0..1.0) * 10f64.powi(j as i32 + 2)
            })
        });
        let c = DMatrix::from_fn(5, 1, |_, _| rng.random_range(-1.0..1.0));
        for obj in [
            Objective::D,
            Objective::Linear(DMatrix::identity(5, 5)),
            Objective::Linear(c),
        ] {
            let p = prior.as_ref();
            let full = relax_impl(&f, p, 6.0, &obj, Some((0..n_cand).collect())).unwrap();
            let auto = relax(&f, p, 6.0, &obj).unwrap();
            // A deliberately poor start forces several rounds of adding violators.
            let poor = relax_impl(&f, p, 6.0, &obj, Some((0..8).collect())).unwrap();
            for r in [&full, &auto, &poor] {
                assert!(
                    rel_close(r.value, full.value, 1e-6),
                    "seed {seed} {obj:?}: {} vs full {}",
                    r.value,
                    full.value
                );
                assert!(rel_close(r.value, r.solver_value, 1e-6));
                assert!((r.weights.iter().sum::<f64>() - 6.0).abs() < 1e-6);
                check_kkt(&r.weights, &sens(&f, p, &r.weights, &obj));
            }
        }
    }
}

#[test]
fn fractional_k() {
    let f = poly_factors(1);
    let r2 = relax(&f, None, 2.0, &Objective::D).unwrap();
    let r = relax(&f, None, 2.5, &Objective::D).unwrap();
    assert!((r.weights.iter().sum::<f64>() - 2.5).abs() < 1e-6);
    assert!(r.value > r2.value);
    check_kkt(&r.weights, &sens(&f, None, &r.weights, &Objective::D));
}

#[test]
fn kkt_check_can_fail() {
    // Guards against a vacuous check: a non-optimal design must be rejected.
    let f = poly_factors(1);
    let mut w = vec![0.0; 11];
    w[4] = 1.0;
    w[6] = 1.0;
    let m = weighted(&f, None, &w);
    let minv = m.try_inverse().unwrap();
    let d: Vec<f64> = f
        .iter()
        .map(|a| (a * &minv * a.transpose()).trace())
        .collect();
    let r = std::panic::catch_unwind(|| check_kkt(&w, &d));
    assert!(r.is_err());
}

#[test]
fn scaling_is_undone() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let f = random_factors(&mut rng, 15, 3, 4);
    let s = 1e-3;
    let fs: Vec<DMatrix<f64>> = f.iter().map(|a| a * s).collect();
    let r1 = relax(&f, None, 5.0, &Objective::D).unwrap();
    let r2 = relax(&fs, None, 5.0, &Objective::D).unwrap();
    assert!((r2.value - (r1.value + 8.0 * s.ln())).abs() < 1e-6);
    let k = DMatrix::identity(4, 4);
    let l1 = relax(&f, None, 5.0, &Objective::Linear(k.clone())).unwrap();
    let l2 = relax(&fs, None, 5.0, &Objective::Linear(k)).unwrap();
    assert!(rel_close(l2.value, l1.value / (s * s), 1e-6));
}

#[test]
fn tall_factors_are_reduced_consistently() {
    // r_i > n exercises the QR reduction.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let f = random_factors(&mut rng, 10, 6, 3);
    let r = relax(&f, None, 3.0, &Objective::D).unwrap();
    assert!((r.value - logdet(&weighted(&f, None, &r.weights))).abs() < 1e-9 * r.value.abs());
    assert!(rel_close(r.value, r.solver_value, 1e-6));
    let best = subsets(10, 3)
        .iter()
        .map(|s| logdet(&gram(&f, None, s)))
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(r.value >= best - 1e-7 * best.abs());
}

#[test]
fn prior_increases_information() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let f = random_factors(&mut rng, 12, 2, 4);
    let prior = DMatrix::from_fn(3, 4, |_, j| {
        rng.random_range(-1.0..1.0) * 10f64.powi(j as i32 + 2)
    });
    let without = relax(&f, None, 4.0, &Objective::D).unwrap();
    let with = relax(&f, Some(&prior), 4.0, &Objective::D).unwrap();
    assert!(with.value > without.value);
    assert!(rel_close(with.value, with.solver_value, 1e-6));
    assert!(
        (with.value - logdet(&weighted(&f, Some(&prior), &with.weights))).abs()
            < 1e-9 * with.value.abs()
    );
    let best = subsets(12, 4)
        .iter()
        .map(|s| logdet(&gram(&f, Some(&prior), s)))
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(with.value >= best - 1e-7 * best.abs());

    let k = DMatrix::identity(4, 4);
    let lw = relax(&f, Some(&prior), 4.0, &Objective::Linear(k.clone())).unwrap();
    let lo = relax(&f, None, 4.0, &Objective::Linear(k)).unwrap();
    assert!(lw.value < lo.value);
    assert!(rel_close(lw.value, lw.solver_value, 1e-6));
}

#[test]
fn prior_makes_unidentifiable_candidates_usable() {
    // Candidates never see parameter 2; only the prior does.
    let f: Vec<DMatrix<f64>> = (0..6)
        .map(|i| DMatrix::from_row_slice(1, 3, &[1.0, i as f64 - 2.5, 0.0]))
        .collect();
    assert!(matches!(
        relax(&f, None, 2.0, &Objective::D),
        Err(RelaxationError::Input(_))
    ));
    let prior = DMatrix::from_row_slice(1, 3, &[0.0, 0.0, 2.0]);
    let r = relax(&f, Some(&prior), 2.0, &Objective::D).unwrap();
    assert_eq!(round(&r.weights, 2), vec![0, 5]);
    assert!(rel_close(
        r.value,
        logdet(&gram(&f, Some(&prior), &[0, 5])),
        1e-6
    ));
    // A c objective on the identifiable slope needs no prior (singular M, K in its range).
    let c = DMatrix::from_column_slice(3, 1, &[0.0, 1.0, 0.0]);
    let rc = relax(&f, None, 2.0, &Objective::Linear(c)).unwrap();
    assert!(rel_close(rc.value, 2.0 / 25.0, 1e-5), "{}", rc.value);
    assert!(rel_close(rc.value, rc.solver_value, 1e-5));
}

#[test]
fn bad_inputs_are_errors() {
    let f = poly_factors(1);
    for k in [0.0, -1.0, 12.0, f64::NAN] {
        assert!(matches!(
            relax(&f, None, k, &Objective::D),
            Err(RelaxationError::Input(_))
        ));
    }
    assert!(matches!(
        relax(&[], None, 1.0, &Objective::D),
        Err(RelaxationError::Input(_))
    ));
    let mut g = f.clone();
    g[3] = DMatrix::zeros(1, 3);
    assert!(matches!(
        relax(&g, None, 2.0, &Objective::D),
        Err(RelaxationError::Input(_))
    ));
    let bad_prior = DMatrix::zeros(2, 5);
    assert!(matches!(
        relax(&f, Some(&bad_prior), 2.0, &Objective::D),
        Err(RelaxationError::Input(_))
    ));
    let bad_k = DMatrix::identity(3, 3);
    assert!(matches!(
        relax(&f, None, 2.0, &Objective::Linear(bad_k)),
        Err(RelaxationError::Input(_))
    ));
    assert!(matches!(
        relax(&f, None, 2.0, &Objective::Linear(DMatrix::zeros(2, 1))),
        Err(RelaxationError::Input(_))
    ));
    // All-zero candidates: nothing is identifiable.
    let z = vec![DMatrix::zeros(1, 2); 4];
    assert!(relax(&z, None, 2.0, &Objective::D).is_err());
    // k = N is feasible (all weights 1).
    let r = relax(&f, None, 11.0, &Objective::D).unwrap();
    assert!(r.weights.iter().all(|w| (w - 1.0).abs() < 1e-6));
}

#[test]
fn round_takes_largest_with_index_ties() {
    assert_eq!(round(&[0.2, 0.9, 0.5, 0.9, f64::NAN], 3), vec![1, 2, 3]);
    assert_eq!(round(&[0.5, 0.5, 0.5], 2), vec![0, 1]);
    assert_eq!(round(&[0.1, 0.2], 5), vec![0, 1]);
    assert!(round(&[0.3], 0).is_empty());
}

/// Timing: `cargo test --release -p armcal-design --lib relaxation::tests::timing -- --ignored --nocapture`.
#[test]
#[ignore]
fn timing() {
    for big in [500, 2000] {
        let mut rng = ChaCha8Rng::seed_from_u64(big as u64);
        let f: Vec<DMatrix<f64>> = (0..big)
            .map(|_| {
                DMatrix::from_fn(8, 10, |_, j| {
                    rng.random_range(-1.0..1.0) * 10f64.powi(j as i32 % 4 + 3)
                })
            })
            .collect();
        for obj in [Objective::D, Objective::Linear(DMatrix::identity(10, 10))] {
            let t = std::time::Instant::now();
            let r = relax(&f, None, 7.0, &obj).unwrap();
            println!(
                "N={big} {:?}: {:.3}s, {} iterations, value {} solver {}",
                if obj == Objective::D { "D" } else { "A" },
                t.elapsed().as_secs_f64(),
                r.iterations,
                r.value,
                r.solver_value
            );
        }
    }
}
