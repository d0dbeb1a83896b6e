//! Choosing the best few poses of a pool: exchange from several starts, one of them the
//! rounded optimum of the convex relaxation.

use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::DesignError;
use crate::criterion::{Criterion, Objective};
use crate::exchange::{Lines, State, exchange, greedy};
use crate::pool::Pool;
use crate::relaxation::{self, Objective as Relaxed};

/// A design: per chosen line of the pool (an index into [`Pool::lines`]), the positions of the
/// stops it takes (into the line's `rows`).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize)]
pub struct Choice {
    /// `(line, stops)`.
    pub lines: Vec<(usize, Vec<usize>)>,
}

/// How to design.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignSpec {
    /// The criterion.
    pub criterion: Criterion,
    /// Lines per block; `None` for the scenario's `constraints` of each block.
    pub select: Option<usize>,
    /// Whether the design chooses each line's stops (the optical axis: the depths) too,
    /// rather than taking eq. 15's.
    pub choose_stops: bool,
    /// Random starts of the exchange besides the greedy and the relaxation's.
    pub starts: usize,
    /// The seed of the random starts and of the random baseline.
    pub seed: u64,
}

/// The convex relaxation's part in a design.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RelaxationReport {
    /// The relaxation's optimal loss: a bound no exact design at the default stops beats.
    pub bound: f64,
    /// The loss of its rounding (the largest weights).
    pub rounded: f64,
    /// The loss of the best exact design at the default stops (after exchange).
    pub exact: f64,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// A design and what it was compared with.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Design {
    /// The chosen lines and stops.
    pub choice: Choice,
    /// Its loss ([`Objective::loss`]).
    pub loss: f64,
    /// Which start it came from (`greedy`, `relaxation`, `random 2`).
    pub start: String,
    /// The relaxation, when the criterion has a cone formulation (D, A, c), the pool one
    /// block, and the conic program is small enough to solve.
    pub relaxation: Option<RelaxationReport>,
    /// Why there is no relaxation, when there is none.
    pub relaxation_note: Option<String>,
    /// A random choice of the same size (default stops), for comparison.
    pub baseline: Choice,
    /// The baseline's loss.
    pub baseline_loss: f64,
}

impl DesignSpec {
    /// Lines per block of `pool`.
    pub fn select(&self, pool: &Pool) -> Vec<usize> {
        pool.lines_per_block
            .iter()
            .map(|&k| self.select.unwrap_or(k))
            .collect()
    }
}

/// Designs from `pool` (see the module documentation (its source file)).
///
/// # Errors
/// A c criterion naming no free coordinate, or a block with fewer candidates than it needs.
pub fn design(pool: &Pool, spec: &DesignSpec) -> Result<Design, DesignError> {
    let objective = Objective::new(&spec.criterion, &pool.names, &pool.scaling.scale)
        .map_err(DesignError::Input)?;
    let select = spec.select(pool);
    for (b, &k) in select.iter().enumerate() {
        let have = pool.lines.iter().filter(|l| l.block == b).count();
        if k == 0 || k > have {
            return Err(DesignError::Input(format!(
                "--select {k}: block {b} has {have} candidate lines (select between 1 and {have})"
            )));
        }
    }
    let lines = Lines::of(pool);
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let baseline = pool.random(&select, &mut rng);
    let baseline_loss = State::new(pool, &objective, baseline.clone()).loss;

    let mut starts: Vec<(String, Choice)> =
        vec![("greedy".into(), greedy(pool, &lines, &objective, &select))];
    // The relaxation is one start among several: where it cannot help, the design goes on
    // without it and says why.
    let (relaxed, relaxation_note) = match relax(pool, &objective, &select) {
        Ok(r) => (Some(r), None),
        Err(note) => (None, Some(note)),
    };
    if let Some((_, rounded, _)) = &relaxed {
        starts.push(("relaxation".into(), rounded.clone()));
    }
    for s in 0..spec.starts {
        starts.push((format!("random {}", s + 1), pool.random(&select, &mut rng)));
    }

    let mut best: Option<(String, State)> = None;
    let mut best_fixed = f64::INFINITY;
    for (name, choice) in starts {
        let mut state = State::new(pool, &objective, choice);
        exchange(pool, &lines, &objective, &mut state, false);
        best_fixed = best_fixed.min(state.loss);
        if spec.choose_stops {
            exchange(pool, &lines, &objective, &mut state, true);
        }
        if best.as_ref().is_none_or(|(_, b)| state.loss < b.loss) {
            best = Some((name, state));
        }
    }
    let Some((start, state)) = best else {
        return Err(DesignError::Input("no start to design from".into()));
    };
    // Every start ended singular: no choice of this size determines every coordinate. Name
    // what the best one leaves free rather than hand back an arbitrary choice.
    if !state.loss.is_finite() {
        return Err(DesignError::Undetermined {
            select: select.clone(),
            free: free_coordinates(pool, &state.total),
        });
    }
    let relaxation = relaxed.map(|(bound, rounded, iterations)| RelaxationReport {
        bound,
        rounded: State::new(pool, &objective, rounded).loss,
        exact: best_fixed,
        iterations,
    });
    Ok(Design {
        choice: state.choice,
        loss: state.loss,
        start,
        relaxation,
        relaxation_note,
        baseline,
        baseline_loss,
    })
}

/// The coordinates the (near-)null eigenvector of `m` moves, largest first (weights ≥ 0.05).
fn free_coordinates(pool: &Pool, m: &DMatrix<f64>) -> Vec<String> {
    let eig = nalgebra::SymmetricEigen::new(m.clone());
    let Some(i) = (0..eig.eigenvalues.len())
        .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
    else {
        return Vec::new();
    };
    let v = eig.eigenvectors.column(i);
    let mut weights: Vec<(usize, f64)> = (0..v.len())
        .map(|j| (j, v[j].abs()))
        .filter(|(_, w)| *w >= 0.05)
        .collect();
    weights.sort_by(|a, b| b.1.total_cmp(&a.1));
    weights
        .into_iter()
        .map(|(j, _)| pool.names[j].clone())
        .collect()
}

/// Free coordinates beyond which the relaxation is not tried: its cone program couples every
/// candidate to `n²` rows, which clarabel factors densely (0.12 s for the reference's `n = 10`,
/// seconds and more for tens of coordinates).
pub const MAX_RELAXATION_DIM: usize = 24;

/// The relaxation's bound, its rounding and its iterations, or why there is none: E (no cone
/// formulation without a PSD cone), several blocks (one budget per block), too many free
/// coordinates, or a conic solve that failed.
fn relax(
    pool: &Pool,
    objective: &Objective,
    select: &[usize],
) -> Result<(f64, Choice, u32), String> {
    if select.len() != 1 {
        return Err(format!(
            "{} blocks: one budget per block, which the relaxation does not model",
            select.len()
        ));
    }
    let relaxed = match &objective.criterion {
        Criterion::E => {
            return Err("E has no cone formulation without the PSD cone".into());
        }
        Criterion::D => Relaxed::D,
        Criterion::A | Criterion::C(_) => Relaxed::Linear(objective.k.clone()),
    };
    let n = pool.dim();
    if n > MAX_RELAXATION_DIM {
        return Err(format!(
            "{n} free coordinates (more than {MAX_RELAXATION_DIM}): the cone program would take minutes"
        ));
    }
    let factors: Vec<DMatrix<f64>> = (0..pool.lines.len()).map(|l| pool.line_factor(l)).collect();
    let fixed = (pool.prior.diagonal().iter().any(|&p| p > 0.0))
        .then(|| DMatrix::from_diagonal(&pool.prior.diagonal().map(f64::sqrt)));
    let solution = relaxation::relax(&factors, fixed.as_ref(), select[0] as f64, &relaxed)
        .map_err(|e| format!("the conic solve failed: {e}"))?;
    let bound = match relaxed {
        Relaxed::D => -solution.value,
        Relaxed::Linear(_) => solution.value,
    };
    let picked = relaxation::round(&solution.weights, select[0]);
    let choice = Choice {
        lines: picked
            .into_iter()
            .map(|l| (l, pool.default_stops(l)))
            .collect(),
    };
    Ok((bound, choice, solution.iterations))
}
