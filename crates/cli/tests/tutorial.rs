//! docs/tutorial.md, run: every file it writes and every `armcal` command of its `sh` blocks,
//! in order, in an empty folder, each command expected to succeed.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// What the tutorial does, in order.
enum Step {
    /// `<!-- file: NAME -->` before a code block: write the block to NAME.
    Write(String, String),
    /// A line of a `sh` block.
    Shell(String),
}

fn steps(text: &str) -> Vec<Step> {
    let mut steps = Vec::new();
    let mut lines = text.lines();
    let mut file: Option<String> = None;
    while let Some(line) = lines.next() {
        if let Some(name) = line
            .strip_prefix("<!-- file: ")
            .and_then(|l| l.strip_suffix(" -->"))
        {
            file = Some(name.to_string());
            continue;
        }
        let Some(lang) = line.strip_prefix("```") else {
            continue;
        };
        let body: Vec<&str> = lines.by_ref().take_while(|l| *l != "```").collect();
        if let Some(name) = file.take() {
            steps.push(Step::Write(name, body.join("\n") + "\n"));
        } else if lang == "sh" {
            steps.extend(body.iter().map(|l| Step::Shell(l.to_string())));
        }
    }
    steps
}

/// The words of a command line, with `"…"` quoting and `#` comments.
fn words(line: &str) -> Vec<String> {
    let line = line.split(" #").next().unwrap_or(line);
    let mut out = Vec::new();
    let mut word = String::new();
    let mut quoted = false;
    for c in line.chars() {
        match c {
            '"' => quoted = !quoted,
            ' ' if !quoted => {
                if !word.is_empty() {
                    out.push(std::mem::take(&mut word));
                }
            }
            c => word.push(c),
        }
    }
    if !word.is_empty() {
        out.push(word);
    }
    out
}

#[test]
fn the_tutorial_runs_as_written() {
    let text = std::fs::read_to_string(repo().join("docs/tutorial.md")).unwrap();
    let steps = steps(&text);
    let top = tempfile::tempdir().unwrap();
    let mut at = top.path().to_path_buf();
    let mut commands = 0;
    for step in steps {
        match step {
            Step::Write(name, body) => std::fs::write(at.join(name), body).unwrap(),
            Step::Shell(line) => {
                let w = words(&line);
                match w.first().map(String::as_str) {
                    None => {}
                    Some("mkdir") if w[1] == "cell" => {
                        at = at.join("cell");
                        std::fs::create_dir(&at).unwrap();
                    }
                    Some("mkdir") if w[1] == "robots" => {
                        // The tutorial's robots: the vendored URDFs.
                        let robots = at.join("robots");
                        std::fs::create_dir(&robots).unwrap();
                        for f in ["ur5.urdf", "panda.urdf"] {
                            std::fs::copy(repo().join("scenarios/robots").join(f), robots.join(f))
                                .unwrap();
                        }
                    }
                    Some("armcal") => {
                        let o = Command::new(env!("CARGO_BIN_EXE_armcal"))
                            .args(&w[1..])
                            .current_dir(&at)
                            .output()
                            .unwrap();
                        assert!(
                            o.status.success(),
                            "`{line}` failed:\n{}\n{}",
                            String::from_utf8_lossy(&o.stdout),
                            String::from_utf8_lossy(&o.stderr)
                        );
                        commands += 1;
                    }
                    Some(other) => {
                        panic!("the tutorial runs `{other}`, which this test does not know")
                    }
                }
            }
        }
    }
    assert_eq!(commands, 5, "the tutorial's armcal commands");
    for written in [
        "logged/measurements.csv",
        "result.json",
        "lm.json",
        "cell.urdf",
        "cell.yaml",
    ] {
        assert!(at.join(written).exists(), "{written}");
    }
    let lm: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(at.join("lm.json")).unwrap()).unwrap();
    assert_eq!(lm["status"], "converged", "{}", lm["verdict"]);
    assert_eq!(lm["verdict"]["kind"], "trustworthy", "{}", lm["verdict"]);
}
