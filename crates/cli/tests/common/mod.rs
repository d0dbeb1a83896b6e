//! What the CLI tests share: running the program, the reference scenario, its output.

#![allow(dead_code)] // each test binary uses its own part

use std::path::Path;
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
