//! armcal's closed-form hand-eye solvers on the peers' datasets (`shared/peers/gen_axyb.py`),
//! with the same measures as `shared/peers/opencv_peer.py`: geodesic rotation error (deg),
//! translation error (mm) against the ground truth, and the median solve time (µs, single
//! thread, input conversion outside the timing).
//!
//! `cargo bench --bench handeye_peers -- DATA.json [DATA2.json …]`; without files it generates
//! its own noise-free scene at N = 28, 1000 and 10,000. `benches/peers/compare.py` runs it beside
//! OpenCV on the same files.

use std::time::Instant;

use armcal::geometry::{Iso3, Matrix4, pose};
use armcal::handeye::{axxb, axyb};
use serde_json::Value;

fn matrices(v: &Value) -> Vec<Iso3> {
    v.as_array()
        .expect("a list of 4×4 matrices")
        .iter()
        .map(|m| {
            let rows: Vec<f64> = m
                .as_array()
                .unwrap()
                .iter()
                .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
                .collect();
            let mut t =
                pose::from_matrix(&Matrix4::from_row_slice(&rows)).expect("a rigid transform");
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
}

fn load(path: &str) -> Data {
    let j: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let one = |v: &Value| matrices(&Value::Array(vec![v.clone()]))[0];
    Data {
        name: path.rsplit('/').next().unwrap().to_string(),
        gripper2base: matrices(&j["hand_eye"]["gripper2base"]),
        target2cam: matrices(&j["hand_eye"]["target2cam"]),
        world2cam: matrices(&j["robot_world_hand_eye"]["world2cam"]),
        base2gripper: matrices(&j["robot_world_hand_eye"]["base2gripper"]),
        cam2gripper: one(&j["ground_truth"]["cam2gripper"]),
        base2world: one(&j["ground_truth"]["base2world"]),
        gripper2cam: one(&j["ground_truth"]["gripper2cam"]),
    }
}

fn synthetic(n: usize) -> Data {
    let (robot, camera, x, world) = armcal::handeye::testing::scene(n);
    Data {
        name: format!("synthetic N={n}"),
        world2cam: camera.clone(),
        base2gripper: robot.iter().map(|a| a.inverse()).collect(),
        gripper2base: robot,
        target2cam: camera,
        cam2gripper: x,
        base2world: world.inverse(),
        gripper2cam: x.inverse(),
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

/// Median of `repeats` timed calls, µs.
fn time<T>(repeats: usize, mut f: impl FnMut() -> T) -> (T, f64) {
    let mut out = f();
    let mut times: Vec<f64> = (0..repeats)
        .map(|_| {
            let t = Instant::now();
            out = f();
            t.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    times.sort_by(f64::total_cmp);
    (out, times[times.len() / 2])
}

fn main() {
    let files: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let data: Vec<Data> = if files.is_empty() {
        [28, 1000, 10_000].into_iter().map(synthetic).collect()
    } else {
        files.iter().map(|f| load(f)).collect()
    };
    println!("| dataset | method | N | rot err (deg) | trans err (mm) | median time (µs) |");
    println!("|---|---|---:|---:|---:|---:|");
    for d in &data {
        let n = d.gripper2base.len();
        let repeats = if n > 2000 { 5 } else { 51 };
        for (name, f) in [
            (
                "armcal TSAI",
                axxb::tsai as fn(&[Iso3], &[Iso3]) -> Result<Iso3, armcal::handeye::HandEyeError>,
            ),
            ("armcal PARK", axxb::park),
            ("armcal DANIILIDIS", axxb::daniilidis),
        ] {
            let (x, us) = time(repeats, || f(&d.gripper2base, &d.target2cam).unwrap());
            let (r, t) = errors(&x, &d.cam2gripper);
            println!(
                "| {} | {name} | {n} | {r:.3e} | {t:.3e} | {us:.1} |",
                d.name
            );
        }
        let ((x, y), us) = time(repeats, || {
            axyb::shah(&d.world2cam, &d.base2gripper).unwrap()
        });
        let (rx, tx) = errors(&x, &d.base2world);
        let (ry, ty) = errors(&y, &d.gripper2cam);
        println!(
            "| {} | armcal SHAH | {n} | {:.3e} | {:.3e} | {us:.1} |",
            d.name,
            rx.max(ry),
            tx.max(ty)
        );
    }
}
