//! The measurement CSV contract: exact round trips, and errors naming file, line and column.

mod common;

use std::path::{Path, PathBuf};

use armcal_problem::{Dataset, Problem, Row, Sample};
use armcal_scenario::{DataFileError, read_dataset, write_dataset};
use common::{fixture, registry};

/// Robots `active` (3 revolute joints and a fixed link) and `passive` (revolute + prismatic).
fn system() -> Problem {
    let text = r#"
schema_version = 1
name = "csv"
[units]
length = "m"
angle = "rad"
[[robots]]
name = "active"
links = [
  { model = "dh", alpha = 0, a = 1, d = 0, theta = 0 },
  { model = "dh", alpha = 0, a = 1, d = 0, theta = 0 },
  { model = "hayati", alpha = 0, a = 1, theta = 0, beta = 0 },
  { model = "dh", joint = "fixed", alpha = 0, a = 1, d = 0, theta = 0 },
]
[[robots]]
name = "passive"
links = [
  { model = "dh", alpha = 0, a = 1, d = 0, theta = 0 },
  { model = "modified_dh", joint = "prismatic", alpha = 0, a = 0, d = 0, theta = 0 },
]
[[frames]]
name = "passive.base"
parent = "active.base"
[[solvers]]
name = "test_solver"
"#;
    armcal_scenario::from_str(text, Path::new("csv.toml"), &registry())
        .unwrap()
        .problem
}

fn write_file(dir: &tempfile::TempDir, text: &str) -> PathBuf {
    let path = dir.path().join("m.csv");
    std::fs::write(&path, text).unwrap();
    path
}

fn read_err(text: &str) -> (String, DataFileError) {
    let dir = tempfile::tempdir().unwrap();
    let path = write_file(&dir, text);
    let e = read_dataset(&path, &system()).unwrap_err();
    (path.display().to_string(), e)
}

const HEADER: &str = "constraint,active.q1,active.q2,active.q3,passive.q1,passive.q2";

#[test]
fn write_then_read_is_exact() {
    let sys = system();
    let awkward = [
        1.0 / 3.0,
        std::f64::consts::PI,
        -1e-300,
        2.0f64.powi(60) + 1.0,
        0.1 + 0.2,
        -0.0,
        5e-324,
    ];
    let rows: Vec<Row> = (0..12)
        .map(|i| {
            let v = |k: usize| awkward[(i + k) % awkward.len()] * (1.0 + i as f64);
            Row {
                block: 0,
                line: (i / 4) as u32,
                sample: Sample {
                    joints: vec![vec![v(0), v(1), v(2)], vec![v(3), v(4)]],
                    measured: vec![],
                },
                measurement: Vec::new(),
                source_line: 0,
            }
        })
        .collect();
    let data = Dataset { rows, source: None };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.csv");
    write_dataset(&path, &sys, &data).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(text.lines().next(), Some(HEADER));

    let back = read_dataset(&path, &sys).unwrap();
    assert_eq!(back.source.as_deref(), Some(path.as_path()));
    assert_eq!(back.rows.len(), data.rows.len());
    for (i, (a, b)) in data.rows.iter().zip(&back.rows).enumerate() {
        assert_eq!(a.line, b.line);
        assert_eq!(b.source_line, i + 2);
        for (qa, qb) in a
            .sample
            .joints
            .iter()
            .flatten()
            .zip(b.sample.joints.iter().flatten())
        {
            assert_eq!(
                qa.to_bits(),
                qb.to_bits(),
                "row {i}: {qa:?} read back as {qb:?}"
            );
        }
    }
}

#[test]
fn columns_in_any_order_and_extra_columns_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_file(
        &dir,
        "note,passive.q2,active.q3,constraint,active.q1,active.q2,passive.q1,active.q9\n\
         a,0.5,0.3,7,0.1,0.2,0.4,99\n\
         \n\
         b, 1.5 ,1.3,8,1.1,1.2,1.4,x\n",
    );
    let d = read_dataset(&path, &system()).unwrap();
    assert_eq!(d.rows.len(), 2);
    assert_eq!(d.rows[0].line, 7);
    assert_eq!(
        d.rows[0].sample.joints,
        vec![vec![0.1, 0.2, 0.3], vec![0.4, 0.5]]
    );
    assert!(d.rows[0].sample.measured.is_empty());
    assert_eq!((d.rows[1].line, d.rows[1].source_line), (8, 4));
    assert_eq!(d.rows[1].sample.joints[1], vec![1.4, 1.5]);
    assert_eq!(d.groups().keys().copied().collect::<Vec<_>>(), [7, 8]);
}

#[test]
fn fixture_measurements_read() {
    let s = armcal_scenario::load(&fixture("full.toml"), &registry()).unwrap();
    let d = read_dataset(&s.data.unwrap().measurements, &s.problem).unwrap();
    assert_eq!(d.rows.len(), 3);
    // At its limit (170°), within the slack of the unit conversion.
    assert_eq!(d.rows[2].sample.joints[0][0], 2.9670597283903604);
    assert_eq!(d.rows[1].sample.joints[1][0], 0.11);
    assert_eq!(d.rows[0].sample.joints[2], vec![0.25, 1.5]);
}

#[test]
fn missing_joint_column() {
    let (file, e) = read_err("constraint,active.q1,active.q2,passive.q1,passive.q2\n1,0,0,0,0\n");
    let msg = e.to_string();
    assert!(
        matches!(&e, DataFileError::MissingColumns { missing, .. } if missing == &["active.q3"]),
        "{msg}"
    );
    assert!(
        msg.starts_with(&format!("{file}:1: missing column `active.q3`")),
        "{msg}"
    );
    assert!(
        msg.contains(&format!("expected the columns {HEADER}")),
        "{msg}"
    );

    let (_, e) = read_err("active.q1\n1\n");
    assert!(
        e.to_string()
            .contains("missing columns `constraint`, `active.q2`"),
        "{e}"
    );
}

#[test]
fn non_numeric_cell() {
    let (file, e) = read_err(&format!("{HEADER}\n1,0,0,0,0,0\n1,0,abc,0,0,0\n"));
    assert_eq!(
        e.to_string(),
        format!("{file}:3: column `active.q2`: cannot read \"abc\": expected a number in radians")
    );
    let (_, e) = read_err(&format!("{HEADER}\n1,0,0,0,0,1 m\n"));
    assert!(
        e.to_string()
            .contains("column `passive.q2`: cannot read \"1 m\": expected a number in metres"),
        "{e}"
    );
}

#[test]
fn nan_and_infinite_cells() {
    for bad in ["NaN", "inf", "-infinity"] {
        let (file, e) = read_err(&format!("{HEADER}\n1,0,0,0,0,0\n\n1,0,0,0,{bad},0\n"));
        assert_eq!(
            e.to_string(),
            format!(
                "{file}:4: column `passive.q1`: cannot read \"{bad}\": expected a finite number"
            )
        );
    }
}

#[test]
fn bad_constraint_id() {
    for bad in ["-1", "1.5", "one", ""] {
        let (file, e) = read_err(&format!("{HEADER}\n{bad},0,0,0,0,0\n"));
        let msg = e.to_string();
        assert!(
            msg.starts_with(&format!("{file}:2: column `constraint`: cannot read \"{bad}\": expected a non-negative integer")),
            "{msg}"
        );
    }
}

#[test]
fn short_row_empty_file_no_rows_missing_file() {
    let (file, e) = read_err(&format!("{HEADER}\n1,0,0,0,0,0\n2,0,0\n"));
    assert_eq!(
        e.to_string(),
        format!("{file}:3: the row has 3 cells but the header has 6 columns")
    );

    let (file, e) = read_err("");
    assert!(matches!(e, DataFileError::Empty { .. }));
    assert!(
        e.to_string()
            .starts_with(&format!("{file}: the file is empty")),
        "{e}"
    );

    let (file, e) = read_err(&format!("{HEADER}\n"));
    assert_eq!(
        e.to_string(),
        format!("{file}: no data rows after the header")
    );

    let (file, e) = read_err(&format!("{HEADER},active.q1\n1,0,0,0,0,0,0\n"));
    assert_eq!(
        e.to_string(),
        format!("{file}:1: column `active.q1` appears more than once")
    );

    let e = read_dataset(Path::new("/nonexistent/m.csv"), &system()).unwrap_err();
    assert!(matches!(e, DataFileError::Read { .. }));
    assert!(
        e.to_string()
            .starts_with("/nonexistent/m.csv: cannot read: "),
        "{e}"
    );
}

#[test]
fn writing_checks_the_rows() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.csv");
    let row = |joints: Vec<Vec<f64>>| Row {
        block: 0,
        line: 1,
        sample: Sample {
            joints,
            measured: vec![],
        },
        measurement: Vec::new(),
        source_line: 0,
    };
    let data = Dataset {
        rows: vec![
            row(vec![vec![0.0; 3], vec![0.0; 2]]),
            row(vec![vec![0.0; 2], vec![0.0; 2]]),
        ],
        source: None,
    };
    let e = write_dataset(&path, &system(), &data).unwrap_err();
    assert!(
        e.to_string()
            .ends_with("row 2: robot `active` has 2 joint values, expected 3"),
        "{e}"
    );
    let data = Dataset {
        rows: vec![row(vec![vec![0.0, f64::NAN, 0.0], vec![0.0; 2]])],
        source: None,
    };
    assert!(
        write_dataset(&path, &system(), &data)
            .unwrap_err()
            .to_string()
            .contains("non-finite")
    );
}
