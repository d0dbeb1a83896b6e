//! armcal's hand-eye solvers on the peers' datasets (`benches/peers/gen_axyb.py`), with the same
//! measures as `benches/peers/opencv_peer.py`: geodesic rotation error (deg), translation error
//! (mm) against the ground truth, on the same targets (AX = XB: `cam2gripper`; AX = YB:
//! `base2world` and `gripper2cam`), and the median solve time (µs, one thread, input
//! conversion outside the timing).
//!
//! ```text
//! cargo bench --bench handeye_peers -- [--json-out R.json] [--accuracy-only] DATA.json …
//! ```
//!
//! Without files it generates its own noise-free scene at N = 28, 1000 and 10,000.
//! `--json-out` writes every estimate (4×4, mm, row-major) with its errors and time, for
//! `benches/peers/compare.py`, which runs this beside OpenCV and SciPy on the same files and
//! prints the tables of `docs/performance.md`. `--accuracy-only`: one untimed call per method.
//!
//! Methods: TSAI, PARK, DANIILIDIS (AX = XB, on `hand_eye`, all motion pairs as OpenCV but
//! O(N) memory: `armcal_handeye::axxb`); SHAH, LI (AX = YB, on
//! `robot_world_hand_eye`, OpenCV's convention `A·X = Z·B`); LI_MM (`li_scaled` with
//! millimetre rows, which is OpenCV's LI on these files); LM (maximum likelihood over both
//! streams, noise levels estimated, started from SHAH, reported as AX = YB), LM_AXXB (the same
//! from PARK, reported as AX = XB) and LM_KNOWN (LM with the file's noise levels given).

use std::time::Instant;

use armcal::geometry::{Iso3, Matrix4};
use armcal::handeye::{HandEyeError, axxb, axyb, ml, pose_from_matrix};
use serde_json::{Value, json};

/// 4×4 row-major nested lists in millimetres, checked (orthonormal rotation, last row).
fn matrices(v: &Value, what: &str) -> Vec<Iso3> {
    v.as_array()
        .unwrap_or_else(|| panic!("{what}: expected a list of 4×4 matrices"))
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let rows: Vec<f64> = m
                .as_array()
                .into_iter()
                .flatten()
                .flat_map(|r| r.as_array().into_iter().flatten().filter_map(Value::as_f64))
                .collect();
            assert_eq!(rows.len(), 16, "{what}[{i}]: expected 4×4 numbers");
            let mut t = pose_from_matrix(&Matrix4::from_row_slice(&rows), i)
                .unwrap_or_else(|e| panic!("{what}: {e}"));
            t.translation.vector *= 1e-3;
            t
        })
        .collect()
}

struct Data {
    name: String,
    gripper2base: Vec<Iso3>,
    target2cam: Vec<Iso3>,
    world2cam: Vec<Iso3>,
    base2gripper: Vec<Iso3>,
    cam2gripper: Iso3,
    base2world: Iso3,
    gripper2cam: Iso3,
    /// The generator's noise, per axis on both streams (rad, m), if the file states it.
    noise: Option<ml::Sigma>,
}

fn load(path: &str) -> Data {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let j: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    let one = |key: &str| {
        matrices(
            &Value::Array(vec![j["ground_truth"][key].clone()]),
            &format!("{path}: ground_truth.{key}"),
        )[0]
    };
    let list = |group: &str, key: &str| matrices(&j[group][key], &format!("{path}: {group}.{key}"));
    Data {
        name: path.rsplit('/').next().unwrap_or(path).to_string(),
        gripper2base: list("hand_eye", "gripper2base"),
        target2cam: list("hand_eye", "target2cam"),
        world2cam: list("robot_world_hand_eye", "world2cam"),
        base2gripper: list("robot_world_hand_eye", "base2gripper"),
        cam2gripper: one("cam2gripper"),
        base2world: one("base2world"),
        gripper2cam: one("gripper2cam"),
        noise: j["noise"]["rot_sigma_rad"]
            .as_f64()
            .zip(j["noise"]["trans_sigma_mm"].as_f64())
            .filter(|(r, t)| *r > 0.0 && *t > 0.0)
            .map(|(rot, pos)| ml::Sigma {
                rot,
                pos: pos * 1e-3,
            }),
    }
}

fn synthetic(n: usize) -> Data {
    let (robot, camera, x, world) = armcal::handeye::testing::random_scene(n, 1);
    Data {
        name: format!("synthetic N={n}"),
        world2cam: camera.clone(),
        base2gripper: robot.iter().map(|a| a.inverse()).collect(),
        gripper2base: robot,
        target2cam: camera,
        cam2gripper: x,
        base2world: world.inverse(),
        gripper2cam: x.inverse(),
        noise: None,
    }
}

fn errors(est: &Iso3, truth: &Iso3) -> (f64, f64) {
    (
        (est.rotation.inverse() * truth.rotation)
            .angle()
            .to_degrees(),
        (est.translation.vector - truth.translation.vector).norm() * 1e3,
    )
}

/// Median of `repeats` timed calls after one warm-up, µs; `repeats == 0`: one untimed call.
fn time<T>(repeats: usize, mut f: impl FnMut() -> T) -> (T, Option<f64>) {
    let mut out = f();
    if repeats == 0 {
        return (out, None);
    }
    let mut times: Vec<f64> = (0..repeats)
        .map(|_| {
            let t = Instant::now();
            out = f();
            t.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    times.sort_by(f64::total_cmp);
    (out, Some(times[times.len() / 2]))
}

fn mm_rows(t: &Iso3) -> Value {
    let mut m = t.to_homogeneous();
    for i in 0..3 {
        m[(i, 3)] *= 1e3;
    }
    json!(
        (0..4)
            .map(|i| (0..4).map(|k| m[(i, k)]).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    )
}

struct Record {
    method: &'static str,
    family: &'static str,
    /// `(target, estimate, truth)`.
    targets: Vec<(&'static str, Iso3, Iso3)>,
    time_us: Option<f64>,
    note: String,
}

type Axxb = fn(&[Iso3], &[Iso3]) -> Result<Iso3, HandEyeError>;
type Axyb = fn(&[Iso3], &[Iso3]) -> Result<(Iso3, Iso3), HandEyeError>;

fn li_mm(a: &[Iso3], b: &[Iso3]) -> Result<(Iso3, Iso3), HandEyeError> {
    axyb::li_scaled(a, b, 1e-3)
}

fn run(d: &Data, repeats: usize) -> Vec<Record> {
    let mut out = Vec::new();
    for (method, f) in [
        ("TSAI", axxb::tsai as Axxb),
        ("PARK", axxb::park),
        ("DANIILIDIS", axxb::daniilidis),
    ] {
        let (x, t) = time(repeats, || f(&d.gripper2base, &d.target2cam).unwrap());
        out.push(Record {
            method,
            family: "AX=XB",
            targets: vec![("cam2gripper", x, d.cam2gripper)],
            time_us: t,
            note: String::new(),
        });
    }
    for (method, f) in [
        ("SHAH", axyb::shah as Axyb),
        ("LI", axyb::li),
        ("LI_MM", li_mm),
    ] {
        let ((x, z), t) = time(repeats, || f(&d.world2cam, &d.base2gripper).unwrap());
        out.push(Record {
            method,
            family: "AX=YB",
            targets: vec![
                ("X:base2world", x, d.base2world),
                ("Y:gripper2cam", z, d.gripper2cam),
            ],
            time_us: t,
            note: String::new(),
        });
    }
    // ML on the physical streams (A·X·B = Y with A = gripper2base, B = target2cam): X is
    // cam2gripper, Y target2base; the AX = YB targets are their inverses.
    let estimated = ml::Options::default();
    let known = d.noise.map(|s| ml::Options {
        noise: Some(ml::Noise {
            robot: s,
            camera: s,
        }),
        ..ml::Options::default()
    });
    let solvers = [
        (
            "LM",
            ml::axyb as fn(&[Iso3], &[Iso3], &ml::Options) -> _,
            Some(estimated),
        ),
        ("LM_AXXB", ml::axxb, Some(estimated)),
        ("LM_KNOWN", ml::axyb, known),
    ];
    for (method, f, options) in solvers {
        let Some(options) = options else { continue };
        let (r, t) = time(repeats, || {
            f(&d.gripper2base, &d.target2cam, &options).unwrap()
        });
        let note = format!(
            "start={} status={:?} iterations={} noise robot {:.3}° camera {:.3}° pos {:.3} mm",
            r.start,
            r.status,
            r.iterations,
            r.noise.robot_rot.to_degrees(),
            r.noise.camera_rot.to_degrees(),
            r.noise.pos * 1e3
        );
        let targets = if method != "LM_AXXB" {
            vec![
                ("X:base2world", r.y.inverse(), d.base2world),
                ("Y:gripper2cam", r.x.inverse(), d.gripper2cam),
            ]
        } else {
            vec![("cam2gripper", r.x, d.cam2gripper)]
        };
        out.push(Record {
            method,
            family: if method == "LM_AXXB" {
                "AX=XB"
            } else {
                "AX=YB"
            },
            targets,
            time_us: t,
            note,
        });
    }
    out
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut json_out = None;
    let mut accuracy_only = false;
    let mut files = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--json-out" => json_out = it.next().cloned(),
            "--accuracy-only" => accuracy_only = true,
            "--bench" => {}
            other if other.starts_with("--") => {}
            other => files.push(other.to_string()),
        }
    }
    let data: Vec<Data> = if files.is_empty() {
        [28, 1000, 10_000].into_iter().map(synthetic).collect()
    } else {
        files.iter().map(|f| load(f)).collect()
    };
    let mut records = Vec::new();
    if !accuracy_only {
        println!(
            "| dataset | method | target | N | rot err (deg) | trans err (mm) | median time (µs) | note |"
        );
        println!("|---|---|---|---:|---:|---:|---:|---|");
    }
    for d in &data {
        let n = d.gripper2base.len();
        let repeats = if accuracy_only {
            0
        } else if n > 2000 {
            7
        } else {
            51
        };
        for r in run(d, repeats) {
            for (target, est, truth) in &r.targets {
                let (re, te) = errors(est, truth);
                if !accuracy_only {
                    println!(
                        "| {} | {} | {target} | {n} | {re:.3e} | {te:.3e} | {} | {} |",
                        d.name,
                        r.method,
                        r.time_us.map_or("-".into(), |t| format!("{t:.1}")),
                        r.note
                    );
                }
                records.push(json!({
                    "dataset": d.name,
                    "n": n,
                    "method": r.method,
                    "family": r.family,
                    "target": target,
                    "rot_err_deg": re,
                    "trans_err_mm": te,
                    "time_us_median": r.time_us,
                    "estimate_mm": mm_rows(est),
                    "note": r.note,
                }));
            }
        }
    }
    if let Some(path) = json_out {
        std::fs::write(
            &path,
            serde_json::to_string(&json!({ "records": records })).unwrap(),
        )
        .unwrap_or_else(|e| panic!("{path}: {e}"));
    }
}
