//! A Monte Carlo study from a program: two solvers of the reference scenario at three noise
//! levels, each trial's errors against the Cramér–Rao bound of its pose set — what `armcal
//! study` computes (it also writes the figures and the report).
//!
//! Run with `cargo run --release --example study` (seconds; a debug build is slower).

use std::path::Path;

use armcal::study::{Shard, StudySpec};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let registry = armcal::default_registry()?;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/zhu2019_dual_reinovo.toml");
    let scenario = armcal::scenario::load(&path, &registry)?;
    let spec = StudySpec {
        trials: 8,
        noise: vec![0.5, 1.0, 2.0],
        solvers: vec!["zhu2019".into(), "lm".into()],
        seed: 1,
        shard: Shard::ALL,
        design: None,
    };
    // The progress callback could drive a progress bar; the trials run on rayon's pool.
    let run = armcal::study::run(&scenario, &registry, &spec, "examples/study.rs", &|_| {})?;
    let summary = armcal::study::summarise(&spec, &scenario.name, &run.rows);
    println!("{} result rows", run.rows.len());
    println!("{}", serde_json::to_string_pretty(&summary)?);
    // Every trial at every noise level for each solver (and the Cramér–Rao bound beside them).
    let runs: std::collections::BTreeSet<(String, u64, usize)> = run
        .rows
        .iter()
        .map(|r| (r.solver.clone(), r.noise.to_bits(), r.trial))
        .collect();
    for solver in ["zhu2019", "lm"] {
        let n = runs.iter().filter(|(s, _, _)| s == solver).count();
        if n != 8 * 3 {
            return Err(format!("{solver}: {n} trial runs, expected 24").into());
        }
    }
    Ok(())
}

#[test]
fn runs_and_checks_its_answer() {
    main().unwrap();
}
