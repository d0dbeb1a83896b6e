//! The zhu2019 solver on the reference scenario (7 virtual constraints × 4 points), and on
//! larger simulated data sets to show how its time grows with the number of points.

use std::path::Path;

use armcal::problem::SimPlan;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/zhu2019_dual_reinovo.toml");
    let scenario = armcal::scenario::load(&path, &armcal::default_registry().unwrap()).unwrap();
    let sim = scenario.simulation.as_ref().unwrap();
    let solver = &scenario.solvers[0].solver;
    let problem = &scenario.problem;
    let mut group = c.benchmark_group("zhu2019_solve");
    for (lines, points) in [(7, 4), (70, 4), (700, 4)] {
        let plan = SimPlan {
            constraints: lines,
            points_per_constraint: points,
            ..sim.plan.clone()
        };
        let data =
            armcal::pipeline::simulate_blocks(problem, &sim.truth, &plan, sim.seed, "measurements")
                .unwrap()
                .dataset;
        group.bench_with_input(
            BenchmarkId::from_parameter(lines * points),
            &data,
            |b, data| {
                b.iter(|| {
                    solver
                        .solve(problem, data, &problem.system.nominal)
                        .unwrap()
                })
            },
        );
    }
    group.finish();

    let mut seed = sim.seed;
    c.bench_function("simulate_reference_7x4", |b| {
        b.iter(|| {
            seed += 1;
            armcal::pipeline::simulate_blocks(problem, &sim.truth, &sim.plan, seed, "measurements")
                .unwrap()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
