//! The `armcal` program end to end: the commands, flags, files and JSON keys users rely on.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

mod common;
use common::{armcal, reference, stderr, stdout};

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn matrix(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
        .collect()
}

#[test]
fn run_prints_the_comparison_and_writes_json() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.json");
    let o = armcal(&["run", &reference(), "--json", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    for expected in [
        "Tables 3 and 4",
        "residuals: RMS",
        "Calibrated transforms (parent_from_child; xyz in mm, quaternion w x y z, rpy in deg):",
        "  passive.base_from_active.base: xyz = [",
        "  active.flange_from_camera: xyz = [",
        "Validation mismatch",
        "reduction of the mean",
        "Convergence",
        "camera.pos_z",
    ] {
        assert!(text.contains(expected), "missing `{expected}` in:\n{text}");
    }
    let j = json(&out);
    assert_eq!(j["solver"], "zhu2019");
    // The scenario states the alignment noise the simulation draws (σ = 0.0165 mm): the paper's
    // method leaves a misfit about 3× that (χ² 3.1 per degree at seed 2019; its efficiency
    // against the bound is ~0.1, docs/studies.md), and says so.
    assert_eq!(j["status"], "inconsistent");
    assert_eq!(j["converged"], false);
    assert!(
        j["consistency"]["statistic"].as_f64().unwrap()
            > j["consistency"]["threshold"].as_f64().unwrap()
    );
    assert!(j["iterations"].as_u64().unwrap() >= 1);
    let base = &j["transforms"]["active.base"];
    assert_eq!(base["parent"], "passive.base");
    let m = matrix(&base["matrix"]);
    assert_eq!(m.len(), 16);
    assert!(
        (m[3] - 1200.0).abs() < 50.0,
        "T_A^P x = {} mm (scenario unit)",
        m[3]
    );
    assert_eq!(&m[12..], &[0.0, 0.0, 0.0, 1.0]);
    assert_eq!(j["transforms"]["camera"]["parent"], "active.flange");
    for key in ["before_mean", "before_max", "after_mean", "after_max"] {
        assert!(j["mismatch"][key].as_f64().unwrap() > 0.0, "{key}");
    }
    assert!(
        j["mismatch"]["after_mean"].as_f64().unwrap()
            < 0.01 * j["mismatch"]["before_mean"].as_f64().unwrap()
    );
    let unobservable: Vec<&str> = j["unobservable"]
        .as_array()
        .unwrap()
        .iter()
        .map(|u| u["parameter"].as_str().unwrap())
        .collect();
    assert_eq!(unobservable, ["camera.rot_z", "camera.pos_z"]);
    let t = &j["truth_errors"];
    assert!(t["active.base"]["rot_deg"].as_f64().unwrap() < 0.05);
    assert!(t["active.base"]["pos_mm"].as_f64().unwrap() < 0.5);
    assert!(t["camera"]["axis_deg"].as_f64().unwrap() < 0.05);
    assert!(t["camera"]["perp_mm"].as_f64().unwrap() < 0.5);
    assert!(
        t["camera"].get("rot_deg").is_none(),
        "the camera's roll is not observable"
    );
}

#[test]
fn simulate_then_calibrate_reproduces_run() {
    let dir = tempfile::tempdir().unwrap();
    let sim_dir = dir.path().join("sim");
    let o = armcal(&["simulate", &reference(), "--out", sim_dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["measurements.csv", "validation.csv", "truth.json"] {
        assert!(sim_dir.join(f).exists(), "{f}");
    }
    let header = std::fs::read_to_string(sim_dir.join("measurements.csv")).unwrap();
    let header = header.lines().next().unwrap();
    assert!(header.starts_with("constraint,active.q1,"), "{header}");
    assert!(header.contains("passive.q6"), "{header}");
    let truth = json(&sim_dir.join("truth.json"));
    assert_eq!(truth["transforms"]["active.base"]["parent"], "passive.base");

    let calibrated = dir.path().join("cal.json");
    let o = armcal(&[
        "calibrate",
        &reference(),
        "--data",
        sim_dir.join("measurements.csv").to_str().unwrap(),
        "--validation",
        sim_dir.join("validation.csv").to_str().unwrap(),
        "--json",
        calibrated.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let ran = dir.path().join("run.json");
    assert!(
        armcal(&["run", &reference(), "--json", ran.to_str().unwrap()])
            .status
            .success()
    );
    let (c, r) = (json(&calibrated), json(&ran));
    for frame in ["active.base", "camera"] {
        let (a, b) = (
            matrix(&c["transforms"][frame]["matrix"]),
            matrix(&r["transforms"][frame]["matrix"]),
        );
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-9, "{frame}: {a:?} vs {b:?}");
        }
    }
    assert_eq!(c["mismatch"], r["mismatch"]);
    assert!(c.get("truth_errors").is_none());

    // A registered solver the scenario does not list runs with its defaults, quietly.
    let o = armcal(&[
        "calibrate",
        &reference(),
        "--data",
        sim_dir.join("measurements.csv").to_str().unwrap(),
        "--solver",
        "lm",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        o.stderr.is_empty(),
        "unexpected output on stderr: {}",
        stderr(&o)
    );
    assert!(
        stdout(&o).contains("solver `lm`: converged"),
        "{}",
        stdout(&o)
    );

    // A scenario with [data] (paths relative to the scenario file) runs on those files.
    let text = std::fs::read_to_string(reference()).unwrap()
        + "\n[data]\nmeasurements = \"sim/measurements.csv\"\nvalidation = \"sim/validation.csv\"\n";
    let with_data = dir.path().join("with_data.toml");
    std::fs::write(&with_data, text).unwrap();
    let from_data = dir.path().join("from_data.json");
    let o = armcal(&[
        "run",
        with_data.to_str().unwrap(),
        "--json",
        from_data.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let d = json(&from_data);
    assert_eq!(d["transforms"], c["transforms"]);
    assert_eq!(d["mismatch"], c["mismatch"]);
}

#[test]
fn list_names_each_kind_with_what_its_solvers_accept() {
    let o = armcal(&["list"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let line = |name: &str| {
        out.lines()
            .find(|l| l.trim_start().starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("no line for {name} in\n{out}"))
            .to_string()
    };
    assert!(line("optical_axis").contains("optical axis"), "{out}");
    assert!(line("zhu2019").contains("accepts: optical_axis"), "{out}");
    assert!(line("lm").contains("accepts: any constraint type"), "{out}");
}

#[test]
fn every_subcommand_has_help() {
    for sub in [
        &["--help"][..],
        &["run", "--help"],
        &["simulate", "--help"],
        &["calibrate", "--help"],
        &["list", "--help"],
        &["study", "--help"],
        &["study-merge", "--help"],
        &["observe", "--help"],
        &["design", "--help"],
        &["export", "--help"],
    ] {
        let o = armcal(sub);
        assert!(o.status.success(), "{sub:?}");
        assert!(stdout(&o).contains("Usage"), "{sub:?}");
    }
}

#[test]
fn bad_data_files_name_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let sim_dir: PathBuf = dir.path().join("sim");
    assert!(
        armcal(&["simulate", &reference(), "--out", sim_dir.to_str().unwrap()])
            .status
            .success()
    );
    let good = std::fs::read_to_string(sim_dir.join("measurements.csv")).unwrap();
    let calibrate = |name: &str, text: String| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let o = armcal(&["calibrate", &reference(), "--data", path.to_str().unwrap()]);
        assert!(!o.status.success(), "{name} was accepted");
        (path.display().to_string(), stderr(&o))
    };

    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[0] = lines[0].replace("passive.q3", "passive.q33");
    let (path, err) = calibrate("missing.csv", lines.join("\n"));
    assert!(err.contains(&path) && err.contains("passive.q3"), "{err}");

    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    let cells: Vec<&str> = lines[3].split(',').collect();
    let mut cells: Vec<String> = cells.iter().map(|s| s.to_string()).collect();
    cells[2] = "abc".into();
    lines[3] = cells.join(",");
    let (path, err) = calibrate("text.csv", lines.join("\n"));
    assert!(
        err.contains(&format!("{path}:4")) && err.contains("active.q2") && err.contains("abc"),
        "{err}"
    );

    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[5].split(',').map(String::from).collect();
    cells[7] = "NaN".into();
    lines[5] = cells.join(",");
    let (path, err) = calibrate("nan.csv", lines.join("\n"));
    assert!(
        err.contains(&format!("{path}:6")) && err.contains("passive.q1"),
        "{err}"
    );

    // Two virtual constraints only.
    let lines: Vec<&str> = good
        .lines()
        .filter(|l| l.starts_with("constraint") || l.starts_with("1,") || l.starts_with("2,"))
        .collect();
    let (_, err) = calibrate("two.csv", lines.join("\n"));
    assert!(err.contains("need at least 3"), "{err}");
}

#[test]
fn unknown_solver_lists_the_registered_ones() {
    let o = armcal(&["run", &reference(), "--solver", "nope"]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("nope") && err.contains("zhu2019"), "{err}");
}

/// Every formulation's reference scenario runs end to end through the binary: simulated on the
/// same two arms, each listed solver converges, and the base-base transform T_A^P comes out
/// within a bound set by the scenario's noise (the measured errors are in the README; these
/// bounds are about 5× them, so a wrong frame or sign fails by orders of magnitude).
#[test]
fn every_reference_formulation_runs_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    // (scenario, solvers, T_A^P rotation bound in degrees, position bound in mm)
    for (name, solvers, rot_deg, pos_mm) in [
        ("laser_line_dual_reinovo", &["lm"][..], 0.06, 0.4),
        ("axyb_dual_reinovo", &["shah", "li", "lm"][..], 0.35, 5.0),
        (
            "axxb_dual_reinovo",
            &["tsai", "park", "daniilidis", "lm"][..],
            0.6,
            6.0,
        ),
        ("axbycz_dual_reinovo", &["wu2016", "lm"][..], 0.08, 0.4),
    ] {
        let scenario =
            Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{name}.toml"));
        let out = dir.path().join(format!("{name}.json"));
        let o = armcal(&[
            "run",
            scenario.to_str().unwrap(),
            "--json",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let j = json(&out);
        let results: Vec<Value> = match j.get("comparison") {
            Some(c) => c.as_array().unwrap().clone(),
            None => vec![j.clone()],
        };
        // `lm (from shah)`: the label names the initialiser too.
        let names: Vec<&str> = results
            .iter()
            .map(|r| r["solver"].as_str().unwrap().split(' ').next().unwrap())
            .collect();
        assert_eq!(names, solvers, "{name}");
        for r in &results {
            let solver = r["solver"].as_str().unwrap();
            assert_eq!(r["converged"], true, "{name} {solver}");
            let e = &r["truth_errors"]["active.base"];
            let (rot, pos) = (
                e["rot_deg"].as_f64().unwrap(),
                e["pos_mm"].as_f64().unwrap(),
            );
            assert!(
                rot < rot_deg && pos < pos_mm,
                "{name} {solver}: T_A^P off by {rot}°, {pos} mm"
            );
        }
    }
}

fn scenario(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../../scenarios/{name}.toml"))
        .display()
        .to_string()
}

/// `run --solver NAME --json` and `calibrate --solver NAME --json` give the same shape for the
/// joint solve and both baselines: a transform for every unknown frame and, from `run`, a
/// truth error for every unknown frame; the multi-block data carry the `block` column.
#[test]
fn the_joint_solve_and_the_baselines_write_the_same_json() {
    let dir = tempfile::tempdir().unwrap();
    let ring = scenario("three_arm_ring");
    let unknowns = ["r0.camera", "r1.base", "r1.camera", "r2.base", "r2.camera"];
    let sim_dir = dir.path().join("sim");
    let o = armcal(&["simulate", &ring, "--out", sim_dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(sim_dir.join("measurements.csv")).unwrap();
    assert!(csv.starts_with("block,constraint,r0.q1,"), "{}", &csv[..40]);
    for solver in ["lm", "pairwise", "posegraph"] {
        let ran = dir.path().join(format!("run-{solver}.json"));
        let o = armcal(&[
            "run",
            &ring,
            "--solver",
            solver,
            "--json",
            ran.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{solver}: {}", stderr(&o));
        let calibrated = dir.path().join(format!("cal-{solver}.json"));
        let o = armcal(&[
            "calibrate",
            &ring,
            "--data",
            sim_dir.join("measurements.csv").to_str().unwrap(),
            "--validation",
            sim_dir.join("validation.csv").to_str().unwrap(),
            "--solver",
            solver,
            "--json",
            calibrated.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{solver}: {}", stderr(&o));
        let (r, c) = (json(&ran), json(&calibrated));
        for j in [&r, &c] {
            assert_eq!(j["solver"], solver);
            // Chaining leaves the loop-closing block's information out, so its misfit there
            // may exceed the noise (seed 2019 of the fast simulation: χ² 1.66 per degree):
            // its status must then say so.
            let consistent = j["consistency"]["consistent"] == true;
            assert!(consistent || solver == "pairwise", "{solver}");
            let expected = if consistent {
                "converged"
            } else {
                "inconsistent"
            };
            assert_eq!(j["status"], expected, "{solver}");
            assert_eq!(j["converged"], consistent);
            for u in unknowns {
                assert_eq!(
                    matrix(&j["transforms"][u]["matrix"]).len(),
                    16,
                    "{solver} {u}"
                );
            }
            for block in ["r0_r1", "r1_r2", "r2_r0"] {
                assert!(
                    j["mismatch"]["blocks"][block]["after_mean"]
                        .as_f64()
                        .unwrap()
                        < 0.1
                );
            }
        }
        for u in unknowns {
            let e = &r["truth_errors"][u];
            let (rot, pos) = if u.ends_with(".base") {
                (&e["rot_deg"], &e["pos_mm"])
            } else {
                (&e["axis_deg"], &e["perp_mm"])
            };
            assert!(
                rot.as_f64().unwrap() < 0.01 && pos.as_f64().unwrap() < 0.1,
                "{solver} {u}: {e}"
            );
        }
        // The same data, the same answer.
        for u in unknowns {
            let (a, b) = (
                matrix(&r["transforms"][u]["matrix"]),
                matrix(&c["transforms"][u]["matrix"]),
            );
            assert!(
                a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-6),
                "{solver} {u}"
            );
        }
        if solver != "lm" {
            assert!(
                r["sources"]["r2.base"].as_str().unwrap().contains("r2_r0"),
                "{}",
                r["sources"]
            );
        }
    }
}

/// The multi-arm reference scenarios run end to end, every solver they list ending
/// consistent with the stated noise.
#[test]
fn every_multi_arm_scenario_runs_end_to_end() {
    for name in ["four_arm_ring", "four_arm_star", "three_arm_mixed"] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run.json");
        let o = armcal(&["run", &scenario(name), "--json", out.to_str().unwrap()]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let text = stdout(&o);
        assert!(text.contains("Validation mismatch, per block"), "{name}");
        let j = json(&out);
        let comparison = j["comparison"].as_array().unwrap();
        assert_eq!(comparison.len(), 3);
        assert_eq!(comparison[0]["status"], "converged", "{name}");
    }
}

/// `run --seed S` is the scenario with `seed = S`; with `--no-timings` two runs write the same
/// bytes, and another seed other numbers. A seed for logged data is an error naming the file.
#[test]
fn a_seed_on_the_command_line_and_runs_that_compare_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = reference();
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec!["run", &scenario, "--json", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = armcal(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(&out).unwrap()
    };
    let a = run("a.json", &["--seed", "7", "--no-timings"]);
    let b = run("b.json", &["--seed", "7", "--no-timings"]);
    assert_eq!(a, b, "the same seed, byte for byte");
    let report: Value = serde_json::from_slice(&a).unwrap();
    assert_eq!(report["simulation"]["seed"], 7);
    assert!(report.get("elapsed_secs").is_none());
    let timed: Value = serde_json::from_slice(&run("c.json", &["--seed", "7"])).unwrap();
    assert!(timed["elapsed_secs"].as_f64().unwrap() > 0.0);
    let other: Value =
        serde_json::from_slice(&run("d.json", &["--seed", "8", "--no-timings"])).unwrap();
    assert_ne!(
        report["transforms"]["active.base"],
        other["transforms"]["active.base"]
    );
    // The seed the file states, given on the command line, changes nothing.
    let default: Value = serde_json::from_slice(&run("e.json", &["--no-timings"])).unwrap();
    let stated: Value =
        serde_json::from_slice(&run("f.json", &["--seed", "2019", "--no-timings"])).unwrap();
    assert_eq!(default, stated);

    // `simulate --seed` writes the data `run --seed` solves.
    let sim = dir.path().join("sim");
    let o = armcal(&[
        "simulate",
        &scenario,
        "--out",
        sim.to_str().unwrap(),
        "--seed",
        "7",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = armcal(&[
        "calibrate",
        &scenario,
        "--data",
        sim.join("measurements.csv").to_str().unwrap(),
        "--json",
        dir.path().join("g.json").to_str().unwrap(),
        "--no-timings",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let calibrated = json(&dir.path().join("g.json"));
    assert!(calibrated.get("elapsed_secs").is_none());
    assert_eq!(calibrated["transforms"], report["transforms"]);

    // Logged data: nothing to reseed.
    let logged = dir.path().join("logged.toml");
    let text = std::fs::read_to_string(&scenario).unwrap();
    let data_table = format!(
        "[data]\nmeasurements = {:?}\n",
        sim.join("measurements.csv").display().to_string()
    );
    let start = text.find("[simulation]").unwrap();
    let end = text[start..]
        .find("\n[[")
        .map_or(text.len(), |i| start + i + 1);
    let logged_text = format!("{}{data_table}{}", &text[..start], &text[end..]);
    std::fs::write(&logged, &logged_text).unwrap();
    let o = armcal(&["run", logged.to_str().unwrap(), "--seed", "7"]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("logged.toml") && err.contains("--seed 7") && err.contains("[data]"),
        "{err}"
    );
}

/// `armcal study`: the same seed gives byte-identical results.csv on 1 and 2 threads; shards
/// 1/2 and 2/2 merged by `study-merge` give the unsharded summary.json and results.csv.
#[test]
fn a_study_is_the_same_on_any_thread_count_and_in_shards() {
    let dir = tempfile::tempdir().unwrap();
    let out = |name: &str| dir.path().join(name).display().to_string();
    let reference = reference();
    let study = |extra: &[&str], to: &str| {
        let common = [
            "--trials",
            "5",
            "--noise",
            "1,2",
            "--solvers",
            "zhu2019,lm",
            "--seed",
            "11",
        ];
        let args: Vec<&str> = ["study", reference.as_str()]
            .into_iter()
            .chain(common)
            .chain(extra.iter().copied())
            .chain(["--out", to])
            .collect();
        let o = armcal(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        o
    };
    let o = study(&["--threads", "1"], &out("one"));
    assert!(stdout(&o).contains("report.html"), "{}", stdout(&o));
    study(&["--threads", "2"], &out("two"));
    study(&["--shard", "1/2"], &out("s1"));
    study(&["--shard", "2/2"], &out("s2"));
    let o = armcal(&[
        "study-merge",
        &out("s1"),
        &out("s2"),
        "--out",
        &out("merged"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |d: &str, f: &str| std::fs::read(dir.path().join(d).join(f)).unwrap();
    assert_eq!(read("one", "results.csv"), read("two", "results.csv"));
    assert_eq!(read("one", "summary.json"), read("merged", "summary.json"));
    assert_eq!(read("one", "results.csv"), read("merged", "results.csv"));
    for f in [
        "report.md",
        "report.html",
        "study.json",
        "example.json",
        "convergence.svg",
        "validation.png",
    ] {
        assert!(dir.path().join("merged").join(f).exists(), "{f}");
    }
    let summary = json(&dir.path().join("one/summary.json"));
    assert_eq!(summary["levels"][1]["noise"], 2.0);
    assert!(summary["levels"][0]["solvers"]["lm"]["efficiency"]["active.base.pos_mm"].is_number());
}

#[test]
fn bad_study_flags_say_what_was_expected() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().display().to_string();
    for (args, expected) in [
        (vec!["--trials", "3", "--shard", "3/2"], "expected i/n"),
        (vec!["--trials", "3", "--noise", "0"], "--noise"),
        (vec!["--trials", "0"], "--trials"),
        (vec!["--trials", "2", "--solvers", "nope"], "nope"),
    ] {
        let reference = reference();
        let all: Vec<&str> = ["study", reference.as_str()]
            .into_iter()
            .chain(args.iter().copied())
            .chain(["--out", out.as_str()])
            .collect();
        let o = armcal(&all);
        assert!(!o.status.success(), "{args:?}");
        assert!(stderr(&o).contains(expected), "{args:?}: {}", stderr(&o));
    }
}

/// `armcal run --out DIR` writes the figures of one run.
#[test]
fn run_writes_the_figures_of_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let o = armcal(&["run", &reference(), "--out", dir.path().to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "convergence.svg",
        "convergence.png",
        "validation.svg",
        "validation.png",
    ] {
        let bytes = std::fs::read(dir.path().join(f)).unwrap();
        assert!(bytes.len() > 1000, "{f}");
    }
    let svg = std::fs::read_to_string(dir.path().join("convergence.svg")).unwrap();
    assert!(
        svg.contains("zhu2019") && svg.contains("Fig. 7"),
        "the legend and title"
    );
}

/// The same scenario gives byte-identical JSON (timings left out) whatever the worker-thread
/// count: rows (`lm`) and blocks (`posegraph`, `pairwise`) are evaluated in parallel, each into
/// its own slot, and combined in order.
#[test]
fn run_json_is_the_same_on_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    for (name, solver) in [
        ("zhu2019_dual_reinovo", "lm"),
        ("three_arm_mixed", "lm"),
        ("three_arm_mixed", "posegraph"),
        ("four_arm_star", "pairwise"),
    ] {
        let scenario = scenario(name);
        let json = |threads: &str| {
            let out = dir.path().join(format!("{name}_{solver}_{threads}.json"));
            let o = Command::new(env!("CARGO_BIN_EXE_armcal"))
                .env("RAYON_NUM_THREADS", threads)
                .args([
                    "run",
                    &scenario,
                    "--solver",
                    solver,
                    "--no-timings",
                    "--json",
                ])
                .arg(&out)
                .output()
                .unwrap();
            assert!(o.status.success(), "{name} {solver}: {}", stderr(&o));
            std::fs::read(&out).unwrap()
        };
        assert_eq!(json("1"), json("7"), "{name} with {solver}");
    }
}

/// `armcal run … | head -1`: the reader closes the pipe before the report is written. Before,
/// `println!` panicked ("failed printing to stdout: Broken pipe", exit 101), and then the
/// program stopped at the closed pipe without writing its `--json`; now it ends quietly with
/// success, as `head` and `grep -q` expect, and the JSON is written.
#[test]
fn a_closed_stdout_pipe_ends_quietly_not_in_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("r.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_armcal"))
        .args(["run", &reference(), "--json", json.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Closed at once: the program is still loading the scenario when it starts to write.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.status.success(), "{:?}: {err}", out.status);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(report["verdict"]["kind"].is_string());
}

/// The paper's tables are named only where the scenario is the paper's kind of cell.
#[test]
fn other_cells_print_their_own_headings() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/axxb_dual_reinovo.toml");
    let o = armcal(&["run", path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("Estimated errors (estimate − nominal):"),
        "{text}"
    );
    assert!(!text.contains("Tables 3 and 4"), "{text}");
    assert!(
        text.contains("Calibrated transforms (parent_from_child"),
        "{text}"
    );
}

/// `calibrate` runs every solver the scenario lists on the logged data, as `run` does on its
/// simulation: each one's report, the side-by-side table, `comparison` in the JSON with the
/// first one's keys at the top. `--solver` picks one entry by label or name; an unknown one is
/// an error listing the entries.
#[test]
fn calibrate_compares_every_listed_solver_and_solver_picks_one_entry() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(reference()).unwrap()
        + "\n[[solvers]]\nname = \"lm\"\ninit = \"zhu2019\"\nlabel = \"lm (from zhu2019)\"\n";
    let two = dir.path().join("two.toml");
    std::fs::write(&two, text).unwrap();
    let two = two.to_str().unwrap();
    let sim = dir.path().join("sim");
    assert!(
        armcal(&["simulate", two, "--out", sim.to_str().unwrap()])
            .status
            .success()
    );
    let (data, validation) = (sim.join("measurements.csv"), sim.join("validation.csv"));
    let calibrate = |extra: &[&str]| {
        let mut args = vec![
            "calibrate",
            two,
            "--data",
            data.to_str().unwrap(),
            "--validation",
            validation.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        armcal(&args)
    };

    let all = dir.path().join("all.json");
    let o = calibrate(&["--json", all.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    for expected in [
        "solver `zhu2019`:",
        "solver `lm (from zhu2019)`:",
        "Comparison of solvers on the same data:",
    ] {
        assert!(text.contains(expected), "missing `{expected}` in:\n{text}");
    }
    let j = json(&all);
    assert_eq!(j["solver"], "zhu2019");
    let comparison = j["comparison"].as_array().unwrap();
    let solvers: Vec<&str> = comparison
        .iter()
        .map(|c| c["solver"].as_str().unwrap())
        .collect();
    assert_eq!(solvers, ["zhu2019", "lm (from zhu2019)"]);
    assert_eq!(comparison[0]["transforms"], j["transforms"]);
    assert!(comparison[1]["mismatch"]["after_mean"].as_f64().unwrap() > 0.0);
    // lm's covariance: per frame σ (docs/cli.md), where zhu2019 has none.
    assert!(j.get("standard_deviations").is_none());
    assert!(
        comparison[1]["standard_deviations"]["active.base"]["pos_mm"][0]
            .as_f64()
            .unwrap()
            > 0.0
    );

    // `run` on the same (simulated) data compares the same entries to the same answers.
    let ran = dir.path().join("run.json");
    assert!(
        armcal(&["run", two, "--json", ran.to_str().unwrap()])
            .status
            .success()
    );
    let r = json(&ran);
    for (a, b) in r["comparison"].as_array().unwrap().iter().zip(comparison) {
        assert_eq!(a["solver"], b["solver"]);
        for frame in ["active.base", "camera"] {
            let (x, y) = (
                matrix(&a["transforms"][frame]["matrix"]),
                matrix(&b["transforms"][frame]["matrix"]),
            );
            assert!(
                x.iter().zip(&y).all(|(p, q)| (p - q).abs() < 1e-9),
                "{frame}"
            );
        }
    }

    // By label: that entry alone, its settings (lm from zhu2019) included.
    let one = dir.path().join("one.json");
    let o = calibrate(&[
        "--solver",
        "lm (from zhu2019)",
        "--json",
        one.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        !stdout(&o).contains("Comparison of solvers"),
        "{}",
        stdout(&o)
    );
    let j1 = json(&one);
    assert_eq!(j1["solver"], "lm (from zhu2019)");
    assert!(j1.get("comparison").is_none());
    assert_eq!(j1["transforms"], comparison[1]["transforms"]);
    // By name: the first entry of that registry name.
    let o = calibrate(&["--solver", "zhu2019"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("solver `zhu2019`:"));
    assert!(!stdout(&o).contains("lm (from zhu2019)"), "{}", stdout(&o));

    // Neither an entry nor a registered solver: the entries and the registered solvers.
    for command in ["calibrate", "run"] {
        let o = if command == "calibrate" {
            calibrate(&["--solver", "lm (from nowhere)"])
        } else {
            armcal(&["run", two, "--solver", "lm (from nowhere)"])
        };
        assert_eq!(o.status.code(), Some(1), "{command}");
        let err = stderr(&o);
        assert!(
            err.contains("lm (from nowhere)")
                && err.contains("entries are `zhu2019`, `lm (from zhu2019)`")
                && err.contains("`posegraph`"),
            "{command}: {err}"
        );
    }
}
