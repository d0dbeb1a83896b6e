//! Pose selection on the reference scenario (`armcal design`): generating 500 candidate lines
//! (10 depths each, IK on the nominal system, the identification Jacobian of all 5000 stops),
//! the convex relaxation alone, and whole designs (every start, exchange, the relaxation) by
//! each criterion, at eq. 15's depths and choosing the depths.

use armcal_design::{DesignSpec, Pool, PoolSpec, design, relaxation};
use criterion::{Criterion, criterion_group, criterion_main};

fn pool_spec() -> PoolSpec {
    PoolSpec {
        candidates: 500,
        stops: None,
        seed: 2019,
    }
}

fn benches(c: &mut Criterion) {
    let scenario = armcal::scenario::load(
        "scenarios/zhu2019_dual_reinovo.toml".as_ref(),
        &armcal::default_registry().expect("registry"),
    )
    .expect("scenario loads");
    let mut group = c.benchmark_group("design");
    group.sample_size(10);
    group.bench_function("candidates_500", |b| {
        b.iter(|| Pool::generate(&scenario, &pool_spec()).expect("candidates"))
    });
    let pool = Pool::generate(&scenario, &pool_spec()).expect("candidates");
    let factors: Vec<_> = (0..pool.lines.len()).map(|l| pool.line_factor(l)).collect();
    let k = pool.lines_per_block[0] as f64;
    group.bench_function("relaxation_D_500", |b| {
        b.iter(|| relaxation::relax(&factors, None, k, &relaxation::Objective::D).expect("solves"))
    });
    for criterion in ["D", "A", "E", "c:active.base.translation"] {
        for choose_stops in [false, true] {
            let spec = DesignSpec {
                criterion: criterion.parse().expect("criterion"),
                select: None,
                choose_stops,
                starts: armcal_design::DEFAULT_STARTS,
                seed: 2019,
            };
            let name = format!(
                "{criterion}_{}",
                if choose_stops { "depths" } else { "eq15" }
            );
            group.bench_function(name, |b| b.iter(|| design(&pool, &spec).expect("designs")));
        }
    }
    group.finish();
}

criterion_group!(design_benches, benches);
criterion_main!(design_benches);
