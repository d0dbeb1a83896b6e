//! Exact designs by greedy construction and exchange (Fedorov 1972; Mitchell's DETMAX 1974).
//!
//! A design is a set of candidate lines (per block the block's number) with, on each, the
//! stops it takes. Its loss is the criterion's ([`crate::criterion::Objective::loss`]) at
//! `M = P + Σ M_line`. The exchange repeatedly makes the best swap of one chosen line for an
//! unchosen line of the same block (the newcomer at its default stops), and — when the design
//! chooses depths — the best swap of one stop of a chosen line for another stop of that line,
//! until no swap lowers the loss.

use nalgebra::DMatrix;

use crate::Choice;
use crate::criterion::Objective;
use crate::pool::Pool;

/// Relative improvement below which a swap is not worth making.
const TOLERANCE: f64 = 1e-10;
/// Swaps at most, per exchange.
const MAX_SWAPS: usize = 1000;

/// A design being improved: its lines, their stops and their information.
#[derive(Debug, Clone)]
pub(crate) struct State {
    pub choice: Choice,
    pub infos: Vec<DMatrix<f64>>,
    pub total: DMatrix<f64>,
    pub loss: f64,
}

/// Precomputed line information at the default stops.
pub(crate) struct Lines {
    pub info: Vec<DMatrix<f64>>,
    pub stops: Vec<Vec<usize>>,
}

impl Lines {
    pub fn of(pool: &Pool) -> Self {
        let stops: Vec<Vec<usize>> = (0..pool.lines.len())
            .map(|l| pool.default_stops(l))
            .collect();
        let info = stops
            .iter()
            .enumerate()
            .map(|(l, s)| pool.line_information(l, s))
            .collect();
        Lines { info, stops }
    }
}

impl State {
    /// The state of `choice`.
    pub fn new(pool: &Pool, objective: &Objective, choice: Choice) -> Self {
        let infos: Vec<DMatrix<f64>> = choice
            .lines
            .iter()
            .map(|(l, s)| pool.line_information(*l, s))
            .collect();
        let mut total = pool.prior.clone();
        for m in &infos {
            total += m;
        }
        let loss = objective.loss(&total);
        State {
            choice,
            infos,
            total,
            loss,
        }
    }
}

/// Greedy construction: from the priors (regularised, so that the first lines can be compared
/// while the information is still singular), add per block the line that lowers the loss most.
pub(crate) fn greedy(
    pool: &Pool,
    lines: &Lines,
    objective: &Objective,
    select: &[usize],
) -> Choice {
    let n = pool.dim();
    let mean_trace =
        lines.info.iter().map(|m| m.trace()).sum::<f64>() / lines.info.len().max(1) as f64;
    let mut total =
        pool.prior.clone() + DMatrix::identity(n, n) * (1e-6 * mean_trace / n.max(1) as f64);
    let mut chosen: Vec<usize> = Vec::new();
    let wanted: usize = select.iter().sum();
    let mut count = vec![0usize; select.len()];
    while chosen.len() < wanted {
        let best = (0..pool.lines.len())
            .filter(|l| !chosen.contains(l))
            .filter(|&l| count[pool.lines[l].block] < select[pool.lines[l].block])
            .map(|l| (l, objective.loss(&(&total + &lines.info[l]))))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let Some((l, _)) = best else { break };
        total += &lines.info[l];
        count[pool.lines[l].block] += 1;
        chosen.push(l);
    }
    Choice {
        lines: chosen
            .into_iter()
            .map(|l| (l, lines.stops[l].clone()))
            .collect(),
    }
}

/// Improves `state` by exchange until no swap helps (see the [module documentation](self)).
pub(crate) fn exchange(
    pool: &Pool,
    lines: &Lines,
    objective: &Objective,
    state: &mut State,
    stops: bool,
) {
    // Lines to convergence, then stops to convergence, until the stops change nothing: a
    // line pass costs (lines chosen × candidates) evaluations, a stop pass a few dozen.
    let mut swaps = 0;
    loop {
        while swaps < MAX_SWAPS && swap_line(pool, lines, objective, state) {
            swaps += 1;
        }
        let mut moved = false;
        while stops && swaps < MAX_SWAPS && swap_stop(pool, objective, state) {
            swaps += 1;
            moved = true;
        }
        if !moved || swaps >= MAX_SWAPS {
            break;
        }
    }
}

fn better(candidate: f64, current: f64) -> bool {
    if current.is_infinite() {
        candidate.is_finite()
    } else {
        candidate < current - TOLERANCE * current.abs().max(1e-300)
    }
}

/// The best swap of a chosen line for an unchosen one of the same block; whether it helped.
fn swap_line(pool: &Pool, lines: &Lines, objective: &Objective, state: &mut State) -> bool {
    let chosen: Vec<usize> = state.choice.lines.iter().map(|(l, _)| *l).collect();
    let mut best: Option<(usize, usize, f64)> = None;
    let mut bound = state.loss;
    for (a, &out) in chosen.iter().enumerate() {
        let without = &state.total - &state.infos[a];
        let block = pool.lines[out].block;
        for c in 0..pool.lines.len() {
            if pool.lines[c].block != block || chosen.contains(&c) {
                continue;
            }
            let loss = objective.loss(&(&without + &lines.info[c]));
            if better(loss, bound) {
                bound = loss;
                best = Some((a, c, loss));
            }
        }
    }
    let Some((a, c, loss)) = best else {
        return false;
    };
    state.total = &state.total - &state.infos[a] + &lines.info[c];
    state.infos[a] = lines.info[c].clone();
    state.choice.lines[a] = (c, lines.stops[c].clone());
    state.loss = loss;
    true
}

/// One sweep over the chosen lines, making in each the best swap of one of its stops for
/// another stop of the same line (a line at a time: a swap changes only that line's share);
/// whether any swap helped.
fn swap_stop(pool: &Pool, objective: &Objective, state: &mut State) -> bool {
    let mut moved = false;
    for a in 0..state.choice.lines.len() {
        let (l, stops) = &state.choice.lines[a];
        let rows = &pool.lines[*l].rows;
        let mut best: Option<(usize, usize, f64)> = None;
        let mut bound = state.loss;
        for (i, &s) in stops.iter().enumerate() {
            let without = &state.total - pool.stop_information(rows[s]);
            for (t, &row) in rows.iter().enumerate() {
                if stops.contains(&t) {
                    continue;
                }
                let loss = objective.loss(&(&without + pool.stop_information(row)));
                if better(loss, bound) {
                    bound = loss;
                    best = Some((i, t, loss));
                }
            }
        }
        let Some((i, t, loss)) = best else { continue };
        let s = stops[i];
        let delta = pool.stop_information(rows[t]) - pool.stop_information(rows[s]);
        state.total += &delta;
        state.infos[a] += &delta;
        state.choice.lines[a].1[i] = t;
        state.choice.lines[a].1.sort_unstable();
        state.loss = loss;
        moved = true;
    }
    moved
}
