//! Simulation of the reference scenario's data collection (`armcal simulate`): the 7 × 4
//! measurement points and the 2 × 7 validation points of `scenarios/zhu2019_dual_reinovo.toml`
//! (candidate lines drawn, the point robot's IK solved on the true system), and the same for
//! the kinematics scenario's 40 × 5 + 10 × 5 points. Each iteration simulates one seed of a
//! fixed cycle of seeds, so the figure is a mean over typical draws, not one lucky seed.

use std::cell::Cell;

use criterion::{Criterion, criterion_group, criterion_main};

fn load(path: &str) -> armcal::scenario::Scenario {
    armcal::scenario::load(
        path.as_ref(),
        &armcal::default_registry().expect("registry"),
    )
    .expect("scenario loads")
}

fn simulation(c: &mut Criterion) {
    let mut group = c.benchmark_group("simulate");
    for (name, path) in [
        ("reference", "scenarios/zhu2019_dual_reinovo.toml"),
        (
            "kinematics",
            "scenarios/zhu2019_dual_reinovo_kinematics.toml",
        ),
    ] {
        let mut scenario = load(path);
        let seed = Cell::new(0_u64);
        group.bench_function(name, |b| {
            b.iter(|| {
                seed.set((seed.get() + 1) % 64);
                scenario.reseed(seed.get());
                armcal::pipeline::simulate(&scenario).expect("simulates")
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = simulation
}
criterion_main!(benches);
