//! The working set: sensitivities, the optimality test for excluded candidates and the
//! first-order pass that picks the first working set.

use nalgebra::DMatrix;

use super::scaled::Scaled;

/// Relative slack allowed when testing an excluded candidate against the optimality conditions.
const KKT_TOL: f64 = 1e-6;

/// Excluded candidates that violate the optimality conditions at the working-set optimum
/// (information `m` with Cholesky factor `chol`, if any), sorted by decreasing sensitivity.
/// At that optimum the ⌈k⌉-th (`kc`-th) largest sensitivity in the set is the multiplier λ
/// of Σw = k; an excluded candidate with d_i > λ would improve it. None if the sensitivities
/// or λ are undefined (M singular on the working set, or K ∉ range(M)).
pub(super) fn violators(
    prob: &Scaled,
    ws: &[usize],
    m: &DMatrix<f64>,
    chol: Option<&nalgebra::Cholesky<f64, nalgebra::Dyn>>,
    kscaled: Option<&DMatrix<f64>>,
    kc: usize,
) -> Option<Vec<usize>> {
    let n_cand = prob.cand.len();
    let d = sensitivities(prob, m, chol, kscaled)?;
    let mut in_ws = vec![false; n_cand];
    ws.iter().for_each(|&i| in_ws[i] = true);
    let mut dws: Vec<f64> = ws.iter().map(|&i| d[i]).collect();
    dws.sort_by(|a, b| b.total_cmp(a));
    let &lambda = dws.get(kc.min(dws.len()).saturating_sub(1))?;
    let mut viol: Vec<usize> = (0..n_cand)
        .filter(|&i| !in_ws[i] && d[i] > lambda + KKT_TOL * lambda.abs())
        .collect();
    viol.sort_by(|&a, &b| d[b].total_cmp(&d[a]));
    Some(viol)
}

/// Sensitivities d_i = ∂criterion/∂w_i (to be increased): trace(M⁻¹ M_i) for D,
/// trace(Kᵀ M⁻¹ M_i M⁻¹ K) for Linear. None if M is singular (D) or K ∉ range(M) (Linear).
fn sensitivities(
    prob: &Scaled,
    m: &DMatrix<f64>,
    chol: Option<&nalgebra::Cholesky<f64, nalgebra::Dyn>>,
    kscaled: Option<&DMatrix<f64>>,
) -> Option<Vec<f64>> {
    let s = match kscaled {
        None => chol?.inverse(),
        Some(ks) => {
            let x = solve_in_range(m, chol, ks)?;
            &x * x.transpose()
        }
    };
    Some(prob.inner(&s))
}

/// X with M X = K for symmetric PSD M: Cholesky, else a pseudo-inverse checked for K ∈ range(M).
pub(super) fn solve_in_range(
    m: &DMatrix<f64>,
    chol: Option<&nalgebra::Cholesky<f64, nalgebra::Dyn>>,
    kmat: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    if let Some(c) = chol {
        return Some(c.solve(kmat));
    }
    let eig = m.clone().symmetric_eigen();
    let tol = eig.eigenvalues.amax() * 1e-12 * m.nrows() as f64;
    let inv = eig.eigenvalues.map(|v| if v > tol { 1.0 / v } else { 0.0 });
    let x = &eig.eigenvectors * DMatrix::from_diagonal(&inv) * eig.eigenvectors.tr_mul(kmat);
    ((m * &x - kmat).norm() <= 1e-6 * kmat.norm()).then_some(x)
}

/// Euclidean projection onto {0 ≤ w ≤ 1, Σ w = k}: w_i = clamp(v_i − τ, 0, 1), τ by bisection.
fn project_capped_simplex(v: &[f64], k: f64) -> Vec<f64> {
    let total = |tau: f64| v.iter().map(|&x| (x - tau).clamp(0.0, 1.0)).sum::<f64>();
    let mut lo = v.iter().copied().fold(f64::INFINITY, f64::min) - 1.0;
    let mut hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if total(mid) > k {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-15 * (1.0 + hi.abs()) {
            break;
        }
    }
    let tau = 0.5 * (lo + hi);
    v.iter().map(|&x| (x - tau).clamp(0.0, 1.0)).collect()
}

/// Picks the starting working set from a short projected-gradient ascent over all candidates
/// (on a slightly ridged M, since it only ranks candidates): the candidates it weights most,
/// then those with the largest sensitivities, at least `target` of them.
pub(super) fn initial_working_set(
    prob: &Scaled,
    k: f64,
    kscaled: Option<&DMatrix<f64>>,
    target: usize,
) -> Vec<usize> {
    let n_cand = prob.cand.len();
    let n = prob.n;
    let w0 = vec![k / n_cand as f64; n_cand];
    let ridge = 1e-9 * prob.info(&w0).trace().max(f64::MIN_POSITIVE) / n as f64;
    // Criterion to maximise and its gradient at w (None if not finite).
    let eval = |w: &[f64], grad: bool| -> Option<(f64, Vec<f64>)> {
        let mut m = prob.info(w);
        for j in 0..n {
            m[(j, j)] += ridge;
        }
        let chol = m.cholesky()?;
        match kscaled {
            None => {
                let f = chol.l_dirty().diagonal().iter().map(|v| 2.0 * v.ln()).sum();
                let g = if grad {
                    prob.inner(&chol.inverse())
                } else {
                    Vec::new()
                };
                Some((f, g))
            }
            Some(ks) => {
                let x = chol.solve(ks);
                let f = -ks.dot(&x);
                let g = if grad {
                    prob.inner(&(&x * x.transpose()))
                } else {
                    Vec::new()
                };
                Some((f, g))
            }
        }
    };

    let mut w = w0;
    let mut grad = Vec::new();
    if let Some((mut f, mut g)) = eval(&w, true) {
        let mut step = 1.0 / g.iter().copied().fold(f64::MIN_POSITIVE, f64::max);
        for _ in 0..200 {
            let mut accepted = None;
            for _ in 0..30 {
                let v: Vec<f64> = w.iter().zip(&g).map(|(wi, gi)| wi + step * gi).collect();
                let wn = project_capped_simplex(&v, k);
                let lin: f64 = wn
                    .iter()
                    .zip(&w)
                    .zip(&g)
                    .map(|((a, b), gi)| gi * (a - b))
                    .sum();
                match eval(&wn, false) {
                    Some((fnew, _)) if fnew >= f + 1e-4 * lin => {
                        accepted = Some((wn, fnew));
                        break;
                    }
                    _ => step *= 0.5,
                }
            }
            let Some((wn, fnew)) = accepted else { break };
            let moved = wn
                .iter()
                .zip(&w)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            w = wn;
            f = fnew;
            step *= 2.0;
            match eval(&w, true) {
                Some((_, gn)) => g = gn,
                None => break,
            }
            if moved < 1e-6 {
                break;
            }
        }
        grad = g;
    }
    if grad.len() != n_cand {
        grad = vec![0.0; n_cand];
    }

    let mut order: Vec<usize> = (0..n_cand).collect();
    order.sort_by(|&a, &b| w[b].total_cmp(&w[a]).then(grad[b].total_cmp(&grad[a])));
    let heavy = w.iter().filter(|&&wi| wi >= 1e-3).count();
    order.truncate(target.max(heavy + n).min(n_cand));
    order.sort_unstable();
    order
}
