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
        let mut rng = armcal::sim::stream(sim.seed, "measurements");
        let data = problem.constraints[0]
            .simulate(&problem.system, &sim.truth, &plan, &mut rng)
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

    let mut rng = armcal::sim::stream(sim.seed, "measurements");
    c.bench_function("simulate_reference_7x4", |b| {
        b.iter(|| {
            problem.constraints[0]
                .simulate(&problem.system, &sim.truth, &sim.plan, &mut rng)
                .unwrap()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
