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
    write_poses(path, &armcal_scenario::pose_columns(), &[robot, camera]);
}

/// A pose-triple CSV of `A_i·X·B_i = Y·C_i·Z` (`a.*`, `b.*`, `c.*`), mm.
pub fn write_triples(path: &Path, a: &[Iso3], b: &[Iso3], c: &[Iso3]) {
    write_poses(path, &armcal_scenario::triple_columns(), &[a, b, c]);
}

/// A CSV with `header`, row `i` the seven columns (mm) of `streams[k][i]` for each stream.
fn write_poses(path: &Path, header: &[String], streams: &[&[Iso3]]) {
    let mut text = header.join(",") + "\n";
    for i in 0..streams[0].len() {
        let cells: Vec<String> = streams
            .iter()
            .flat_map(|poses| {
                let mut v = armcal_problem::measured_pose::encode(&poses[i]);
                v[..3].iter_mut().for_each(|x| *x *= 1e3);
                v.map(|x| format!("{x:.12}"))
            })
            .collect();
        text += &(cells.join(",") + "\n");
    }
    std::fs::write(path, text).unwrap();
}
