//! The joint solve against its baselines over many seeds, on the same data: the RMS error of
//! every robot base (rotation and position) for `lm` (the scenario's first solver: the joint
//! solve from the fused pose graph), `pairwise` (each block on its own, chained along a
//! spanning tree) and `posegraph` (the blocks fused over the loops).
//!
//! `cargo bench --bench multi_arm_seeds [-- SEEDS]` (100 by default) prints one table per
//! scenario and the ratios the multi-arm issue bounds (docs/performance.md).

use std::path::PathBuf;

use armcal::scenario::Scenario;

fn load(name: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{name}.toml"));
    armcal::scenario::load(&path, &armcal::default_registry().unwrap()).unwrap()
}

/// Per solver: the squared base errors (rad², m²) summed over seeds and bases, and the count.
#[derive(Default, Clone, Copy)]
struct Sums {
    rot: f64,
    pos: f64,
    n: usize,
}

fn seed_errors(s: &Scenario, seed: u64) -> Vec<Sums> {
    let sim = s.simulation.as_ref().unwrap();
    let plans: Vec<_> = sim.blocks.iter().map(|b| b.measurements.clone()).collect();
    let data =
        armcal::pipeline::simulate_plans(&s.problem, &sim.truth, &plans, seed, "measurements")
            .unwrap()
            .dataset;
    s.solvers
        .iter()
        .map(|entry| {
            let report = entry
                .solver
                .solve(&s.problem, &data, &s.problem.system.nominal)
                .unwrap();
            let mut sums = Sums::default();
            for e in armcal::metrics::truth_errors(
                &s.problem,
                &report.values,
                &sim.truth,
                &report.unobservable,
            ) {
                if e.frame.ends_with(".base") {
                    sums.rot += e.rot_rad.unwrap().powi(2);
                    sums.pos += e.pos_m.unwrap().powi(2);
                    sums.n += 1;
                }
            }
            sums
        })
        .collect()
}

fn main() {
    let seeds: u64 = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(100);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()) as u64;
    for name in ["three_arm_ring", "four_arm_ring", "four_arm_star"] {
        let s = load(name);
        let started = std::time::Instant::now();
        // Seeds split over threads; the sums are added in seed order, so the table does not
        // depend on the thread count.
        let per_seed: Vec<Vec<Sums>> = std::thread::scope(|scope| {
            let handles: Vec<_> = (0..threads)
                .map(|t| {
                    let s = &s;
                    scope.spawn(move || {
                        (0..seeds)
                            .filter(|k| k % threads == t)
                            .map(|k| (k, seed_errors(s, 1000 + k)))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            let mut all: Vec<(u64, Vec<Sums>)> = handles
                .into_iter()
                .flat_map(|h| h.join().unwrap())
                .collect();
            all.sort_by_key(|(k, _)| *k);
            all.into_iter().map(|(_, v)| v).collect()
        });
        let mut total = vec![Sums::default(); s.solvers.len()];
        for seed in &per_seed {
            for (t, x) in total.iter_mut().zip(seed) {
                t.rot += x.rot;
                t.pos += x.pos;
                t.n += x.n;
            }
        }
        let rms = |x: &Sums| {
            (
                (x.rot / x.n as f64).sqrt().to_degrees(),
                (x.pos / x.n as f64).sqrt() * 1e3,
            )
        };
        println!(
            "{name}: {seeds} seeds ({:.0} s)",
            started.elapsed().as_secs_f64()
        );
        println!(
            "  {:<12} {:>16} {:>16}",
            "solver", "RMS base rot (°)", "RMS base pos (mm)"
        );
        for (entry, t) in s.solvers.iter().zip(&total) {
            let (r, p) = rms(t);
            println!("  {:<12} {:>16.5} {:>16.4}", entry.solver.name(), r, p);
        }
        let (lm, pairwise, posegraph) = (rms(&total[0]), rms(&total[1]), rms(&total[2]));
        println!(
            "  pairwise / joint: rotation {:.3}, position {:.3}; posegraph / joint: rotation {:.3}, position {:.3}",
            pairwise.0 / lm.0,
            pairwise.1 / lm.1,
            posegraph.0 / lm.0,
            posegraph.1 / lm.1
        );
    }
}
