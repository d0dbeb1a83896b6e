//! The `lm` solver: on the reference scenario (28 points, transforms only) and, with the
//! kinematics of both arms free, on 200 to 10,000 points of the kinematics scenario.

use std::path::Path;

use armcal::problem::{Dataset, SimPlan};
use armcal::scenario::Scenario;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

fn load(name: &str, extra: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    let mut table: toml::Table = toml::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let solvers: toml::Table = toml::from_str(extra).unwrap();
    table.insert("solvers".into(), solvers["solvers"].clone());
    armcal::scenario::from_str(
        &toml::to_string(&table).unwrap(),
        &path,
        &armcal::default_registry().unwrap(),
    )
    .unwrap()
}

fn data(s: &Scenario, lines: usize, points: usize) -> Dataset {
    let sim = s.simulation.as_ref().unwrap();
    let plan = SimPlan {
        constraints: lines,
        points_per_constraint: points,
        ..sim.plan.clone()
    };
    armcal::pipeline::simulate_blocks(&s.problem, &sim.truth, &plan, sim.seed, "measurements")
        .unwrap()
        .dataset
}

fn bench(c: &mut Criterion) {
    let reference = load("zhu2019_dual_reinovo.toml", "[[solvers]]\nname = \"lm\"\n");
    let d = data(&reference, 7, 4);
    let nominal = &reference.problem.system.nominal;
    c.bench_function("lm_solve/reference_28", |b| {
        b.iter(|| {
            reference.solvers[0]
                .solver
                .solve(&reference.problem, &d, nominal)
                .unwrap()
        })
    });

    let kinematics = load(
        "zhu2019_dual_reinovo_kinematics.toml",
        "[[solvers]]\nname = \"lm\"\ninit = \"zhu2019\"\nkinematics = true\n",
    );
    let nominal = &kinematics.problem.system.nominal;
    let mut group = c.benchmark_group("lm_solve_kinematics");
    group.sample_size(10);
    for lines in [40, 400, 2000] {
        let d = data(&kinematics, lines, 5);
        group.bench_with_input(BenchmarkId::from_parameter(lines * 5), &d, |b, d| {
            b.iter(|| {
                kinematics.solvers[0]
                    .solver
                    .solve(&kinematics.problem, d, nominal)
                    .unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
