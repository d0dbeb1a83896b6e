//! Many arms: the joint solve (`lm` from the fused pose graph, as `armcal run` does it from
//! the nominal values), the fused pose graph alone and the pairwise chaining, against the
//! number of arms in a ring (2 to 32 arms, 7 lines × 4 points per block) and against the rows
//! of an 8-arm ring. Rings are generated like `scenarios/three_arm_ring.toml`: the bases on a
//! circle, 1.2 m between neighbours, each facing the centre, each arm's camera aiming at the
//! next arm's feature point.

use std::fmt::Write;

use armcal::problem::{Dataset, SimPlan};
use armcal::scenario::Scenario;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

/// The robots' table (Table 1 of Zhu, Xie & Li 2019), millimetres and degrees.
const TABLE: &str = r#"[
  { model = "dh",     alpha = 89.97,  a = 105.9, d = 136.5, theta = -0.15,  limits = [-170, 170] },
  { model = "hayati", alpha = 0.26,   a = 287.8,            theta = 89.89, beta = 0.05, limits = [-170, 170] },
  { model = "dh",     alpha = 89.66,  a = 121.4, d = 4.7,   theta = 0.37,   limits = [-170, 170] },
  { model = "dh",     alpha = -90.59, a = -0.2,  d = 312.3, theta = -0.49,  limits = [-170, 170] },
  { model = "dh",     alpha = 89.63,  a = -2.1,  d = -1.2,  theta = -90.33, limits = [-170, 170] },
  { model = "dh",     alpha = 0,      a = 60,    d = 123.7, theta = -0.14,  limits = [-170, 170] },
  { model = "dh",     joint = "fixed", alpha = 0, a = 0.1,   d = 2.2,   theta = -90 },
]"#;

/// True base errors (child_from_parent rotation in rad, translation in mm), cycled.
const BASE_ERRORS: [([f64; 3], [f64; 3]); 4] = [
    ([-0.0122, 0.0805, -0.1579], [18.2, 113.0, 11.5]),
    ([0.0410, -0.0350, 0.1210], [-64.0, 38.5, -9.0]),
    ([-0.0560, -0.0220, 0.0870], [42.0, -71.0, 14.0]),
    ([0.0300, 0.0600, -0.1100], [-25.0, -90.0, -6.5]),
];

/// A ring of `n` arms as scenario text.
fn ring(n: usize) -> String {
    let radius = 1200.0 / (2.0 * (std::f64::consts::PI / n as f64).sin());
    let mut s = String::from(
        "schema_version = 1\nname = \"ring\"\n[units]\nlength = \"mm\"\nangle = \"deg\"\n",
    );
    for k in 0..n {
        writeln!(s, "[[robots]]\nname = \"r{k}\"\nlinks = {TABLE}").unwrap();
    }
    for k in 0..n {
        let theta = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
        let (x, y) = (radius * (1.0 - theta.cos()), -radius * theta.sin());
        if k > 0 {
            writeln!(
                s,
                "[[frames]]\nname = \"r{k}.base\"\nparent = \"r0.base\"\npose = {{ xyz = [{x:.3}, {y:.3}, 0], rpy = [0, 0, {:.4}] }}\nunknown = true",
                theta.to_degrees()
            )
            .unwrap();
        }
        writeln!(
            s,
            "[[frames]]\nname = \"r{k}.camera\"\nparent = \"r{k}.flange\"\npose = {{ xyz = [-60, 60, 26] }}\nunknown = true\n\
             [[frames]]\nname = \"r{k}.target\"\nparent = \"r{k}.flange\"\npose = {{ xyz = [0, 0, 50] }}"
        )
        .unwrap();
    }
    for k in 0..n {
        writeln!(
            s,
            "[[constraints]]\nname = \"r{k}_r{next}\"\ntype = \"optical_axis\"\ncamera = \"r{k}.camera\"\npoint = \"r{next}.target\"\n\
             [constraints.simulation]\ndistance = [300, 500]\nplate_angle = [45, 135]\n\
             alignment = {{ model = \"pixel\", du_max = 0.1, dv_max = 0.1, kx = 813, ky = 813 }}",
            next = (k + 1) % n
        )
        .unwrap();
    }
    s += "[simulation]\nseed = 2026\nconstraints = 7\npoints_per_constraint = 4\n";
    for k in 1..n {
        let (w, t) = BASE_ERRORS[(k - 1) % 4];
        writeln!(
            s,
            "[simulation.truth.\"r{k}.base\"]\nangle_unit = \"rad\"\nchild_from_parent_rotation = {w:?}\ntranslation = {t:?}"
        )
        .unwrap();
    }
    s += "[[solvers]]\nname = \"lm\"\ninit = \"posegraph\"\n[[solvers]]\nname = \"posegraph\"\n[[solvers]]\nname = \"pairwise\"\n";
    s
}

fn scenario(n: usize) -> Scenario {
    armcal::scenario::from_str(
        &ring(n),
        format!("ring{n}.toml").as_ref(),
        &armcal::default_registry().unwrap(),
    )
    .unwrap()
}

fn data(s: &Scenario, lines: usize) -> Dataset {
    let sim = s.simulation.as_ref().unwrap();
    let plan = SimPlan {
        constraints: lines,
        ..sim.plan.clone()
    };
    armcal::pipeline::simulate_blocks(&s.problem, &sim.truth, &plan, sim.seed, "measurements")
        .unwrap()
        .dataset
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("ring_arms");
    group.sample_size(10);
    for n in [2, 3, 4, 8, 16, 32] {
        let s = scenario(n);
        let d = data(&s, 7);
        let nominal = &s.problem.system.nominal;
        for entry in &s.solvers {
            let name = match entry.solver.name() {
                "lm" => "joint_lm_from_posegraph",
                other => other,
            };
            group.bench_with_input(BenchmarkId::new(name, n), &d, |b, d| {
                b.iter(|| entry.solver.solve(&s.problem, d, nominal).unwrap())
            });
        }
    }
    group.finish();

    let mut group = c.benchmark_group("ring8_rows");
    group.sample_size(10);
    let s = scenario(8);
    let nominal = &s.problem.system.nominal;
    for lines in [7, 14, 28, 56] {
        let d = data(&s, lines);
        group.bench_with_input(
            BenchmarkId::new("joint_lm_from_posegraph", d.rows.len()),
            &d,
            |b, d| b.iter(|| s.solvers[0].solver.solve(&s.problem, d, nominal).unwrap()),
        );
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
