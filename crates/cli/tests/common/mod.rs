//! What the CLI tests share: running the program, the reference scenario, its output.

#![allow(dead_code)] // each test binary uses its own part

use std::path::Path;

use armcal_geometry::Iso3;
use std::process::{Command, Output};

/// Runs `armcal` with `args`.
pub fn armcal(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_armcal"))
        .args(args)
        .output()
        .expect("armcal runs")
}

/// The reference scenario's path.
pub fn reference() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/zhu2019_dual_reinovo.toml")
        .display()
        .to_string()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A pose-pair CSV of `A_i·X·B_i = Y`, positions in mm.
pub fn write_pairs(path: &Path, robot: &[Iso3], camera: &[Iso3]) {
    let mut text = armcal_scenario::pose_columns().join(",") + "\n";
    for (a, b) in robot.iter().zip(camera) {
        let cells: Vec<String> = [a, b]
            .iter()
            .flat_map(|t| {
                let mut v = armcal_problem::measured_pose::encode(t);
                v[..3].iter_mut().for_each(|x| *x *= 1e3);
                v.map(|x| format!("{x:.12}"))
            })
            .collect();
        text += &(cells.join(",") + "\n");
    }
    std::fs::write(path, text).unwrap();
}

/// A pose-triple CSV of `A_i·X·B_i = Y·C_i·Z` (`a.*`, `b.*`, `c.*`), mm.
pub fn write_triples(path: &Path, a: &[Iso3], b: &[Iso3], c: &[Iso3]) {
    let mut text = armcal_scenario::triple_columns().join(",") + "\n";
    for ((a, b), c) in a.iter().zip(b).zip(c) {
        let cells: Vec<String> = [a, b, c]
            .iter()
            .flat_map(|t| {
                let mut v = armcal_problem::measured_pose::encode(t);
                v[..3].iter_mut().for_each(|x| *x *= 1e3);
                v.map(|x| format!("{x:.12}"))
            })
            .collect();
        text += &(cells.join(",") + "\n");
    }
    std::fs::write(path, text).unwrap();
}
