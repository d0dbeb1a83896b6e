//! Every formulation's solvers on its reference scenario (`scenarios/*_dual_reinovo.toml`):
//! the scenario's own simulated data, and the same system with 10× the stops, so that
//! the per-stop cost of each solver (closed forms, `wu2016`, `lm`) shows.

use std::path::Path;

use armcal::problem::{Dataset, SimPlan};
use armcal::scenario::Scenario;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

fn load(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(format!("{name}.toml"));
    armcal::scenario::load(&path, &armcal::default_registry().unwrap()).unwrap()
}

/// The scenario's measurements with `scale` times its groups.
fn data(s: &Scenario, scale: usize) -> Dataset {
    let sim = s.simulation.as_ref().unwrap();
    let plan = SimPlan {
        constraints: sim.plan.constraints * scale,
        max_attempts: sim.plan.max_attempts * scale,
        ..sim.plan.clone()
    };
    armcal::pipeline::simulate_blocks(&s.problem, &sim.truth, &plan, sim.seed, "measurements")
        .unwrap()
        .dataset
}

fn bench(c: &mut Criterion) {
    for name in [
        "laser_line_dual_reinovo",
        "axyb_dual_reinovo",
        "axxb_dual_reinovo",
        "axbycz_dual_reinovo",
    ] {
        let s = load(name);
        let mut group = c.benchmark_group(name);
        group.sample_size(20);
        for scale in [1, 10] {
            let d = data(&s, scale);
            for entry in &s.solvers {
                // `lm` starts from its initialiser's estimate as `armcal run` does: the
                // benchmark times the solve the user runs, initialiser included.
                let label = entry.solver.name().to_string();
                group.bench_with_input(BenchmarkId::new(label, d.rows.len()), &d, |b, d| {
                    b.iter(|| {
                        entry
                            .solver
                            .solve(&s.problem, d, &s.problem.system.nominal)
                            .unwrap()
                    })
                });
            }
        }
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
