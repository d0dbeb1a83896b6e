//! A study's cost per trial (simulate once, `zhu2019` and `lm`, the bound): 20 trials of the
//! reference scenario at one noise level, on one thread; the full studies' wall times (the
//! issue's 1,000 × 3 and the kinematics scenario's 100) are in docs/performance.md.

use armcal_study::{Shard, StudySpec};
use criterion::{Criterion, criterion_group, criterion_main};

fn study(c: &mut Criterion) {
    let registry = armcal::default_registry().expect("registry");
    let scenario =
        armcal::scenario::load("scenarios/zhu2019_dual_reinovo.toml".as_ref(), &registry)
            .expect("scenario loads");
    let spec = StudySpec {
        trials: 20,
        noise: vec![1.0],
        solvers: vec!["zhu2019".into(), "lm".into()],
        seed: 1,
        shard: Shard::ALL,
        design: None,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a pool");
    c.bench_function("study/reference_20_trials_one_thread", |b| {
        b.iter(|| {
            pool.install(|| armcal_study::run(&scenario, &registry, &spec, "bench", &|_| {}))
                .expect("the study runs")
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = study
}
criterion_main!(benches);
